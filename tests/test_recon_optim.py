"""reconstruct.optim (FOCUS-O): the point evaluator, Jacobians, initialisation and fits."""
import numpy as np
import pytest
import torch

from foot.model.skeleton import rotation_to_axis_angle
from foot.model.solver import Layout, apply_step
from foot.geometry.toc import TocDecoder
from reconstruct.config import OptimConfig
from reconstruct.optim import Problem, fit_model, sample_correspondences
from reconstruct.similarity import initial_registration, umeyama
from tests.helpers.synthetic import label_views, ring_cameras
from foot.model.torch_model import axis_angle_to_matrix

W, H, F = 240, 320, 280.0


def test_umeyama_and_axis_angle_round_trip():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(50, 3))
    r = np.array([0.3, -0.2, 1.1])
    R = axis_angle_to_matrix(torch.as_tensor(r)[None])[0].numpy()
    dst = 0.8 * src @ R.T + [0.1, 0.2, -0.3]
    s, R2, t = umeyama(src, dst)
    assert abs(s - 0.8) < 1e-12 and np.allclose(R2, R, atol=1e-12) and np.allclose(t, [0.1, 0.2, -0.3])
    assert np.allclose(rotation_to_axis_angle(R), r, atol=1e-10)
    side, *_ = initial_registration(src * [1, -1, 1], dst, "auto", native_side="left")
    mirrored = initial_registration(src, dst * [1, -1, 1], "auto", native_side="left")[0]
    same = initial_registration(src, dst, "auto", native_side="left")[0]
    assert side == "right" and mirrored == "right" and same == "left"


@pytest.fixture(scope="module")
def similarity_scene(foot_model):
    """The mean FIND foot (right) moved by a pure rotation, scale and translation."""
    r, s, t = np.array([0.04, -0.03, 0.6]), 0.93, np.array([0.03, -0.02, 0.0])
    v, f = foot_model.posed(None, None, r, s, t)
    cams = ring_cameras(6, target=(0.13, 0.0, 0.05), f=F, width=W, height=H)
    return (r, s, t), (v, f), label_views(v, f, foot_model.surface_toc(), cams)


def test_jacobian_matches_finite_differences(foot_model, similarity_scene):
    _, _, views = similarity_scene
    dec = TocDecoder(foot_model)
    corr = sample_correspondences(views, dec, 40, 1e-4, np.random.default_rng(0))
    prob = Problem(foot_model, views, corr, "right", OptimConfig())
    prob.foot.field.double()  # finite differences need the float64 field
    prob.pts = prob.foot.fixed(prob.pts.points)
    lay = Layout(100)
    th = lay.pack(foot_model.shape.latent([0.5, -0.3, 0.2]), foot_model.pose.latent([0.3, 0, 0]),
                  [0.05, -0.03, 0.55], 0.95, [0.03, -0.02, 0.0])
    prob.update(th)
    J, r0 = prob.jacobian(th), prob.residuals(th)
    assert J.shape == (len(r0), lay.size)
    rng = np.random.default_rng(1)
    for k in list(rng.choice(200, 12, replace=False)) + list(range(200, 207)):
        d = torch.zeros(lay.size, dtype=torch.float64)
        d[k] = 1e-6
        num = (prob.residuals(apply_step(th, d, lay)) - r0) / 1e-6
        assert (num - J[:, k]).abs().max() < 1e-3 * max(1.0, float(J[:, k].abs().max())), k


def _init_from_truth(foot_model, mesh, n=200, seed=0):
    """Initialisation data as SfM would give it: TOCs of surface points and their 3-D points."""
    rng = np.random.default_rng(seed)
    vt = foot_model.surface_toc()
    pick = rng.choice(len(vt), n, replace=False)
    return vt[pick], mesh[0][pick]


def test_focus_o_recovers_a_pure_similarity(foot_model, similarity_scene):
    (r, s, t), gt, views = similarity_scene
    v_true = gt[0]
    toc0, X0 = _init_from_truth(foot_model, gt)
    cfg = OptimConfig(n_samples=300)
    fit = fit_model(foot_model, views, toc0, X0 + 0.002, cfg, np.random.default_rng(0))
    assert fit.side == "right"
    assert abs(fit.s - s) < 5e-3
    assert np.allclose(fit.r, r, atol=5e-3) and np.allclose(fit.t, t, atol=1e-3)  # FIND latents also shift the foot
    v, _ = fit.mesh(foot_model)
    err = np.linalg.norm(v - v_true, axis=1)
    assert err.mean() < 3e-4, err.mean()
    assert fit.losses["all"] <= fit.losses["registration"] <= fit.losses["init"]


