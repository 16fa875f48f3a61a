"""reconstruct.optim (FOCUS-O): the point evaluator, Jacobians, initialisation and fits."""
import numpy as np
import pytest
import torch

from foot.model_torch import TorchFoot
from foot.toc import TocDecoder
from reconstruct.config import OptimConfig
from reconstruct.optim import Problem, apply_step, fit_model, sample_correspondences
from reconstruct.pointmodel import PointModel
from reconstruct.similarity import initial_registration, rotation_to_axis_angle, umeyama
from reconstruct.synthetic import label_views, ring_cameras
from foot.model_torch import axis_angle_to_matrix

W, H, F = 240, 320, 280.0


def _params(rng, K, dt=torch.float64):
    return (torch.as_tensor(rng.normal(size=(1, K)), dtype=dt),
            torch.as_tensor(rng.uniform(-0.2, 0.2, (1, 5)), dtype=dt),
            torch.as_tensor(rng.normal(0, 0.5, (1, 3)), dtype=dt),
            torch.tensor([1.07], dtype=dt), torch.as_tensor(rng.normal(0, 0.05, (1, 3)), dtype=dt))


@pytest.mark.parametrize("side", [1.0, -1.0])
def test_point_model_equals_torchfoot_points(foot_model, side):
    rng = np.random.default_rng(0)
    foot = TorchFoot(foot_model, torch.float64)
    face = torch.as_tensor(rng.integers(0, len(foot_model.faces), 400))
    b = rng.random((400, 3))
    bary = torch.as_tensor(b / b.sum(1, keepdims=True))
    p = _params(rng, foot_model.n_shape)
    ref = foot.points(face, bary, *p, side=side)[0]
    ours = PointModel(foot, face, bary)(*p, side)
    assert (ref - ours).abs().max() < 1e-12


def test_umeyama_and_axis_angle_round_trip():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(50, 3))
    r = np.array([0.3, -0.2, 1.1])
    R = axis_angle_to_matrix(torch.as_tensor(r)[None])[0].numpy()
    dst = 0.8 * src @ R.T + [0.1, 0.2, -0.3]
    s, R2, t = umeyama(src, dst)
    assert abs(s - 0.8) < 1e-12 and np.allclose(R2, R, atol=1e-12) and np.allclose(t, [0.1, 0.2, -0.3])
    assert np.allclose(rotation_to_axis_angle(R), r, atol=1e-10)
    side, *_ = initial_registration(src * [1, -1, 1], dst, "auto")
    mirrored = initial_registration(src, dst * [1, -1, 1], "auto")[0]
    assert side == "left" and mirrored == "left"


@pytest.fixture(scope="module")
def similarity_scene(foot_model):
    """The mean-shape, rest-pose model moved by a pure rotation, scale and translation."""
    r, s, t = np.array([0.04, -0.03, 0.6]), 0.93, np.array([0.03, -0.02, 0.0])
    v, f = foot_model.posed(None, None, r, s, t)
    cams = ring_cameras(6, target=(0.13, 0.0, 0.05), f=F, width=W, height=H)
    return (r, s, t), v, label_views(v, f, foot_model.vertex_toc(), cams)


def test_jacobian_matches_finite_differences(foot_model, similarity_scene):
    _, _, views = similarity_scene
    dec = TocDecoder(foot_model)
    corr = sample_correspondences(views, dec, 40, 1e-4, np.random.default_rng(0))
    prob = Problem(foot_model, views, corr, "right", OptimConfig())
    K = foot_model.n_shape
    th = torch.zeros(K + 12, dtype=torch.float64)
    th[:K], th[K:K + 5] = 0.3, 0.05
    th[K + 5:K + 8] = torch.tensor([0.05, -0.03, 0.55])
    th[K + 9:] = torch.tensor([0.03, -0.02, 0.0])
    prob.update(th)
    J, r0 = prob.jacobian(th), prob.residuals(th)
    for k in range(K + 12):
        d = torch.zeros(K + 12, dtype=torch.float64)
        d[k] = 1e-7
        num = (prob.residuals(apply_step(th, d, K)) - r0) / 1e-7
        assert (num - J[:, k]).abs().max() < 1e-4 * max(1.0, float(J[:, k].abs().max()))


