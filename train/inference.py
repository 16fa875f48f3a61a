"""The work of ``python -m train.predict`` (:mod:`train.predict`: its keys and ``--help``):
images -> prediction EXRs (mask prob, TOC, TOC std, normal, unc), as that module's doc says.

:func:`run_predict` reads every input (a scene through :class:`foot.scene.folder.Scene`, a
folder of photos, a video's frames), predicts them in batches of one size each
(:func:`predict_batch`: resized to ``long_side``, padded to the network's stride, refined on
foot crops (train.refine), over test-time quarter turns (train.turns)) and swaps the output
folder in whole. Maps are numpy (H, W[, C]) at the image size, normals in the OpenCV camera
frame.
"""
from __future__ import annotations

import math
import os
import shutil
import subprocess
import time
from dataclasses import asdict
from pathlib import Path
from typing import Optional

import numpy as np
import torch
import torch.nn.functional as F
from tqdm import tqdm

from foot.config import from_dict
from foot.io.atomic import check_writable, replace_folder, write_json_atomic
from foot.io.exr import write_maps
from foot.io.photo import PhotoError, read_photo
from foot.scene.folder import Scene
from train.checkpoint import checkpoint_path, load_checkpoint, model_from_checkpoint
from train.config import AugConfig, PredictConfig
from train.dist import pick_device
from train.losses import expected_angle
from train.network import FootNet
from train.ops import pooled_side, unit
from train.refine import refine
from train.turns import predict_turned
from train.validate import autocast
from train.viz import grid, panels, save_png

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg")


class PredictError(ValueError):
    """Bad input to predict (the message names the file and the reason)."""


def crop_setting(ckpt: dict, refine_flag: Optional[bool]) -> Optional[tuple[tuple[int, int], AugConfig]]:
    """``((h, w), aug)`` of the refinement pass for a checkpoint, or None (no refinement)."""
    aug = from_dict(AugConfig, (ckpt.get("config") or {}).get("aug") or {})
    if refine_flag is False or (refine_flag is None and aug.foot_crop_p <= 0):
        return None
    h, w = ckpt.get("train_size", [256, 192])
    return (int(h), int(w)), aug


def load_image(path: Path) -> np.ndarray:
    """A photo (any kind :func:`foot.io.photo.read_photo` accepts: 8/16-bit, grey, palette, alpha,
    CMYK) -> (H, W, 3) float32 display sRGB in [0, 1], upright as its EXIF orientation says."""
    try:
        rgb = read_photo(path)
    except PhotoError as e:
        raise PredictError(str(e)) from None
    if rgb.shape[0] < 8 or rgb.shape[1] < 8:
        raise PredictError(f"image {path} is too small ({rgb.shape[1]}x{rgb.shape[0]})")
    return rgb


def input_size(hw: tuple[int, int], long_side: int, multiple: int) -> tuple[tuple[int, int], tuple[int, int]]:
    """(resized (h, w), padded (h, w)) of an image of size ``hw`` for the network."""
    s = long_side / max(hw)
    h, w = max(1, round(hw[0] * s)), max(1, round(hw[1] * s))
    return (h, w), (math.ceil(h / multiple) * multiple, math.ceil(w / multiple) * multiple)


@torch.no_grad()
def full_frame(model: FootNet, x: torch.Tensor, long_side: int, device: torch.device,
               amp: bool = True, channels_last: bool = False) -> dict[str, torch.Tensor]:
    """Images (B, 3, H, W) -> head maps (train.network.HEAD_CHANNELS and ``side_logit`` when the
    network has it) resized back to (H, W)."""
    hw = tuple(x.shape[-2:])
    (h, w), (ph, pw) = input_size(hw, long_side, model.multiple)
    x = F.interpolate(x, size=(h, w), mode="bilinear", align_corners=False, antialias=True)
    x = F.pad(x.clamp(0, 1), (0, pw - w, 0, ph - h))
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    with autocast(device, amp):
        out = model(x)
    return {k: F.interpolate(v[:, :, :h, :w].float(), size=hw, mode="bilinear",
                             align_corners=False) for k, v in out.items()}


@torch.no_grad()
def predict_raw(model: FootNet, x: torch.Tensor, long_side: int, device: torch.device, amp: bool = True,
                threshold: float = 0.5, channels_last: bool = False,
                crop: Optional[tuple[tuple[int, int], AugConfig]] = None, turns: int = 1,
                turn_mode: str = "fuse") -> dict[str, torch.Tensor]:
    """Images (B, 3, H, W) display sRGB -> raw head maps (B, C, H, W) at the image size:
    the full frame, refined on foot crops with ``crop`` ((h, w), aug: train.refine), over
    ``turns`` test-time quarter turns fused per pixel or the surest one kept (``turn_mode``,
    train.turns)."""

    def one_pass(xk: torch.Tensor) -> dict[str, torch.Tensor]:
        raw = full_frame(model, xk, long_side, device, amp, channels_last)
        return raw if crop is None else refine(model, xk, raw, crop[0], crop[1], threshold, amp, channels_last)

    return predict_turned(one_pass, x, turns, turn_mode)


