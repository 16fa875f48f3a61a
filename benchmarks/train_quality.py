"""Held-out quality of a predictor checkpoint the way ``train.predict`` runs it.

Full-frame samples of the given scans (display sRGB, 8 bits, no augmentation) go through
``train.predict``'s first pass and, for checkpoints trained on foot crops, its refinement on
the crop around the predicted mask; the metrics of train.metrics are computed at the
shards' full resolution. Prints one table row per checkpoint.

    python -m benchmarks.train_quality data=DIR scans=[scan_07] ckpts=[CKPT,...] [refine=false]
        [by_view=true]

``by_view=true`` adds rows per camera direction (the label's azimuth about the foot: front
within 45 deg of the toes' side, behind within 45 deg of the heel's, side the rest) with the
share of images that read the foot the wrong way round: over the pixels both masks hold, the
predicted TOC x falls where the true one rises (correlation below 0), which is how a photo
behind the heel is read from the toes' end.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from typing import Optional

import numpy as np
import torch
from webdataset.tariterators import tarfile_samples

from foot.io.shards import decode_wds_sample, shard_urls
from train.augment import linear_to_srgb, paper_label, quantise, warp_labels
from train.checkpoint import load_checkpoint, model_from_checkpoint
from train.data import scan_of, side_of
from train.loop import template_box
from foot.config import from_cli, from_dict
from foot.errors import cli_errors
from train.config import TrainConfig
from train.metrics import MetricAccumulator
from train.inference import crop_setting, full_frame
from train.refine import refine


def view_direction(label: dict) -> str | None:
    """'front', 'side' or 'behind': the sample camera's azimuth (degrees about Z, 0 = from +X,
    the toes' side) within 45 deg of the toes' side, of the heel's, or neither; None when the
    label gives no azimuth."""
    az = label.get("camera", {}).get("azimuth_deg")
    if az is None:
        return None
    az = abs((float(az) + 180.0) % 360.0 - 180.0)
    return "front" if az <= 45.0 else "behind" if az >= 135.0 else "side"


def reads_turned(out: dict, lab: dict, min_pixels: int = 50) -> bool | None:
    """Whether the predicted TOC x runs against the true one over the valid pixels of one
    image ((1, C, H, W) tensors): correlation below 0; None with fewer than ``min_pixels``."""
    v = lab["valid"][0, 0]
    if int(v.sum()) < min_pixels:
        return None
    x = torch.stack([out["toc"][0, 0][v], lab["toc"][0, 0][v]]).double()
    return bool(torch.corrcoef(x)[0, 1] < 0)


def samples(data: str, scans: set[str]):
    """(image (1, 3, H, W) display sRGB, labels (1, C, H, W) dict, with ``left`` (1,) when
    the label names the foot's side, and ``paper`` / ``has_paper`` (1,), view direction
    (:func:`view_direction`)) of the scans' samples."""
    for s in tarfile_samples({"url": u} for u in shard_urls(data)):
        label = json.loads(s["json"])
        if scan_of(label) not in scans:
            continue
        _, maps, _ = decode_wds_sample(s)
        rgb = torch.from_numpy(np.ascontiguousarray(maps["rgb"], dtype=np.float32)).permute(2, 0, 1)
        img = quantise(linear_to_srgb(rgb))
        lab = {"mask": torch.from_numpy(np.ascontiguousarray(maps["mask"], dtype=np.float32))[None]}
        for k in ("toc", "normal"):
            lab[k] = torch.from_numpy(np.ascontiguousarray(maps[k], dtype=np.float32)).permute(2, 0, 1)
        hw = img.shape[-2:]
        m = np.array([[1.0, 0, 0], [0, 1.0, 0]])
        lab = warp_labels(lab, m, tuple(hw))
        lab["paper"], lab["has_paper"] = paper_label(maps.get("paper"), m, tuple(hw))
        side = side_of(label)
        if side is not None:
            lab["left"] = torch.tensor(float(side == "left"))
        yield img[None], {k: v[None] for k, v in lab.items()}, view_direction(label)


@torch.no_grad()
def evaluate(ckpt_path: str, data: str, scans: set[str], refine_flag=None) -> dict:
    """Metrics of one checkpoint: ``all`` and per view direction, each with ``turned`` (share
    of images :func:`reads_turned`) and ``images``."""
    ckpt = load_checkpoint(ckpt_path)
    model = model_from_checkpoint(ckpt, ckpt_path).eval()
    cfg = from_dict(TrainConfig, ckpt["config"])
    groups = {g: (MetricAccumulator(template_box(cfg)), []) for g in ("all", "front", "side", "behind")}
    crop = crop_setting(ckpt, refine_flag)
    long_side = max(ckpt["train_size"])
    for img, lab, direction in samples(data, scans):
        raw = full_frame(model, img, long_side, torch.device("cpu"))
        if crop is not None:
            raw = refine(model, img, raw, crop[0], crop[1], 0.5)
        out = dict(raw)
        out["normal"] = torch.nn.functional.normalize(out["normal"], dim=1)
        turned = reads_turned(out, lab)
        for g in ("all", direction) if direction else ("all",):
            groups[g][0].add(out, lab)
            groups[g][1].append(turned)
    result = {}
    for g, (acc, turned) in groups.items():
        judged = [t for t in turned if t is not None]
        result[g] = {**acc.result(), "images": len(turned),
                     "turned": float(np.mean(judged)) if judged else float("nan")} if turned else None
    return {**result, "refine": crop is not None, "step": int(ckpt["step"])}


@dataclass(frozen=True)
class QualityArgs:
    """The benchmark's arguments (ckpts, data and scans are required)."""

    ckpts: tuple[str, ...] = ()
    """Checkpoints to score, a list (one row each)."""
    data: Optional[str] = None
    """Shard folder of the samples."""
    scans: tuple[str, ...] = ()
    """Scan ids whose samples are scored, a list (e.g. the held-out scan_07)."""
    refine: bool = True
    """Refine on the crop around the predicted mask for checkpoints trained on foot crops
    (as train.predict does); false: the first pass only."""
    by_view: bool = False
    """Also a row per camera direction (front, side, behind) with the share read turned."""

    def validate(self) -> None:
        for key in ("ckpts", "data", "scans"):
            if not getattr(self, key):
                raise ValueError(f"{key}= is required (python -m benchmarks.train_quality --help)")


def main(argv=None) -> None:
    with cli_errors():
        a = from_cli(QualityArgs, sys.argv[1:] if argv is None else argv, __doc__)
    print(f"{'checkpoint':40s} {'view':6s} images step refine  IoU  TOC med (mm)  TOC mean  normal med  "
          f"in 1/2 sigma  read turned")
    for p in a.ckpts:
        m = evaluate(p, a.data, set(a.scans), None if a.refine else False)
        for g in ("all", "front", "side", "behind") if a.by_view else ("all",):
            r = m[g]
            if r is None:
                continue
            print(f"{p[-40:]:40s} {g:6s} {r['images']:6d} {m['step']:4d} {str(m['refine']):6s} {r['mask_iou']:.3f} "
                  f"{r['toc_err_median']:.3f} ({r['toc_err_mm_median']:4.1f})  {r['toc_err_mean']:.3f}"
                  f"   {r['normal_err_median_deg']:5.1f} deg   {r['toc_within_1sigma']:.2f}/"
                  f"{r['toc_within_2sigma']:.2f}     {r['turned']:.2f}")


if __name__ == "__main__":
    main()
