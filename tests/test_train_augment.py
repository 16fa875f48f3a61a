"""Augmentation: sRGB curve, warp conventions, normals that agree with the warped geometry."""
from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from train.augment import crop_matrix, linear_to_srgb, make_example, normal_rotation, warp_labels
from train.config import AugConfig


def test_srgb_curve_matches_the_standard():
    x = torch.tensor([0.0, 0.001, 0.0031308, 0.18, 0.5, 1.0, 2.0])
    y = linear_to_srgb(x).numpy()
    xn = x.numpy()
    ref = np.where(xn <= 0.0031308, 12.92 * xn, 1.055 * np.minimum(xn, 1) ** (1 / 2.4) - 0.055)
    np.testing.assert_allclose(y, np.minimum(ref, 1.0), atol=1e-6)
    assert abs(y[4] - 0.735357) < 1e-5 and y[-1] == pytest.approx(1.0)


def test_identity_crop_is_identity():
    m = crop_matrix((80, 64), (80, 64))
    np.testing.assert_allclose(m, [[1, 0, 0], [0, 1, 0]], atol=1e-12)
    x = torch.rand(1, 80, 64, generator=torch.Generator().manual_seed(0))
    out = warp_labels({"mask": torch.ones(1, 80, 64), "depth": x}, m, (80, 64))
    torch.testing.assert_close(out["depth"], x, atol=1e-4, rtol=0)


def plane_maps(k: np.ndarray, hw: tuple[int, int], n: np.ndarray):
    """Planar depth (H, W) and constant normal of the plane n . X = n_z through (0, 0, 1)."""
    jj, ii = np.meshgrid(np.arange(hw[1]) + 0.5, np.arange(hw[0]) + 0.5)
    rays = np.stack([jj, ii, np.ones_like(jj)], -1) @ np.linalg.inv(k).T
    depth = n[2] / (rays @ n)
    return depth, np.broadcast_to(n, hw + (3,))


