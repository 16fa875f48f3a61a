"""Losses of the predictor: mask BCE, TOC Gaussian NLL, angular vMF NLL for normals.

Shapes: maps are (B, C, H, W); ``valid`` (B, 1, H, W) bool marks foot pixels with labels.
TOC NLL (FOCUS): per pixel ``sum_axes (mu - toc)^2 / sigma^2 + log sigma^2`` with
``log sigma^2`` predicted, averaged over valid pixels. Normal NLL (Bae et al. 2021, "AL"):
``-log(kappa^2 + 1) + kappa * theta + log(1 + exp(-kappa * pi))`` with theta the angle
between predicted and true normal, averaged over valid pixels. Its expected angular error is
:func:`expected_angle` (radians).
"""
from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from train.config import LossConfig


def _masked_mean(x: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Mean of x (B, 1, H, W) over valid pixels; 0 (with a graph) when none is valid."""
    v = valid.to(x.dtype)
    return (x * v).sum() / v.sum().clamp_min(1.0)


def toc_nll(mu: torch.Tensor, logvar: torch.Tensor, toc: torch.Tensor,
            valid: torch.Tensor, beta: float = 0.0) -> torch.Tensor:
    """Gaussian NLL (without the constant and the 1/2) of TOC, mean over valid pixels.

    mu, logvar, toc: (B, 3, H, W); valid (B, 1, H, W) bool -> scalar. ``beta`` > 0 weights
    each term by the detached ``sigma^(2 beta)`` (beta-NLL, Seitzer et al. 2022), which keeps
    the mean learning where the predicted variance is large; 0 is the plain NLL.
    """
    per_axis = (mu - toc) ** 2 * torch.exp(-logvar) + logvar
    if beta:
        per_axis = per_axis * torch.exp(beta * logvar.detach())
    return _masked_mean(per_axis.sum(1, keepdim=True), valid)


def angle_between(n_pred: torch.Tensor, n_true: torch.Tensor, eps: float = 1e-6) -> torch.Tensor:
    """Angle (radians) between unit vectors (B, 3, H, W) -> (B, 1, H, W); finite gradients."""
    dot = (n_pred * n_true).sum(1, keepdim=True).clamp(-1 + eps, 1 - eps)
    return torch.acos(dot)


def normal_nll(n_pred: torch.Tensor, kappa: torch.Tensor, n_true: torch.Tensor,
               valid: torch.Tensor) -> torch.Tensor:
    """Angular vMF NLL of Bae et al. 2021; n (B, 3, H, W) unit, kappa (B, 1, H, W) > 0."""
    theta = angle_between(n_pred, n_true)
    per_pixel = -torch.log(kappa ** 2 + 1) + kappa * theta + F.softplus(-kappa * math.pi)
    return _masked_mean(per_pixel, valid)


def expected_angle(kappa: torch.Tensor) -> torch.Tensor:
    """E[theta] (radians) of the angular vMF ``p(theta) ~ exp(-kappa theta) sin(theta)`` on
    [0, pi]: ``2 kappa / (kappa^2 + 1) + pi / (1 + exp(kappa pi))``. Any shape."""
    return 2 * kappa / (kappa ** 2 + 1) + math.pi * torch.sigmoid(-kappa * math.pi)


def mask_bce(logit: torch.Tensor, coverage: torch.Tensor) -> torch.Tensor:
    """Binary cross-entropy of the mask logit (B, 1, H, W) against coverage 0..1, all pixels."""
    return F.binary_cross_entropy_with_logits(logit, coverage)


def side_bce(logit: torch.Tensor, left: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """Footedness BCE of the per-pixel logit (B, 1, H, W) against each image's label
    ``left`` (B,) (1 = left foot), mean over valid (foot) pixels."""
    target = left.to(logit.dtype)[:, None, None, None].expand_as(logit)
    per_pixel = F.binary_cross_entropy_with_logits(logit, target, reduction="none")
    return _masked_mean(per_pixel, valid)


def paper_bce(logit: torch.Tensor, paper: torch.Tensor, has: torch.Tensor) -> torch.Tensor:
    """Sheet-of-paper BCE of the logit (B, 1, H, W) against the label ``paper`` (B, 1, H, W)
    0/1, mean over every pixel of the images that carry the label (``has`` (B,) 0/1); 0 (with
    a graph) when none does."""
    per_pixel = F.binary_cross_entropy_with_logits(logit, paper.to(logit.dtype), reduction="none")
    return _masked_mean(per_pixel, has.to(torch.bool)[:, None, None, None].expand_as(logit))


def total_loss(out: dict[str, torch.Tensor], batch: dict[str, torch.Tensor],
               cfg: LossConfig) -> tuple[torch.Tensor, dict[str, float]]:
    """Weighted sum of the losses and their values (floats, for logging); the footedness
    term joins when the network has the head and the batch a ``left`` label, the paper term
    when it has the paper head and the batch ``paper`` / ``has_paper``."""
    valid = batch["valid"]
    terms = {
        "mask": mask_bce(out["mask_logit"], batch["mask"]),
        "toc": toc_nll(out["toc"], out["toc_logvar"], batch["toc"], valid, cfg.toc_beta),
        "normal": normal_nll(out["normal"], out["kappa"], batch["normal"], valid),
    }
    weights = {"mask": cfg.mask, "toc": cfg.toc, "normal": cfg.normal}
    if "side_logit" in out and "left" in batch:
        terms["side"], weights["side"] = side_bce(out["side_logit"], batch["left"], valid), cfg.side
    if "paper_logit" in out and "has_paper" in batch:
        terms["paper"] = paper_bce(out["paper_logit"], batch["paper"], batch["has_paper"])
        weights["paper"] = cfg.paper
    loss = sum(weights[k] * terms[k] for k in terms)
    for head, term in (("side_logit", "side"), ("paper_logit", "paper")):
        if head in out and term not in terms:  # no labels: the head takes part at zero weight
            loss = loss + 0.0 * out[head].mean()  # (DDP needs every parameter in the graph)
    return loss, {k: float(v.detach()) for k, v in terms.items()}