def predict_batch(model: FootNet, images: list[np.ndarray], long_side: int,
                  device: torch.device, amp: bool = True, threshold: float = 0.5,
                  channels_last: bool = False, crop: Optional[tuple[tuple[int, int], AugConfig]] = None,
                  turns: int = 1, turn_mode: str = "fuse") -> list[dict]:
    """Images (H, W, 3) of one size -> per image maps at that size (see module doc and
    :func:`predict_raw`)."""
    x = torch.from_numpy(np.stack(images)).permute(0, 3, 1, 2).to(device)
    raw = predict_raw(model, x, long_side, device, amp, threshold, channels_last, crop, turns, turn_mode)
    return [maps_of(raw, i, threshold) for i in range(len(images))]


def maps_of(raw: dict[str, torch.Tensor], i: int, threshold: float) -> dict:
    """Image ``i``'s output maps (numpy, (H, W[, C])) from raw head maps (B, C, H, W), and
    its pooled ``left_prob`` (float) when the network has a footedness head; ``paper`` (H, W)
    the probability that a pixel is the sheet under the foot, with the paper head."""
    prob = torch.sigmoid(raw["mask_logit"][i:i + 1])
    fg = (prob >= threshold).float()
    hwc = lambda t: np.ascontiguousarray(t[0].permute(1, 2, 0).cpu().numpy())  # noqa: E731
    maps = {"mask": hwc(prob)[..., 0], "toc": hwc(raw["toc"][i:i + 1].clamp(0, 1) * fg),
            "toc_std": hwc(torch.exp(0.5 * raw["toc_logvar"][i:i + 1])),
            "normal": hwc(unit(raw["normal"][i:i + 1], dim=1) * fg),
            "normal_unc": hwc(torch.rad2deg(expected_angle(raw["kappa"][i:i + 1])))[..., 0]}
    if "side_logit" in raw:
        side = raw["side_logit"][i:i + 1]
        maps["left"] = hwc(torch.sigmoid(side))[..., 0]
        maps["left_prob"] = float(torch.sigmoid(pooled_side(side, prob * fg))[0])
    if "paper_logit" in raw:
        maps["paper"] = hwc(torch.sigmoid(raw["paper_logit"][i:i + 1]))[..., 0]
    return maps


def list_inputs(cfg: PredictConfig) -> tuple[list[tuple[str, Path]], Path]:
    """(output name, image path) of every input, sorted, and the output folder. A scene is
    read through :class:`foot.scene.folder.Scene` (its views, in any layout it accepts)."""
    given = [k for k in ("scene", "images", "video") if getattr(cfg, k)]
    if len(given) != 1:
        raise PredictError(f"give exactly one of scene=, images=, video= (got {given or 'none'})")
    if cfg.scene:
        items = scene_inputs(Path(cfg.scene))
        return items, Path(cfg.out or Path(cfg.scene) / "pred")
    if cfg.images:
        if not cfg.out:
            raise PredictError("images= needs out=DIR")
        folder, out = Path(cfg.images), Path(cfg.out)
    else:
        if not cfg.out:
            raise PredictError("video= needs out=DIR")
        folder, out = extract_frames(Path(cfg.video), Path(cfg.out) / "frames"), Path(cfg.out)
    if not folder.is_dir():
        raise PredictError(f"image folder not found: {folder}")
    paths = sorted(p for p in folder.iterdir() if p.suffix.lower() in IMAGE_SUFFIXES)
    if not paths:
        raise PredictError(f"no .png/.jpg images in {folder}")
    return [(p.stem, p) for p in paths], out


def scene_inputs(folder: Path) -> list[tuple[str, Path]]:
    """(view name, image) of a scene read through :class:`foot.scene.folder.Scene` (any layout it
    accepts); a folder of photos without cameras yet (``rgb/`` or ``images/``) is listed."""
    if not folder.is_dir():
        raise PredictError(f"scene folder not found: {folder}")
    try:
        scene = Scene(folder)
        names = scene.names()
    except FileNotFoundError:   # no cameras: photos awaiting calibration
        sub = next((folder / s for s in ("rgb", "images") if (folder / s).is_dir()), folder / "rgb")
        if not sub.is_dir():
            raise PredictError(f"image folder not found: {sub}") from None
        return [(p.stem, p) for p in sorted(sub.iterdir()) if p.suffix.lower() in IMAGE_SUFFIXES]
    items = [(n, scene.image_path(n)) for n in names]
    missing = [str(p) for _, p in items if not p.is_file()]
    if missing:
        raise PredictError(f"{folder}: images missing for {len(missing)} views: {missing[:3]}")
    # a lens-distorted capture is predicted on its undistorted image (the scene's pinhole camera)
    return [(n, p if scene.distortion(n).is_identity else _undistorted(scene, n)) for n, p in items]


