"""Small tensor helpers shared by the data pipeline, the network and predict."""
from __future__ import annotations

import torch


def unit(x: torch.Tensor, dim: int, eps: float = 1e-12) -> torch.Tensor:
    """x / |x| along ``dim`` (|x| floored at sqrt(eps)); differentiable.

    Same result as ``F.normalize`` but tens of times faster on CPU for a short ``dim`` of
    channels-first maps (``linalg_vector_norm`` takes a slow strided path there).
    """
    return x * torch.rsqrt((x * x).sum(dim, keepdim=True).clamp_min(eps))


def pooled_side(side_logit: torch.Tensor, weight: torch.Tensor) -> torch.Tensor:
    """Per-image footedness logit (B,): the mean of the per-pixel ``side_logit`` (B, 1, H, W)
    weighted by ``weight`` (B, 1, H, W) >= 0 (the mask: its probability or label); 0 (no
    opinion) for an image whose weights sum to 0."""
    w = weight.to(side_logit.dtype)
    return (side_logit * w).sum((1, 2, 3)) / w.sum((1, 2, 3)).clamp_min(1e-6)
