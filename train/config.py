"""Frozen hyperparameter dataclasses of the predictor, its data pipeline and its training run.

Every checkpoint and every result JSON stores these (``dataclasses.asdict``), so a run can be
reproduced and a checkpoint can rebuild its network without the YAML it came from.
The hydra YAML (``conf/train.yaml``) is flat for the command contract
(``data= out= steps= width= height=``) with nested sections ``model``, ``aug``, ``loss``,
``optim``; :func:`from_dict` turns the resolved YAML into a :class:`TrainConfig`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional



@dataclass(frozen=True)
class ModelConfig:
    """UNet-like encoder-decoder.

    widths: channels of the encoder stages; stage i works at 1/2^(i+1) of the input size,
        so the input must be a multiple of 2^len(widths) (predict pads to it).
    blocks: residual blocks per encoder stage (after its stride-2 downsampling).
    norm: "batch" or "group" normalisation.
    logvar_min, logvar_max: clamp of the TOC log-variance head (TOC units squared).
    kappa_min: floor of the normal concentration (Bae et al. 2021 use 0.01).
    side_head: a footedness output: a per-pixel logit that the foot is a left one, trained
        on foot pixels (flips swap the label) and pooled over the mask by predict.
        Checkpoints written before this key existed have none (train.checkpoint).
    side_global: the footedness logit adds an image-wide term, a linear map of the
        bottleneck's mean- and max-pooled features, broadcast over the pixels: which foot an
        image shows is a property of the whole foot (toes, arch and view together) that one
        decoder pixel's 16 channels barely see. Starts at zero; checkpoints written before
        this key existed have none.
    paper_head: a per-pixel logit that the pixel is the sheet of paper under the foot (an
        A4 / Letter sheet or a printed board; shards label it as ``paper`` where the renderer
        saw it, ``synth`` since 2026-12-18): the photos command finds the sheet's sides from it
        where a pale floor is as bright and plain as the paper. Checkpoints written before
        this key existed have none and grow it with ``init=``.
    toc_range: the TOC head's outputs span ``lo + (hi - lo) * sigmoid(raw)``. With (0, 1),
        the labels' own range (every checkpoint before 2026-12-24), the sigmoid's slope where
        the labels are extreme (heel, toes, sole, the cut) is a third of the middle's or less,
        and photo_v7's TOC was squeezed toward the middle on the scans it trained on too (mean
        error +0.04 to +0.08 in the lowest fifth of each axis, -0.04 to -0.08 in the top
        fifth). A wider range keeps [0, 1] on the steeper part. ``init=`` from a checkpoint of
        another range scales the TOC rows of the head to keep the mid-range slope. Measured
        (photo_v10: photo_v9 and 8,000 steps with (-0.25, 1.25)): the squeeze barely moved
        (top fifth of z on the held-out scans -0.101 against -0.113, the others within
        0.01), so the sigmoid's ends are not its cause; held-out TOC median 0.081 against
        0.083 through predict's path, within what 8,000 more steps give.
    """
    widths: tuple[int, ...] = (16, 24, 48, 96, 160)
    blocks: int = 1
    norm: str = "batch"
    logvar_min: float = -16.0
    logvar_max: float = 4.0
    kappa_min: float = 0.01
    side_head: bool = True
    side_global: bool = True
    paper_head: bool = True
    toc_range: tuple[float, float] = (-0.25, 1.25)

    def validate(self) -> None:
        lo, hi = self.toc_range
        if not lo < 0.5 < hi:
            raise ValueError(f"model.toc_range must hold 0.5 strictly inside, got {self.toc_range}")


@dataclass(frozen=True)
class AugConfig:
    """Augmentation (training only; validation and predict use the identity transform).

    zoom: log-uniform zoom range of the random resized crop (1 = the largest centred crop with
        the output aspect; > 1 zooms in). shift: crop-centre jitter as a fraction of the crop.
    rotate_deg: in-plane rotation range (+-; 180 = the whole circle, as photos come). flip_p:
        horizontal flip probability.
    exposure_stops: +- linear exposure jitter before the sRGB curve.
    brightness, contrast, saturation, hue: colour jitter amounts (hue in radians).
    blur_p, blur_sigma: Gaussian blur probability and sigma range (pixels).
    noise_p, noise_std: additive Gaussian noise probability and max std (display units).
    jpeg_p, jpeg_quality: JPEG re-encoding probability and quality range.
    white_balance: max per-channel gain shift of the linear image (red (1 + w), blue (1 - w),
        green (1 + w/4 * u), w and u uniform in +-): a phone's auto white balance.
    motion_blur_p, motion_blur_px: probability and (min, max) length in pixels of a linear
        motion blur at a random angle (hand shake).
    shadow_p, shadow_strength: probability and (min, max) darkening of a soft-edged shadow
        over a random half of the frame (a person or the phone between light and foot).
    foot_crop_p: probability that the crop is centred on the foot (label mask bounding box)
        instead of the frame: the crop then spans ``margin`` times the box (log-uniform in
        ``foot_margin``), its centre jittered by ``foot_shift`` of the crop size; zoom, shift
        are not used for it. When > 0, validation uses the deterministic foot crop of margin
        ``sqrt(foot_margin[0] * foot_margin[1])`` (about the label box) and ``train.predict``
        refines each image in a second pass on the crop around its predicted mask.
    foot_max_scale: upper bound of the foot crop's output pixels per source pixel (tiny feet).
    """
    enabled: bool = True
    zoom: tuple[float, float] = (0.9, 1.6)
    shift: float = 0.15
    rotate_deg: float = 180.0
    flip_p: float = 0.5
    exposure_stops: float = 0.7
    brightness: float = 0.15
    contrast: float = 0.2
    saturation: float = 0.2
    hue: float = 0.03
    blur_p: float = 0.2
    blur_sigma: tuple[float, float] = (0.3, 1.2)
    noise_p: float = 0.3
    noise_std: float = 0.02
    jpeg_p: float = 0.5
    jpeg_quality: tuple[int, int] = (40, 95)
    white_balance: float = 0.12
    motion_blur_p: float = 0.15
    motion_blur_px: tuple[float, float] = (2.0, 7.0)
    shadow_p: float = 0.25
    shadow_strength: tuple[float, float] = (0.25, 0.65)
    foot_crop_p: float = 0.8
    foot_margin: tuple[float, float] = (1.3, 1.9)
    foot_shift: float = 0.08
    foot_max_scale: float = 3.0


@dataclass(frozen=True)
class LossConfig:
    """Loss weights. mask: BCE on coverage; toc: Gaussian NLL; normal: angular vMF NLL.

    side: weight of the footedness BCE on foot pixels (model.side_head).
    paper: weight of the sheet-of-paper BCE on every pixel of the samples whose shards label
        it (model.paper_head; samples rendered before the label existed add nothing).
    fg_threshold: label coverage from which a pixel counts as foot for the TOC/normal losses.
    toc_beta: 0 = the paper's TOC NLL; > 0 = beta-NLL weighting (see train.losses.toc_nll).
    The default 0.5 is what the learning curve supports (README: at equal steps it beats the
    plain NLL on mask, normals and TOC, at every budget measured).
    """
    mask: float = 1.0
    toc: float = 1.0
    normal: float = 0.2
    side: float = 0.1
    paper: float = 0.3
    fg_threshold: float = 0.5
    toc_beta: float = 0.5


@dataclass(frozen=True)
class OptimizerConfig:
    """The training optimiser (the ``optim`` group; FOCUS-O's fit is reconstruct.config's
    OptimConfig): AdamW with linear warm-up then cosine decay to lr * final_lr_frac;
    grad_clip 0 = off."""
    lr: float = 2e-3
    weight_decay: float = 1e-4
    warmup_steps: int = 50
    final_lr_frac: float = 0.05
    grad_clip: float = 1.0


@dataclass(frozen=True)
class TrainConfig:
    """One training run.

    data: folder of ``shard-*.tar``; more_data: further folders trained on with it (their
    shards are pooled with data's, e.g. an older render beside a new one); val_data: an optional second folder read for validation
    only (e.g. held-out scans rendered apart; val_scans then defaults to all of its scans,
    and they are never trained on); out: run folder (``last.ckpt``, ``tb/``, ``grids/``,
    ``metrics.json``). steps: optimiser steps (per process); epochs, when set, overrides steps
    by counting training samples. width, height: training image size (pixels).
    val_scans: scan ids held out for validation; None = the last scan id in sorted order.
    val_every, ckpt_every: in steps (0 = only at the end). val_max_samples: cap per validation.
    device: "auto" | "cpu" | "cuda". amp: mixed precision (CUDA only). workers: loader processes.
    shuffle_buffer: in-stream sample shuffle size. toc_box_m: template box size (metres) for
    TOC errors in mm; None = foot.model's toc_hi - toc_lo, else toc_box_fallback_m.
    budget_s: wall-clock seconds for this invocation: then validate, checkpoint and stop (run
    again to continue). stop_at: stop (checkpoint, no validation) at this step, as if
    interrupted; the schedule still runs to ``steps``. channels_last: NHWC memory layout
    (about a third faster convolutions on CPU; same results). init: a checkpoint whose
    weights a new run starts from (fine-tuning, e.g. the shipped models/foot_predictor.ckpt;
    same network config); the optimiser and schedule start fresh, and a run resumed from
    out/last.ckpt ignores it.
    The defaults (96x128, 2000 steps of 8, foot crops) fit about 15 CPU-minutes on 2 cores
    (0.43 CPU-s/step with the loader): at equal CPU they beat 192x256 (train/README.md).
    """
    data: str = "data/shards"
    more_data: tuple[str, ...] = ()
    val_data: Optional[str] = None
    out: str = "runs/train"
    steps: int = 2000
    epochs: Optional[int] = None
    width: int = 96
    height: int = 128
    batch_size: int = 8
    seed: int = 0
    device: str = "auto"
    amp: bool = True
    workers: int = 2
    shuffle_buffer: int = 32
    val_scans: Optional[tuple[str, ...]] = None
    val_every: int = 250
    val_max_samples: int = 64
    ckpt_every: int = 250
    log_every: int = 10
    resume: bool = True
    toc_box_m: Optional[tuple[float, float, float]] = None
    toc_box_fallback_m: tuple[float, float, float] = (0.27, 0.11, 0.15)
    max_bad_fraction: float = 0.25
    """Unreadable shards (truncated, empty, without an index) are left out, named and counted;
    more than this fraction of all shards stops the run before training."""
    budget_s: Optional[float] = None
    stop_at: Optional[int] = None
    channels_last: bool = True
    init: Optional[str] = None
    model: ModelConfig = field(default_factory=ModelConfig)
    aug: AugConfig = field(default_factory=AugConfig)
    loss: LossConfig = field(default_factory=LossConfig)
    optim: OptimizerConfig = field(default_factory=OptimizerConfig)


@dataclass(frozen=True)
class PredictConfig:
    """``python -m train.predict``: per-pixel predictions from a checkpoint (train/predict.py)."""

    ckpt: Optional[str] = None
    """Checkpoint (None: the shipped ``models/foot_predictor.ckpt``)."""
    scene: Optional[str] = None
    """Input: a scene folder (SCENE/rgb/*.png -> SCENE/pred/)."""
    images: Optional[str] = None
    """Input: a folder of photos as they come (PNG or JPEG, any size, EXIF orientation applied)."""
    video: Optional[str] = None
    """Input: a video file (needs ffmpeg)."""
    out: Optional[str] = None
    """Output folder (scene: default SCENE/pred)."""
    batch_size: int = 4
    """Images per forward pass."""
    device: str = "auto"
    """'auto', 'cpu' or 'cuda'."""
    amp: bool = True
    """Mixed precision (CUDA only)."""
    long_side: Optional[int] = None
    """Network input long side, pixels (None = the training long side)."""
    threshold: float = 0.5
    """Mask probability below which TOC and normal are written as 0."""
    previews: bool = True
    """Write PNG previews to OUT/previews/."""
    channels_last: bool = True
    """NHWC memory layout (faster on CPU)."""
    refine: Optional[bool] = None
    """Second pass on a crop around the first pass's mask, at the training size
    (train.refine); None = when the checkpoint was trained on foot crops (aug.foot_crop_p > 0)."""
    turns: int = 4
    """1 (off), 2 or 4 test-time quarter turns (train.turns). The default, the surest of 4, is
    what benchmarks.photo_like supports for the shipped checkpoint (README): on photo-like
    renders IoU 0.54 -> 0.59, TOC median 0.25 -> 0.12, normal 29 -> 21 deg; on upright ones
    no loss (IoU 0.80 -> 0.81); about 4x the time."""
    turn_mode: str = "best"
    """How the turns are combined: 'fuse' (per pixel) or 'best' (the surest per image kept)."""
