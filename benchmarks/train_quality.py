"""Held-out quality of a predictor checkpoint the way ``train.predict`` runs it.

Full-frame samples of the given scans (display sRGB, 8 bits, no augmentation) go through
``train.predict``'s first pass and, for checkpoints trained on foot crops, its refinement on
the crop around the predicted mask; the metrics of train.metrics are computed at the
shards' full resolution. Prints one table row per checkpoint.

    python -m benchmarks.train_quality data=DIR scans=[scan_07] ckpts=[CKPT,...] [refine=false]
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


def samples(data: str, scans: set[str]):
    """(image (1, 3, H, W) display sRGB, labels (1, C, H, W) dict, with ``left`` (1,) when
    the label names the foot's side, and ``paper`` / ``has_paper`` (1,)) of the scans' samples."""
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
        yield img[None], {k: v[None] for k, v in lab.items()}


@torch.no_grad()
def evaluate(ckpt_path: str, data: str, scans: set[str], refine_flag=None) -> dict:
    ckpt = load_checkpoint(ckpt_path)
    model = model_from_checkpoint(ckpt, ckpt_path).eval()
    cfg = from_dict(TrainConfig, ckpt["config"])
    acc = MetricAccumulator(template_box(cfg))
    crop = crop_setting(ckpt, refine_flag)
    long_side = max(ckpt["train_size"])
    for img, lab in samples(data, scans):
        raw = full_frame(model, img, long_side, torch.device("cpu"))
        if crop is not None:
            raw = refine(model, img, raw, crop[0], crop[1], 0.5)
        out = dict(raw)
        out["normal"] = torch.nn.functional.normalize(out["normal"], dim=1)
        acc.add(out, lab)
    return {**acc.result(), "refine": crop is not None, "step": int(ckpt["step"])}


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

    def validate(self) -> None:
        for key in ("ckpts", "data", "scans"):
            if not getattr(self, key):
                raise ValueError(f"{key}= is required (python -m benchmarks.train_quality --help)")


def main(argv=None) -> None:
    with cli_errors():
        a = from_cli(QualityArgs, sys.argv[1:] if argv is None else argv, __doc__)
    print(f"{'checkpoint':40s} step refine  IoU  TOC med (mm)  TOC mean  normal med  in 1/2 sigma")
    for p in a.ckpts:
        m = evaluate(p, a.data, set(a.scans), None if a.refine else False)
        print(f"{p[-40:]:40s} {m['step']:4d} {str(m['refine']):6s} {m['mask_iou']:.3f} "
              f"{m['toc_err_median']:.3f} ({m['toc_err_mm_median']:4.1f})  {m['toc_err_mean']:.3f}"
              f"   {m['normal_err_median_deg']:5.1f} deg   {m['toc_within_1sigma']:.2f}/"
              f"{m['toc_within_2sigma']:.2f}")


if __name__ == "__main__":
    main()
