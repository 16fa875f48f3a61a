"""Validation metrics of the predictor, pooled over all pixels of a validation pass.

- ``mask_iou``: IoU of predicted probability > 0.5 against label coverage > 0.5.
- ``toc_err_median/mean``: Euclidean TOC error (TOC units) on valid label pixels;
  ``toc_err_mm_median/mean``: the same after scaling each axis by the template box (mm).
- ``normal_err_median/mean_deg``: angle between predicted and label normals.
- ``toc_within_1sigma/2sigma``: fraction of per-axis TOC errors within 1 and 2 predicted
  sigmas (a calibrated Gaussian gives 0.683 and 0.954).
- ``normal_unc_mean_deg``: mean predicted expected angular error, beside the true mean.
- ``side_accuracy``: share of images with foot pixels whose footedness (the side logit
  pooled over the label's foot pixels) is right (NaN without the head or labels).
- ``paper_iou``: IoU of the paper head's probability > 0.5 against the ``paper`` label, over
  the images that carry the label (NaN without the head, labels or any paper).
"""
from __future__ import annotations

import numpy as np
import torch

from train.losses import angle_between, expected_angle
from train.ops import pooled_side


class MetricAccumulator:
    """Collects per-pixel errors batch by batch; :meth:`result` returns the metric dict."""

    def __init__(self, toc_box_m: tuple[float, float, float]):
        self.box_mm = np.asarray(toc_box_m, dtype=np.float64) * 1000.0
        self.inter = self.union = 0
        self.paper_inter = self.paper_union = 0
        self.toc_err: list[np.ndarray] = []
        self.toc_err_mm: list[np.ndarray] = []
        self.z: list[np.ndarray] = []
        self.ang: list[np.ndarray] = []
        self.unc: list[np.ndarray] = []
        self.side_right: list[np.ndarray] = []

    @torch.no_grad()
    def add(self, out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor]) -> None:
        """out: network outputs, batch: labels (both (B, C, H, W) tensors)."""
        pred = torch.sigmoid(out["mask_logit"]) > 0.5
        gt = batch["mask"] > 0.5
        self.inter += int((pred & gt).sum())
        self.union += int((pred | gt).sum())
        v = batch["valid"][:, 0]
        diff = (out["toc"] - batch["toc"]).permute(0, 2, 3, 1)[v].double().cpu().numpy()  # (N, 3)
        sigma = torch.exp(0.5 * out["toc_logvar"]).permute(0, 2, 3, 1)[v].double().cpu().numpy()
        self.toc_err.append(np.linalg.norm(diff, axis=1))
        self.toc_err_mm.append(np.linalg.norm(diff * self.box_mm, axis=1))
        self.z.append((np.abs(diff) / sigma).ravel())
        ang = angle_between(out["normal"], batch["normal"])[:, 0][v]
        self.ang.append(np.degrees(ang.double().cpu().numpy()))
        self.unc.append(np.degrees(expected_angle(out["kappa"])[:, 0][v].double().cpu().numpy()))
        if "side_logit" in out and "left" in batch:
            seen = v.flatten(1).any(1)
            left = pooled_side(out["side_logit"].float(), batch["valid"]) > 0
            self.side_right.append((left == (batch["left"] > 0.5))[seen].cpu().numpy())
        if "paper_logit" in out and "has_paper" in batch:
            has = batch["has_paper"] > 0.5
            p, g = (out["paper_logit"] > 0)[has], (batch["paper"] > 0.5)[has]
            self.paper_inter += int((p & g).sum())
            self.paper_union += int((p | g).sum())

    def result(self) -> dict[str, float]:
        """Metric dict (floats; NaN where there were no valid pixels)."""
        cat = lambda xs: np.concatenate(xs) if xs else np.zeros(0)  # noqa: E731
        te, tm, z, ang, unc, side = map(cat, (self.toc_err, self.toc_err_mm, self.z, self.ang, self.unc,
                                              self.side_right))
        stat = lambda x, f: float(f(x)) if x.size else float("nan")  # noqa: E731
        return {
            "mask_iou": self.inter / self.union if self.union else float("nan"),
            "toc_err_median": stat(te, np.median), "toc_err_mean": stat(te, np.mean),
            "toc_err_mm_median": stat(tm, np.median), "toc_err_mm_mean": stat(tm, np.mean),
            "normal_err_median_deg": stat(ang, np.median), "normal_err_mean_deg": stat(ang, np.mean),
            "normal_unc_mean_deg": stat(unc, np.mean),
            "toc_within_1sigma": stat(z <= 1.0, np.mean), "toc_within_2sigma": stat(z <= 2.0, np.mean),
            "side_accuracy": stat(side.astype(float), np.mean), "n_pixels": int(te.size),
            "paper_iou": self.paper_inter / self.paper_union if self.paper_union else float("nan"),
        }