def _undistorted(scene, name: str):
    """A loader of view ``name``'s undistorted image as (H, W, 3) float32 sRGB in [0, 1]."""
    return lambda: scene.image(name).astype(np.float32) / 255.0


def check_output_folder(out: Path) -> None:
    """``out`` must be new, empty or an earlier predict output (it is replaced as a whole)."""
    if out.is_dir() and any(out.iterdir()) and not (out / "predict.json").is_file():
        raise PredictError(f"out={out} exists and holds files that are not predictions "
                           "(no predict.json): give a new or empty folder")
    check_writable(out.parent)  # an unwritable place fails here, before any work


def swap_in(stage: Path, out: Path, keep: tuple[str, ...] = ("frames",)) -> None:
    """Replace ``out`` by ``stage`` (renames; a failure leaves the old ``out``). Subfolders
    named in ``keep`` (extracted video frames) move over from the old ``out``."""
    if out.exists():
        for name in keep:
            if (out / name).exists():
                (out / name).rename(stage / name)
    replace_folder(stage, out)


def extract_frames(video: Path, folder: Path) -> Path:
    """Frames of a video as PNGs via ffmpeg (must be on PATH)."""
    if not video.is_file():
        raise PredictError(f"video not found: {video}")
    if shutil.which("ffmpeg") is None:
        raise PredictError(f"cannot read video {video}: ffmpeg is not installed")
    folder.mkdir(parents=True, exist_ok=True)
    r = subprocess.run(["ffmpeg", "-loglevel", "error", "-y", "-i", str(video),
                        str(folder / "%05d.png")], capture_output=True, text=True)
    if r.returncode != 0:
        raise PredictError(f"ffmpeg cannot read video {video}: {r.stderr.strip()[-300:]}")
    return folder


def run_predict(cfg: PredictConfig) -> dict:
    """Predict every input image; returns the summary written to ``OUT/predict.json``."""
    items, out = list_inputs(cfg)
    check_output_folder(out)
    try:
        path = checkpoint_path(cfg.ckpt)
        ckpt = load_checkpoint(path)
    except (FileNotFoundError, ValueError) as e:
        raise PredictError(str(e)) from e
    device = pick_device(cfg.device)
    model = model_from_checkpoint(ckpt, str(path)).to(device)
    if cfg.channels_last:
        model = model.to(memory_format=torch.channels_last)
    if cfg.turns not in (1, 2, 4):
        raise PredictError(f"turns must be 1, 2 or 4, got {cfg.turns}")
    if cfg.turn_mode not in ("fuse", "best"):
        raise PredictError(f"turn_mode must be fuse or best, got {cfg.turn_mode!r}")
    long_side = cfg.long_side or max(ckpt.get("train_size", [256, 192]))
    crop = crop_setting(ckpt, cfg.refine)
    t0 = time.perf_counter()
    by_size: dict[tuple, list[tuple[str, np.ndarray]]] = {}
    for name, p in items:  # read (and validate) everything first: one bad file stops before writing
        img = load_image(p) if isinstance(p, Path) else p()
        by_size.setdefault(img.shape[:2], []).append((name, img))
    stage = out.with_name(f".{out.name}.tmp{os.getpid()}")
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    try:
        summary = _predict_into(stage, model, by_size, len(items), long_side, device, crop, cfg)
        summary.update({"n_images": len(items), "seconds": time.perf_counter() - t0, "ckpt": str(path), "ckpt_step": int(ckpt["step"]),
                        "train_config": ckpt.get("config"), "long_side": long_side, "refine": crop is not None,
                        "outputs": [f"{name}.exr" for name, _ in items]})
        write_json_atomic(stage / "predict.json", summary)
        swap_in(stage, out)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return summary


def _predict_into(stage: Path, model, by_size: dict, n: int, long_side: int, device, crop, cfg) -> dict:
    """Predict every image of ``by_size`` (size -> [(name, image)]) into ``stage``."""
    bar = tqdm(total=n, desc="predict", dynamic_ncols=True)
    sides: dict[str, float] = {}
    for items in by_size.values():
        for i in range(0, len(items), cfg.batch_size):
            chunk = items[i:i + cfg.batch_size]
            preds = predict_batch(model, [im for _, im in chunk], long_side, device, cfg.amp,
                                  cfg.threshold, cfg.channels_last, crop, cfg.turns, cfg.turn_mode)
            for (name, img), maps in zip(chunk, preds):
                if "left_prob" in maps:
                    sides[name] = maps.pop("left_prob")
                write_maps(stage / f"{name}.exr", maps, float_normals=True)
                if cfg.previews:
                    save_png(stage / "previews" / f"{name}.png", grid([panels(img, maps, maps["mask"])]))
            bar.update(len(chunk))
    bar.close()
    return {"config": asdict(cfg), **({"left_prob": sides} if sides else {})}
