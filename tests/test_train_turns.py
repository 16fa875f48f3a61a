"""Test-time quarter turns (train.turns): the normal convention, fusion, equivariance."""
import numpy as np
import pytest
import torch

from train.config import ModelConfig
from train.network import FootNet
from train.inference import predict_batch
from train.turns import fuse, predict_turned, turn_back, turn_normals


def test_turned_vectors_follow_the_turned_image():
    """An image ramp rising to the right has its gradient (1, 0) in (x right, y down);
    after rot90 the ramp's numerical gradient is what turn_normals says."""
    h, w = 5, 7
    ramp = torch.arange(w, dtype=torch.float64).expand(h, w)[None, None]  # I(u, v) = u
    for k in range(4):
        turned = torch.rot90(ramp, k, dims=(2, 3))[0, 0]
        gx = float((turned[:, 1:] - turned[:, :-1]).mean())
        gy = float((turned[1:, :] - turned[:-1, :]).mean())
        vec = turn_normals(torch.tensor([1.0, 0.0, 0.5]).view(1, 3, 1, 1), k)[0, :, 0, 0]
        assert np.allclose([gx, gy], vec[:2].numpy(), atol=1e-9), k
        assert float(vec[2]) == 0.5  # z (along the optical axis) never turns


def test_turn_back_undoes_the_turn():
    maps = {"mask_logit": torch.randn(2, 1, 6, 4), "normal": torch.randn(2, 3, 6, 4)}
    for k in range(4):
        turned = {"mask_logit": torch.rot90(maps["mask_logit"], k, dims=(2, 3)),
                  "normal": turn_normals(torch.rot90(maps["normal"], k, dims=(2, 3)), k)}
        back = turn_back(turned, k)
        assert torch.allclose(back["mask_logit"], maps["mask_logit"])
        assert torch.allclose(back["normal"], maps["normal"], atol=1e-6)


def _maps(toc, logvar, logit=3.0):
    shape = (1, 1, 2, 2)
    n = torch.zeros(1, 3, 2, 2)
    n[:, 2] = -1
    return {"mask_logit": torch.full(shape, logit), "toc": torch.full((1, 3, 2, 2), toc),
            "toc_logvar": torch.full((1, 3, 2, 2), logvar), "normal": n, "kappa": torch.full(shape, 5.0)}


def test_best_keeps_the_surest_turn_per_image():
    from train.turns import surest
    sure, unsure = _maps(0.2, np.log(1e-4)), _maps(0.8, np.log(1e-2))
    both = {k: torch.cat([sure[k], unsure[k]]) for k in sure}  # image 0 sure, image 1 not
    swapped = {k: torch.cat([unsure[k], sure[k]]) for k in sure}
    best = surest([both, swapped])
    assert torch.allclose(best["toc"], torch.full_like(best["toc"], 0.2))  # each image's sure pass
    with pytest.raises(ValueError, match="fuse or best"):
        predict_turned(lambda x: sure, torch.zeros(1, 3, 2, 2), 4, mode="vote")


def test_fusion_weights_by_uncertainty_and_widens_on_disagreement():
    sure, unsure = _maps(0.2, np.log(1e-4)), _maps(0.8, np.log(1e-2))
    f = fuse([sure, unsure])
    assert 0.2 < float(f["toc"][0, 0, 0, 0]) < 0.21  # the confident pass dominates
    agree = fuse([sure, sure])
    assert torch.allclose(agree["toc"], sure["toc"]) and torch.allclose(agree["toc_logvar"], sure["toc_logvar"], atol=1e-5)
    assert float(f["toc_logvar"].mean()) > float(sure["toc_logvar"].mean())  # disagreement widens sigma
    assert torch.allclose(torch.sigmoid(fuse([_maps(0, 0, 2.0), _maps(0, 0, -2.0)])["mask_logit"]),
                          torch.full((1, 1, 2, 2), 0.5), atol=1e-5)  # mean probability
    with pytest.raises(ValueError, match="turns"):
        predict_turned(lambda x: sure, torch.zeros(1, 3, 2, 2), 3)


def test_four_turns_make_the_prediction_turn_with_the_image():
    """With turns=4 a prediction of the turned image is the turned prediction (exactly, up to
    float order: the four passes are the same, in another order); without, it is not."""
    torch.manual_seed(0)
    model = FootNet(ModelConfig(widths=(8, 12, 16), norm="group")).eval()
    img = np.random.default_rng(0).random((64, 64, 3)).astype(np.float32)
    turned = np.ascontiguousarray(np.rot90(img, 1, axes=(0, 1)))
    for turns, mode, equal in ((4, "fuse", True), (4, "best", True), (1, "fuse", False)):
        a = predict_batch(model, [img], 64, torch.device("cpu"), turns=turns, turn_mode=mode)[0]
        b = predict_batch(model, [turned], 64, torch.device("cpu"), turns=turns, turn_mode=mode)[0]
        mask_close = np.allclose(np.rot90(a["mask"], 1), b["mask"], atol=1e-4)
        assert mask_close == equal
        if equal:
            assert np.allclose(np.rot90(a["toc"], 1, axes=(0, 1)), b["toc"], atol=1e-4)
            na = turn_normals(torch.from_numpy(np.rot90(a["normal"], 1, axes=(0, 1)).copy()).permute(2, 0, 1)[None], 1)
            assert np.allclose(na[0].permute(1, 2, 0).numpy(), b["normal"], atol=1e-3)
            assert abs(a["left_prob"] - b["left_prob"]) < 1e-4
