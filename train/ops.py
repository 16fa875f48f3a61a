"""Small tensor helpers shared by the data pipeline, the network and predict."""
from __future__ import annotations

import torch


def unit(x: torch.Tensor, dim: int, eps: float = 1e-12) -> torch.Tensor:
    """x / |x| along ``dim`` (|x| floored at sqrt(eps)); differentiable.

    Same result as ``F.normalize`` but tens of times faster on CPU for a short ``dim`` of
    channels-first maps (``linalg_vector_norm`` takes a slow strided path there).
    """
    return x * torch.rsqrt((x * x).sum(dim, keepdim=True).clamp_min(eps))
