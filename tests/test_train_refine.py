"""Foot-centred crops (training) and the refinement pass on them (predict)."""
from __future__ import annotations

import math

import numpy as np
import torch

from train.augment import _warp, example_matrix, foot_box, foot_matrix
from train.config import AugConfig, ModelConfig
from train.network import FootNet
from train.inference import predict_batch
from train.refine import crop_images, invert_affine


def _apply(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ m[:, :2].T + m[:, 2]


def test_foot_box_and_crop_frame_the_box_with_the_margin():
    mask = np.zeros((120, 90), np.float32)
    mask[40:70, 20:35] = 1.0  # 15 wide, 30 tall
    box = foot_box(mask)
    assert box == (20.0, 40.0, 35.0, 70.0)
    assert foot_box(np.zeros((5, 5))) is None
    aug = AugConfig(foot_crop_p=1.0, foot_margin=(1.5, 1.5))
    m = foot_matrix(mask.shape, (64, 48), box, aug)
    corners = _apply(m, np.array([[20.0, 40.0], [35.0, 70.0]]))
    centre = corners.mean(0)
    assert np.allclose(centre, [24.0, 32.0], atol=1e-6)  # the box centre lands mid-crop
    extent = corners[1] - corners[0]
    assert math.isclose(max(extent[0] / 48, extent[1] / 64), 1 / 1.5, rel_tol=1e-6)


def test_random_foot_crops_keep_the_foot_in_view():
    mask = np.zeros((160, 120), np.float32)
    mask[90:130, 60:80] = 1.0
    aug = AugConfig(foot_crop_p=1.0)
    for seed in range(20):
        rng = np.random.default_rng(seed)
        m = example_matrix(mask, (64, 48), aug, rng)
        centre = _apply(m, np.array([[70.0, 110.0]]))[0]
        assert 0.3 * 48 < centre[0] < 0.7 * 48 and 0.3 * 64 < centre[1] < 0.7 * 64
    # p = 0 keeps the frame crop; validation (no rng) uses the deterministic foot crop
    m0 = example_matrix(mask, (64, 48), AugConfig(foot_crop_p=0.0), None)
    assert np.allclose(m0[:, :2], np.eye(2) * 0.4)
    mv = example_matrix(mask, (64, 48), aug, None)
    assert np.allclose(mv, foot_matrix(mask.shape, (64, 48), foot_box(mask), aug))


def test_crops_warp_back_onto_the_image():
    h, w = 96, 72
    yy, xx = torch.meshgrid(torch.arange(h) + 0.5, torch.arange(w) + 0.5, indexing="ij")
    img = torch.stack([xx / w, yy / h, 0.5 + 0 * xx])[None]  # smooth ramps (1, 3, H, W)
    prob = torch.zeros(1, 1, h, w)
    prob[..., 30:60, 20:50] = 1.0
    aug = AugConfig(foot_crop_p=1.0, foot_margin=(1.4, 1.4))
    crops, index, mats = crop_images(img, prob, (64, 48), aug, 0.5)
    assert index == [0] and crops.shape == (1, 3, 64, 48)
    assert np.allclose(invert_affine(invert_affine(mats[0])), mats[0])
    back = _warp(crops[0], invert_affine(mats[0]), (h, w), "bilinear")
    err = (back - img[0]).abs()[:, 35:55, 25:45]  # inside the crop
    assert float(err.max()) < 0.02
    none = crop_images(img, torch.zeros_like(prob), (64, 48), aug, 0.5)
    assert none[1] == [] and none[0].shape[0] == 0


def test_predict_batch_with_refinement_gives_full_size_maps():
    torch.manual_seed(0)
    model = FootNet(ModelConfig(widths=(8, 8, 16))).eval()
    with torch.no_grad():  # make the mask head say "foot" everywhere so the crop is used
        model.head.bias[0] = 10.0
    rng = np.random.default_rng(0)
    images = [rng.random((70, 50, 3)).astype(np.float32) for _ in range(2)]
    aug = AugConfig(foot_crop_p=1.0)
    plain = predict_batch(model, images, 64, torch.device("cpu"))
    refined = predict_batch(model, images, 64, torch.device("cpu"), crop=((64, 48), aug))
    for p, r in zip(plain, refined):
        assert r["toc"].shape == (70, 50, 3) and r["normal_unc"].shape == (70, 50)
        assert np.all(np.isfinite(r["toc_std"])) and np.all(r["mask"] > 0.5)
        assert np.allclose(np.linalg.norm(r["normal"], axis=-1), 1.0, atol=1e-4)
        assert not np.allclose(p["toc"], r["toc"])  # the second pass changed the inside
        assert np.array_equal(p["paper"], r["paper"])  # the sheet comes from the full frame alone
