"""Losses: values against the formulas, float64 gradients, the expected angle, calibration."""
from __future__ import annotations

import math

import numpy as np
import torch

from train.losses import expected_angle, normal_nll, toc_nll
from train.metrics import MetricAccumulator


def _toc_inputs(dtype=torch.float64, seed=0):
    g = torch.Generator().manual_seed(seed)
    mu = torch.rand(2, 3, 4, 5, generator=g, dtype=dtype)
    logvar = torch.randn(2, 3, 4, 5, generator=g, dtype=dtype)
    toc = torch.rand(2, 3, 4, 5, generator=g, dtype=dtype)
    valid = torch.rand(2, 1, 4, 5, generator=g) > 0.4
    return mu, logvar, toc, valid


def test_toc_nll_matches_the_formula():
    mu, logvar, toc, valid = _toc_inputs()
    got = float(toc_nll(mu, logvar, toc, valid))
    m, lv, t, v = (x.numpy() for x in (mu, logvar, toc, valid))
    per = ((m - t) ** 2 / np.exp(lv) + lv).sum(1)[v[:, 0]]
    assert got == np.float64(per.mean()).item() or abs(got - per.mean()) < 1e-12


def test_toc_nll_gradients_are_correct():
    mu, logvar, toc, valid = _toc_inputs()
    mu.requires_grad_(True)
    logvar.requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a, b: toc_nll(a, b, toc, valid), (mu, logvar))


def test_normal_nll_gradients_are_correct():
    g = torch.Generator().manual_seed(1)
    n = torch.nn.functional.normalize(torch.randn(1, 3, 3, 4, generator=g, dtype=torch.float64), dim=1)
    t = torch.nn.functional.normalize(torch.randn(1, 3, 3, 4, generator=g, dtype=torch.float64), dim=1)
    kappa = (torch.rand(1, 1, 3, 4, generator=g, dtype=torch.float64) * 5 + 0.1).requires_grad_(True)
    raw = n.clone().requires_grad_(True)
    valid = torch.ones(1, 1, 3, 4, dtype=torch.bool)
    f = lambda r, k: normal_nll(torch.nn.functional.normalize(r, dim=1), k, t, valid)  # noqa: E731
    assert torch.autograd.gradcheck(f, (raw, kappa))


def test_nll_optimum_is_the_squared_error():
    err = torch.tensor([0.01, 0.05, 0.2], dtype=torch.float64)
    logvar = torch.zeros(1, 3, 1, 1, dtype=torch.float64, requires_grad=True)
    opt = torch.optim.LBFGS([logvar], max_iter=100, line_search_fn="strong_wolfe")
    mu, toc = err.view(1, 3, 1, 1), torch.zeros(1, 3, 1, 1, dtype=torch.float64)
    valid = torch.ones(1, 1, 1, 1, dtype=torch.bool)

    def closure():
        opt.zero_grad()
        loss = toc_nll(mu, logvar, toc, valid)
        loss.backward()
        return loss
    opt.step(closure)
    np.testing.assert_allclose(torch.exp(0.5 * logvar).detach().view(-1).numpy(), err.numpy(), rtol=1e-4)


def test_expected_angle_matches_numerical_integration():
    theta = np.linspace(0, math.pi, 200001)
    for k in (0.05, 1.0, 7.0, 40.0):
        w = np.exp(-k * theta) * np.sin(theta)
        numeric = np.trapz(theta * w, theta) / np.trapz(w, theta)
        assert abs(float(expected_angle(torch.tensor(k, dtype=torch.float64))) - numeric) < 1e-6


def test_calibration_fractions_of_a_calibrated_gaussian():
    g = torch.Generator().manual_seed(2)
    sigma = torch.rand(1, 3, 64, 64, generator=g) * 0.05 + 0.01
    toc = torch.rand(1, 3, 64, 64, generator=g)
    mu = toc + sigma * torch.randn(1, 3, 64, 64, generator=g)
    n = torch.nn.functional.normalize(torch.randn(1, 3, 64, 64, generator=g), dim=1)
    out = {"mask_logit": torch.full((1, 1, 64, 64), 5.0), "toc": mu, "toc_logvar": torch.log(sigma ** 2),
           "normal": n, "kappa": torch.full((1, 1, 64, 64), 10.0)}
    batch = {"mask": torch.ones(1, 1, 64, 64), "toc": toc, "normal": n,
             "valid": torch.ones(1, 1, 64, 64, dtype=torch.bool)}
    acc = MetricAccumulator((0.27, 0.11, 0.15))
    acc.add(out, batch)
    r = acc.result()
    assert abs(r["toc_within_1sigma"] - 0.683) < 0.02 and abs(r["toc_within_2sigma"] - 0.954) < 0.01
    assert r["mask_iou"] == 1.0 and r["normal_err_mean_deg"] < 0.1
    assert r["toc_err_mm_mean"] > r["toc_err_mean"] * 100  # mm of a ~0.1-0.27 m box


def test_beta_nll_scales_the_mean_gradient_by_sigma_to_2beta():
    mu, logvar, toc, valid = _toc_inputs()
    grads = []
    for beta in (0.0, 0.5):
        m = mu.clone().requires_grad_(True)
        toc_nll(m, logvar, toc, valid, beta=beta).backward()
        grads.append(m.grad)
    ratio = torch.exp(0.5 * logvar).expand_as(mu)  # sigma^(2 * 0.5)
    v = valid.expand_as(mu)
    torch.testing.assert_close(grads[1][v], grads[0][v] * ratio[v])
    assert (grads[0][~v] == 0).all()


def test_paper_loss_counts_only_images_with_the_label():
    """paper_bce averages over the pixels of labelled images alone: an unlabelled image's
    logits change nothing, and with no labelled image the term is 0 with a graph."""
    import torch
    from train.losses import paper_bce
    torch.manual_seed(0)
    logit = torch.randn(2, 1, 4, 5, requires_grad=True)
    label = (torch.rand(2, 1, 4, 5) > 0.5).float()
    both = paper_bce(logit, label, torch.tensor([1.0, 0.0]))
    ref = torch.nn.functional.binary_cross_entropy_with_logits(logit[:1], label[:1])
    assert torch.allclose(both, ref)
    other = logit.detach().clone()
    other[1] += 5.0
    assert torch.allclose(paper_bce(other, label, torch.tensor([1.0, 0.0])), ref.detach())
    none = paper_bce(logit, label, torch.tensor([0.0, 0.0]))
    none.backward()
    assert float(none) == 0.0 and logit.grad is not None