def _init_from_truth(foot_model, views, v_true, n=200, seed=0):
    """Initialisation data as SfM would give it: TOCs of foot pixels and their true 3-D points."""
    rng = np.random.default_rng(seed)
    vt = foot_model.vertex_toc()
    pick = rng.choice(len(vt), n, replace=False)
    return vt[pick], v_true[pick]


def test_focus_o_recovers_a_pure_similarity(foot_model, similarity_scene):
    (r, s, t), v_true, views = similarity_scene
    toc0, X0 = _init_from_truth(foot_model, views, v_true)
    cfg = OptimConfig(n_samples=300)
    fit = fit_model(foot_model, views, toc0, X0 + 0.002, cfg, np.random.default_rng(0))
    assert fit.side == "right"
    assert abs(fit.s - s) < 2e-3
    assert np.allclose(fit.r, r, atol=2e-3) and np.allclose(fit.t, t, atol=3e-4)
    v, _ = fit.mesh(foot_model)
    err = np.linalg.norm(v - v_true, axis=1)
    assert err.mean() < 3e-4, err.mean()
    assert fit.losses["all"] <= fit.losses["registration"] <= fit.losses["init"]


def test_focus_o_fits_shape_and_pose_of_a_left_foot_from_sfm_init(foot_model):
    from reconstruct.config import MatchConfig, SfmConfig
    from reconstruct.sfm import oriented_points
    rng = np.random.default_rng(7)
    z_s = rng.normal(size=foot_model.n_shape)
    z_p = np.array([0.12, -0.08, 0.05, 0.15, 0.05])
    v_true, f = foot_model.posed(z_s, z_p, [0.0, 0.0, -0.4], 1.02, [0.01, 0.02, 0.0], side="left")
    cams = ring_cameras(8, target=(0.12, 0.0, 0.05), f=F, width=W, height=H)
    views = label_views(v_true, f, foot_model.vertex_toc(), cams)
    pc = oriented_points(views, SfmConfig(match=MatchConfig(n_samples=200)), np.random.default_rng(0))
    fit = fit_model(foot_model, views, pc.tracks.toc, pc.points, OptimConfig(n_samples=300),
                    np.random.default_rng(0))
    assert fit.side == "left"
    v, _ = fit.mesh(foot_model)
    err = np.linalg.norm(v - v_true, axis=1)
    assert err.mean() < 3e-4, err.mean()
    assert np.abs(fit.z_p - z_p).max() < 0.01


def test_hybrid_fills_unseen_regions_better_than_sfm(foot_model, similarity_scene):
    from foot.metrics import evaluate
    from reconstruct.config import MatchConfig, ReconConfig, SfmConfig
    from reconstruct.run import run_methods
    _, v_true, views = similarity_scene
    gt = (v_true, foot_model.faces)
    cfg = ReconConfig(sfm=SfmConfig(match=MatchConfig(n_samples=1500), poisson_depth=7),
                      optim=OptimConfig(n_samples=200))
    out = run_methods(views, ["sfm", "sfm+o"], cfg, foot_model)
    e_sfm = evaluate((out["sfm"].verts, out["sfm"].faces), gt, n=3000)
    e_hyb = evaluate((out["sfm+o"].verts, out["sfm+o"].faces), gt, n=3000)
    assert out["sfm+o"].counts["fill_points"] > 0
    assert e_hyb["gt_to_pred"]["chamfer_mm"]["mean"] < 0.5 * e_sfm["gt_to_pred"]["chamfer_mm"]["mean"]
    assert e_hyb["chamfer_mm"]["mean"] < 0.3, e_hyb["chamfer_mm"]
