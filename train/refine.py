"""Second prediction pass on the foot: crop around the first pass's mask, predict, paste back.

A network trained with ``aug.foot_crop_p > 0`` sees the foot filling most of the frame; at
inference :func:`refine` finds the bounding box of the first (full-frame) pass's mask, crops
the image with :func:`train.augment.foot_matrix` (no jitter: margin ``sqrt(lo * hi)`` of
``aug.foot_margin``, no rotation, the training image size), predicts again and warps the
outputs back to the image. Pixels outside the crop keep the first pass's values. The crop has
no rotation or mirror, so camera-frame normals need no change; TOCs never change.
"""
from __future__ import annotations

import numpy as np
import torch

from train.augment import _warp, foot_box, foot_matrix, prefilter
from train.config import AugConfig
from train.validate import autocast


def invert_affine(m: np.ndarray) -> np.ndarray:
    """Inverse of a 2x3 affine ``q = A p + b`` -> ``p = A^-1 q - A^-1 b`` (2x3)."""
    a_inv = np.linalg.inv(m[:, :2])
    return np.concatenate([a_inv, (-a_inv @ m[:, 2])[:, None]], axis=1)


def crop_images(images: torch.Tensor, prob: torch.Tensor, crop_hw: tuple[int, int], aug: AugConfig,
                threshold: float) -> tuple[torch.Tensor, list[int], list[np.ndarray]]:
    """Foot crops of display-sRGB ``images`` (B, 3, H, W) around ``prob`` (B, 1, H, W) >= threshold.

    Returns the crops (B', 3, h, w) with (h, w) = crop_hw, the batch indices they come from
    (images without a mask pixel are skipped) and their affines (source -> crop pixels)."""
    crops, index, mats = [], [], []
    hw = tuple(images.shape[-2:])
    for i in range(images.shape[0]):
        box = foot_box(prob[i, 0].cpu().numpy(), threshold)
        if box is None:
            continue
        m = foot_matrix(hw, crop_hw, box, aug)
        small, m_small = prefilter(images[i].cpu(), m)
        crops.append(_warp(small, m_small, crop_hw, "bilinear").clamp(0, 1))
        index.append(i)
        mats.append(m)
    if not crops:
        return images.new_zeros((0, 3) + tuple(crop_hw)), [], []
    return torch.stack(crops), index, mats


@torch.no_grad()
def refine(model: torch.nn.Module, images: torch.Tensor, full: dict[str, torch.Tensor],
           crop_hw: tuple[int, int], aug: AugConfig, threshold: float, amp: bool = True,
           channels_last: bool = False) -> dict[str, torch.Tensor]:
    """Refine the first pass ``full`` (the network's head maps, :func:`train.network.head_channels`,
    (B, C, H, W) at the image size; ``toc``/``normal``/``kappa`` activated, ``mask_logit``/
    ``toc_logvar``/``side_logit`` raw) on foot crops of ``images`` (B, 3, H, W); returns the merged maps (same shapes).
    ``paper_logit`` keeps the first pass's values: the sheet reaches past the foot's crop."""
    prob = torch.sigmoid(full["mask_logit"])
    crops, index, mats = crop_images(images, prob, crop_hw, aug, threshold)
    if not index:
        return full
    device = images.device
    x = crops.to(device)
    if channels_last:
        x = x.contiguous(memory_format=torch.channels_last)
    with autocast(device, amp):
        out = model(x)
    hw = tuple(images.shape[-2:])
    merged = {k: v.clone() for k, v in full.items()}
    for j, (i, m) in enumerate(zip(index, mats)):
        inv = invert_affine(m)
        inside = _warp(torch.ones(1, *crop_hw), inv, hw, "bilinear").to(device) > 0.999
        for k in set(merged) - {"paper_logit"}:  # the sheet reaches past the foot's crop: the full frame's
            back = _warp(out[k][j].float().cpu(), inv, hw, "bilinear").to(device)
            merged[k][i] = torch.where(inside, back, merged[k][i])
    return merged
