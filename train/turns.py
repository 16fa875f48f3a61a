"""Test-time quarter turns: predict an image turned by 0, 90, 180 and 270 degrees, turn each
result back and fuse them per pixel by the predicted uncertainty.

Maps are the network's head maps (:data:`train.network.HEAD_CHANNELS`, plus ``side_logit`` and
``paper_logit``):
``mask_logit`` and ``toc_logvar`` raw, ``toc``, ``normal``, ``kappa`` activated, each
(B, C, H, W). A quarter turn ``k`` is ``torch.rot90(x, k, dims=(2, 3))``; it moves pixel
(u, v) = (column, row) of a W-wide image to (v, W - 1 - u), so an image-plane vector
(x right, y down) turns as ``(x, y) -> (y, -x)``: camera-frame normals are turned back by
the inverse. TOC values never change.

Fusion, per pixel, over the turns k with mask probabilities p_k:
- mask: the mean probability;
- TOC: weights ``a_k ~ p_k / sigma_k^2`` (per axis), mean ``sum a_k mu_k``, variance of the
  mixture ``sum a_k (sigma_k^2 + (mu_k - mu)^2)`` (disagreement widens it);
- normal: weights ``b_k ~ p_k kappa_k``, the unit mean direction; kappa is the weighted
  mean kappa times the mean resultant length (disagreement lowers it);
- side_logit, paper_logit: the mean logit.

``mode="best"`` keeps instead, per image, the one turn whose prediction is surest: the
lowest median TOC sigma over its foot pixels (mask probability >= 0.5); for a network that
knows only upright feet this turns the photo the way training showed it.
"""
from __future__ import annotations

from typing import Callable

import torch

from train.ops import unit

Maps = dict[str, torch.Tensor]


def turn_normals(normal: torch.Tensor, k: int) -> torch.Tensor:
    """Camera-frame normals (B, 3, H, W) as seen after turning the image by ``k`` quarter
    turns (``torch.rot90(image, k, dims=(2, 3))``); the map's pixels are not moved."""
    x, y, z = normal[:, 0:1], normal[:, 1:2], normal[:, 2:3]
    for _ in range(k % 4):
        x, y = y, -x
    return torch.cat([x, y, z], 1)


def turn_back(maps: Maps, k: int) -> Maps:
    """Maps predicted on an image turned by ``k`` quarter turns, in the unturned image."""
    out = {key: torch.rot90(v, -k, dims=(2, 3)) for key, v in maps.items()}
    if "normal" in out:
        out["normal"] = turn_normals(out["normal"], -k)
    return out


def fuse(passes: list[Maps], eps: float = 1e-6) -> Maps:
    """Per-pixel fusion of maps of the same image (see module doc); one pass is returned as is."""
    if len(passes) == 1:
        return passes[0]
    p = torch.stack([torch.sigmoid(m["mask_logit"]) for m in passes])  # (K, B, 1, H, W)
    prob = p.mean(0).clamp(eps, 1 - eps)
    var = torch.stack([torch.exp(m["toc_logvar"]) for m in passes])
    mu = torch.stack([m["toc"] for m in passes])
    a = (p + eps) / var
    a = a / a.sum(0)
    toc = (a * mu).sum(0)
    toc_var = (a * (var + (mu - toc) ** 2)).sum(0)
    kappa = torch.stack([m["kappa"] for m in passes])
    b = (p + eps) * kappa
    b = b / b.sum(0)
    mean_dir = (b * torch.stack([m["normal"] for m in passes])).sum(0)
    resultant = mean_dir.norm(dim=1, keepdim=True).clamp(0, 1)
    out = {"mask_logit": torch.log(prob) - torch.log1p(-prob), "toc": toc, "toc_logvar": torch.log(toc_var),
           "normal": unit(mean_dir, dim=1), "kappa": (b * kappa).sum(0) * resultant}
    for logit in ("side_logit", "paper_logit"):
        if all(logit in m for m in passes):
            out[logit] = torch.stack([m[logit] for m in passes]).mean(0)
    return out


def surest(passes: list[Maps]) -> Maps:
    """Per image, the pass with the lowest median TOC sigma over its foot pixels."""
    def spread(m: Maps) -> torch.Tensor:  # (B,) median sigma on the foot, inf without one
        fg = torch.sigmoid(m["mask_logit"][:, 0]) >= 0.5
        sig = torch.exp(0.5 * m["toc_logvar"]).mean(1)
        return torch.stack([sig[i][fg[i]].median() if fg[i].any() else sig.new_tensor(float("inf"))
                            for i in range(sig.shape[0])])
    best = torch.stack([spread(m) for m in passes]).argmin(0)  # (B,)
    return {k: torch.stack([passes[int(j)][k][i] for i, j in enumerate(best)]) for k in passes[0]}


def predict_turned(predict: Callable[[torch.Tensor], Maps], images: torch.Tensor, turns: int,
                   mode: str = "fuse") -> Maps:
    """Maps of ``images`` (B, 3, H, W) over the first ``turns`` (1, 2 or 4) quarter turns
    (1: the plain prediction; 2: 0 and 180 deg), fused per pixel (``mode="fuse"``) or the
    surest turn per image (``"best"``). ``predict`` maps images to maps at their own size."""
    if turns not in (1, 2, 4):
        raise ValueError(f"turns must be 1, 2 or 4, got {turns}")
    if mode not in ("fuse", "best"):
        raise ValueError(f"turn mode must be fuse or best, got {mode!r}")
    ks = {1: (0,), 2: (0, 2), 4: (0, 1, 2, 3)}[turns]
    passes = [turn_back(predict(torch.rot90(images, k, dims=(2, 3))), k) for k in ks]
    return fuse(passes) if mode == "fuse" or len(passes) == 1 else surest(passes)
