"""One validation pass: metrics over the held-out scans and a PNG grid of the first batch."""
from __future__ import annotations

import contextlib

import numpy as np
import torch
from torch.utils.data import DataLoader

from train.config import LossConfig
from train.data import StreamSpec, ValStream
from train.losses import expected_angle, total_loss
from train.metrics import MetricAccumulator
from train.viz import grid, panels, to_u8


def autocast(device: torch.device, enabled: bool):
    """Mixed precision context on CUDA (bfloat16 when supported, else float16); no-op on CPU."""
    if device.type != "cuda" or not enabled:
        return contextlib.nullcontext()
    dtype = torch.bfloat16 if torch.cuda.is_bf16_supported() else torch.float16
    return torch.autocast("cuda", dtype=dtype)


def to_device(batch: dict, device: torch.device) -> dict:
    """Move the tensors of a batch to ``device``; other values unchanged."""
    return {k: v.to(device, non_blocking=True) if torch.is_tensor(v) else v for k, v in batch.items()}


def grid_rows(batch: dict, out: dict, n: int = 4) -> list[list[np.ndarray]]:
    """Per sample: image, TOC pred|gt, TOC std, normal pred|gt, normal unc, mask pred|gt."""
    rows = []
    for i in range(min(n, batch["image"].shape[0])):
        hwc = lambda t: t[i].detach().float().cpu().permute(1, 2, 0).numpy()  # noqa: E731
        prob = torch.sigmoid(out["mask_logit"][i, 0]).float().cpu().numpy()
        gt_mask = batch["mask"][i, 0].cpu().numpy()
        pred = {"toc": hwc(out["toc"]), "toc_std": np.exp(0.5 * hwc(out["toc_logvar"])),
                "normal": hwc(out["normal"]),
                "normal_unc": np.degrees(expected_angle(out["kappa"][i, 0]).float().cpu().numpy())}
        p = panels(hwc(batch["image"]), pred, prob)
        g = panels(hwc(batch["image"]), {"toc": hwc(batch["toc"]), "normal": hwc(batch["normal"])},
                   gt_mask)
        # p: image, toc, toc_std, normal, normal_unc, mask; g: image, toc, normal, mask
        rows.append([p[0], p[1], g[1], p[2], p[3], g[2], p[4], p[5], to_u8(gt_mask)])
    return rows


@torch.no_grad()
def validate(model: torch.nn.Module, spec: StreamSpec, max_samples: int, workers: int,
             device: torch.device, amp: bool, loss_cfg: LossConfig,
             toc_box_m: tuple[float, float, float]) -> tuple[dict, np.ndarray | None]:
    """Metrics (see :mod:`train.metrics`, plus ``loss`` and ``skipped``) and the grid picture
    (uint8 (H, W, 3), None without validation samples). The model is left in train mode."""
    model.eval()
    acc = MetricAccumulator(toc_box_m)
    loader = DataLoader(ValStream(spec, max_samples), batch_size=None, num_workers=workers)
    losses, skipped, picture, n = [], 0, None, 0
    try:
        for batch in loader:
            skipped += batch["skipped"]
            batch = to_device(batch, device)
            with autocast(device, amp):
                out = model(batch["image"])
            loss, _ = total_loss(out, batch, loss_cfg)
            losses.append(float(loss))
            acc.add(out, batch)
            n += batch["image"].shape[0]
            if picture is None:
                picture = grid(grid_rows(batch, out))
    finally:
        model.train()
    metrics = acc.result()
    metrics.update(loss=float(np.mean(losses)) if losses else float("nan"), skipped=skipped,
                   n_samples=n)
    return metrics, picture