def normals_from_depth(depth: np.ndarray, k: np.ndarray, valid: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals facing the camera from a planar depth map; and where they are defined."""
    h, w = depth.shape
    jj, ii = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    pts = depth[..., None] * (np.stack([jj, ii, np.ones_like(jj)], -1) @ np.linalg.inv(k).T)
    du, dv = pts[1:-1, 2:] - pts[1:-1, :-2], pts[2:, 1:-1] - pts[:-2, 1:-1]
    n = np.cross(du, dv)
    with np.errstate(invalid="ignore", divide="ignore"):
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
    n *= -np.sign((n * pts[1:-1, 1:-1]).sum(-1, keepdims=True))
    ok = valid[1:-1, 1:-1] & valid[1:-1, 2:] & valid[1:-1, :-2] & valid[2:, 1:-1] & valid[:-2, 1:-1]
    return n, ok


@pytest.mark.parametrize("theta_deg,flip", [(30.0, False), (-20.0, True), (0.0, True)])
def test_warped_normals_agree_with_warped_depth(theta_deg, flip):
    src_hw, out_hw, f = (80, 64), (64, 48), 70.0
    k = np.array([[f, 0, 32.0], [0, f, 40.0], [0, 0, 1]])
    n = np.array([0.35, -0.45, -1.0])
    n /= np.linalg.norm(n)
    depth, normal = plane_maps(k, src_hw, n)
    m = crop_matrix(src_hw, out_hw, zoom=1.3, center=(30.0, 43.0), theta=math.radians(theta_deg), flip=flip)
    labels = {"mask": torch.ones(1, *src_hw), "depth": torch.from_numpy(depth[None]).float(),
              "normal": torch.from_numpy(np.ascontiguousarray(normal.transpose(2, 0, 1))).float()}
    out = warp_labels(labels, m, out_hw)
    a, b = m[:, :2], m[:, 2]
    s = math.sqrt(abs(np.linalg.det(a)))
    c = a @ k[:2, 2] + b
    k2 = np.array([[s * f, 0, c[0]], [0, s * f, c[1]], [0, 0, 1]])
    valid = out["valid"][0].numpy()
    n_geo, ok = normals_from_depth(out["depth"][0].double().numpy(), k2, valid)
    n_aug = out["normal"].permute(1, 2, 0).double().numpy()[1:-1, 1:-1]
    ang = np.degrees(np.arccos(np.clip((n_geo * n_aug).sum(-1), -1, 1)))[ok]
    assert ok.sum() > 0.5 * ok.size
    # interior pixels exact; the few at the crop border resample from partial neighbourhoods
    assert np.median(ang) < 0.2 and np.percentile(ang, 98) < 1.0, (np.median(ang), np.percentile(ang, 98))
    if theta_deg != 0.0 or flip:  # the unrotated normal would be wrong: the test can fail
        stale = np.degrees(np.arccos(np.clip(n_geo[ok] @ n, -1, 1)))
        assert np.median(stale) > 10.0


def test_flip_mirrors_toc_without_changing_values_and_negates_normal_x():
    rng = np.random.default_rng(3)
    hw = (16, 12)
    mask = (rng.random(hw) > 0.3).astype(np.float32)
    toc = rng.random((3,) + hw).astype(np.float32) * mask
    nrm = rng.normal(size=(3,) + hw)
    nrm = (nrm / np.linalg.norm(nrm, axis=0)).astype(np.float32)
    m = crop_matrix(hw, hw, flip=True)
    np.testing.assert_allclose(normal_rotation(m), np.diag([-1.0, 1.0]), atol=1e-12)
    out = warp_labels({"mask": torch.from_numpy(mask)[None], "toc": torch.from_numpy(toc),
                       "normal": torch.from_numpy(nrm)}, m, hw)
    v = out["valid"][0].numpy()
    np.testing.assert_array_equal(v, mask[:, ::-1] > 0.5)
    np.testing.assert_allclose(out["toc"].numpy()[:, v], toc[:, :, ::-1][:, v], atol=1e-5)
    flipped = nrm[:, :, ::-1] * np.array([-1, 1, 1])[:, None, None]
    np.testing.assert_allclose(out["normal"].numpy()[:, v], flipped[:, v], atol=1e-4)


def _box_maps(rng, toc_value: float = 0.5, hw=(80, 60)) -> dict:
    """Decoded sample maps of a box-shaped foot (rows 20-60, columns 15-45) of constant TOC
    ``toc_value`` and normal (0, 0, -1), on a random image."""
    mask = np.zeros(hw, np.float32)
    mask[20:60, 15:45] = 1
    toc = np.where(mask[..., None] > 0, toc_value, 0.0).astype(np.float32) * np.ones(3, np.float32)
    nrm = np.where(mask[..., None] > 0, np.array([0, 0, -1.0]), 0).astype(np.float32)
    return {"rgb": rng.random(hw + (3,)).astype(np.float32), "mask": mask, "toc": toc, "normal": nrm}


def test_make_example_shapes_ranges_and_clean_edges():
    maps = _box_maps(np.random.default_rng(0), toc_value=0.7)
    for r in (None, np.random.default_rng(1)):
        ex = make_example(maps, (64, 48), AugConfig(), r)
        assert ex["image"].shape == (3, 64, 48) and ex["toc"].shape == (3, 64, 48)
        assert float(ex["image"].min()) >= 0 and float(ex["image"].max()) <= 1
        assert torch.allclose(ex["image"] * 255, (ex["image"] * 255).round(), atol=1e-3)  # 8-bit
        v = ex["valid"][0]
        assert v.any() and not (v & (ex["mask"][0] < 0.5)).any()
        # foreground-only resampling: no blend of 0.7 with the background at the silhouette
        torch.testing.assert_close(ex["toc"][:, v], torch.full_like(ex["toc"][:, v], 0.7), atol=1e-5, rtol=0)
        assert (ex["toc"][:, ~v] == 0).all()


def test_prefilter_keeps_the_geometry():
    from train.augment import _warp, prefilter
    hw, out_hw = (400, 300), (64, 48)
    jj, ii = np.meshgrid(np.arange(hw[1]) + 0.5, np.arange(hw[0]) + 0.5)
    ramp = torch.from_numpy(np.stack([jj, ii, jj + ii]).astype(np.float32))  # linear: exact
    m = crop_matrix(hw, out_hw, zoom=1.2, center=(140.0, 210.0), theta=0.4)
    small, m2 = prefilter(ramp, m)
    assert small.shape[-2] < hw[0] / 3
    direct = _warp(ramp, m, out_hw, "bilinear")
    filtered = _warp(small, m2, out_hw, "bilinear")
    inner = (slice(8, -8), slice(8, -8))  # away from the zero padding at the borders
    torch.testing.assert_close(filtered[:, inner[0], inner[1]], direct[:, inner[0], inner[1]],
                               atol=0.05, rtol=0)


def test_phone_effects_keep_shapes_and_do_what_they_say():
    from train.augment import motion_blur, shadow, white_balance

    rng = np.random.default_rng(0)
    flat = torch.full((3, 40, 60), 0.5)
    blurred = motion_blur(flat[None], rng, (3.0, 9.0))[0]
    assert blurred.shape == flat.shape and torch.allclose(blurred, flat, atol=1e-6)  # flat stays flat
    dot = torch.zeros(1, 3, 41, 41)
    dot[..., 20, 20] = 1.0
    streak = motion_blur(dot, np.random.default_rng(1), (8.0, 8.0))[0, 0]
    assert abs(float(streak.sum()) - 1.0) < 1e-5 and (streak > 0).sum() >= 5  # a line, energy kept
    dark = shadow(flat, np.random.default_rng(2), (0.5, 0.5))
    assert dark.shape == flat.shape and float(dark.min()) < 0.3 and float(dark.max()) > 0.45  # one side
    gains = white_balance(torch.ones(3, 2, 2), np.random.default_rng(3), 0.2)[:, 0, 0]
    assert torch.all((gains > 0.79) & (gains < 1.21)) and not torch.allclose(gains, torch.ones(3))


def test_paper_label_moves_with_the_mask_and_says_when_it_is_missing():
    """The sheet label is warped exactly as the foot mask (nearest, the same crop, turn and
    flip); a sample rendered without it gets zeros and ``has_paper`` 0."""
    maps = _box_maps(np.random.default_rng(3))
    mask = maps["mask"]
    for seed in range(4):
        ex = make_example({**maps, "paper": mask.copy()}, (64, 48), AugConfig(), np.random.default_rng(seed))
        assert float(ex["has_paper"]) == 1.0 and ex["paper"].shape == (1, 64, 48)
        assert torch.equal(ex["paper"], ex["mask"])
    bare = make_example(maps, (64, 48), AugConfig(), np.random.default_rng(0))
    assert float(bare["has_paper"]) == 0.0 and not bare["paper"].any()