def test_focus_o_fits_shape_and_pose_of_a_left_foot_from_sfm_init(foot_model):
    from reconstruct.config import MatchConfig, SfmConfig
    from reconstruct.sfm import oriented_points
    z_s, z_p = foot_model.shape.latent([1.5, -1.0, 0.5]), foot_model.pose.latent([-1.0, 0.8, 0.3])
    v_true, f = foot_model.posed(z_s, z_p, [0.0, 0.0, -0.4], 1.02, [0.01, 0.02, 0.0], side="left")
    cams = ring_cameras(8, target=(0.12, 0.0, 0.05), f=F, width=W, height=H)
    views = label_views(v_true, f, foot_model.surface_toc(), cams)
    pc = oriented_points(views, SfmConfig(match=MatchConfig(n_samples=200)), np.random.default_rng(0))
    fit = fit_model(foot_model, views, pc.tracks.toc, pc.points, OptimConfig(n_samples=300),
                    np.random.default_rng(0))
    assert fit.side == "left"
    v, _ = fit.mesh(foot_model)
    err = np.linalg.norm(v - v_true, axis=1)
    assert err.mean() < 3e-4, err.mean()
    c = (fit.z_s - foot_model.shape.mean) @ foot_model.shape.dirs.T / foot_model.shape.std
    assert np.abs(c - [1.5, -1.0, 0.5]).max() < 0.3   # the published shape directions recovered


def test_hybrid_fills_unseen_regions_better_than_sfm(foot_model, similarity_scene):
    from foot.geometry.metrics import evaluate
    from reconstruct.config import MatchConfig, ReconConfig, SfmConfig
    from reconstruct.run import run_methods
    _, gt, views = similarity_scene
    # the silhouettes' flat sole, so that SfM alone leaves what the hybrid's model fill brings
    cfg = ReconConfig(sfm=SfmConfig(match=MatchConfig(n_samples=1500), poisson_depth=7, sole="flat"),
                      optim=OptimConfig(n_samples=200))
    out = run_methods(views, ["sfm", "sfm+o"], cfg, foot_model)
    e_sfm = evaluate((out["sfm"].verts, out["sfm"].faces), gt, n=3000)
    e_hyb = evaluate((out["sfm+o"].verts, out["sfm+o"].faces), gt, n=3000)
    assert out["sfm+o"].counts["fill_points"] > 0
    assert e_hyb["gt_to_pred"]["chamfer_mm"]["mean"] < 0.5 * e_sfm["gt_to_pred"]["chamfer_mm"]["mean"]
    assert e_hyb["chamfer_mm"]["mean"] < 0.3, e_hyb["chamfer_mm"]


def test_sfm_completes_the_sole_from_the_model_fit(foot_model, similarity_scene):
    """sole='find' (the default): FOCUS-SfM runs the fit and takes its underside, far closer
    to a FIND foot's than the silhouettes' flat sole; without a model it falls back to flat."""
    from foot.geometry.metrics import evaluate
    from reconstruct.config import MatchConfig, ReconConfig, SfmConfig
    from reconstruct.run import run_methods
    _, gt, views = similarity_scene
    err, res = {}, {}
    for sole in ("find", "flat"):
        cfg = ReconConfig(sfm=SfmConfig(match=MatchConfig(n_samples=1500), poisson_depth=7, sole=sole),
                          optim=OptimConfig(n_samples=200))
        res[sole] = run_methods(views, ["sfm"], cfg, foot_model)["sfm"]
        err[sole] = evaluate((res[sole].verts, res[sole].faces), gt, n=3000)["gt_to_pred"]["chamfer_mm"]["mean"]
    assert res["find"].counts["sole"] == "find" and "o.fit" in res["find"].timer.stages
    assert err["find"] < 0.6 * err["flat"], err
    alone = run_methods(views, ["sfm"], cfg, None)["sfm"]
    assert alone.counts["sole"] == "flat" and "o.fit" not in alone.timer.stages
    nomodel = run_methods(views, ["sfm"], ReconConfig(sfm=SfmConfig(match=MatchConfig(n_samples=1500))), None)
    assert nomodel["sfm"].counts["sole"] == "flat (no model)"


def test_too_few_sfm_points_leave_sfm_out_and_the_hybrid_is_focus_o(foot_model, similarity_scene):
    """Views whose cameras or predictions disagree leave a handful of points (the photos
    command once crashed on 7): FOCUS-SfM is left out with a warning, the hybrid is FOCUS-O's
    mesh, and SfM alone is a clear error."""
    from reconstruct.config import MatchConfig, ReconConfig, SfmConfig
    from reconstruct.run import run_methods
    from reconstruct.views import InputError
    _, _, views = similarity_scene
    cfg = ReconConfig(sfm=SfmConfig(match=MatchConfig(n_samples=300), min_points=10 ** 6, sole="flat"),
                      optim=OptimConfig(n_samples=200))
    with pytest.warns(UserWarning, match="FOCUS-SfM is left out"):
        out = run_methods(views, ["sfm", "o", "sfm+o"], cfg, foot_model)
    assert set(out) == {"o", "sfm+o"} and out["sfm+o"].counts["sfm_left_out"] == 1
    assert np.array_equal(out["sfm+o"].verts, out["o"].verts)
    with pytest.raises(InputError, match=r"oriented points agree between the 6 views \(sfm.min_points=1000000\)"):
        run_methods(views, ["sfm"], cfg, None)
