"""reconstruct.optim (FOCUS-O): the point evaluator, Jacobians, initialisation and fits."""
from dataclasses import replace

import numpy as np
import pytest

from foot.model.batched import BatchedFoot
from foot.model.skeleton import rodrigues, rotation_to_axis_angle
from foot.model.solver import Layout, apply_step
from foot.geometry.toc import TocDecoder
from reconstruct.config import OptimConfig
from reconstruct.optim import Problem, contact_points, fit_model, sample_correspondences
from reconstruct.similarity import initial_registration, umeyama
from tests.helpers.synthetic import label_views, ring_cameras

W, H, F = 240, 320, 280.0


def test_umeyama_and_axis_angle_round_trip():
    rng = np.random.default_rng(1)
    src = rng.normal(size=(50, 3))
    r = np.array([0.3, -0.2, 1.1])
    R = rodrigues(r)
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


def _float64_problem(foot_model, views, n=40, cfg=OptimConfig()):
    """A FOCUS-O problem on the float64 field (finite differences need it), weights set at a
    theta away from the optimum, and that theta."""
    corr = sample_correspondences(views, TocDecoder(foot_model), n, 1e-4, np.random.default_rng(0))
    prob = Problem(foot_model, views, corr, "right", cfg)
    prob.foot = BatchedFoot(foot_model, np.float64)
    prob.pts = prob.foot.fixed(prob.pts.points)
    if prob.floor is not None:
        prob.floor = prob.foot.fixed(prob.floor.points)
    th = prob.layout.pack(foot_model.shape.latent([0.5, -0.3, 0.2]), foot_model.pose.latent([0.3, 0, 0]),
                          [0.05, -0.03, 0.55], 0.95, [0.03, -0.02, 0.0])
    prob.update(th)
    return prob, th


def test_jacobian_matches_finite_differences(foot_model, similarity_scene):
    """Central differences (float64, the rotation as the solver's left increment) of the
    whitened residuals against the explicit Jacobian, with the weights held. Step 1e-7: at
    1e-6 one point's latent step already crosses a ReLU kink of FIND's MLP (error 1e-3)."""
    prob, th = _float64_problem(foot_model, similarity_scene[2])
    lay = prob.layout
    J, r0 = prob.jacobian(th), prob.residuals(th)
    assert J.shape == (len(r0), lay.size) == (2 * prob.n + 206, 207)
    rng = np.random.default_rng(1)
    for k in list(rng.choice(200, 12, replace=False)) + list(range(200, 207)):
        d = np.zeros(lay.size)
        d[k] = 1e-7
        num = (prob.residuals(apply_step(th, d, lay)) - prob.residuals(apply_step(th, -d, lay))) / 2e-7
        assert np.abs(J[:, k]).max() > 0.5, k
        assert np.abs(num - J[:, k]).max() < 1e-6 * max(1.0, np.abs(J[:, k]).max()), k  # measured 7e-8
    rigid = prob.jacobian(th, latents=False)
    n = 2 * prob.n   # the data rows; the prior rows keep their latent columns
    assert not rigid[:n, :200].any() and np.allclose(rigid[:, 200:], J[:, 200:], atol=1e-12)


def test_floor_rows_and_their_jacobian(foot_model, similarity_scene):
    """The floor term's rows are the contact points' heights over floor_std_m, scaled by
    sqrt(weight / K); their Jacobian rows match central differences, and without the term
    there are none."""
    cfg = OptimConfig(floor_weight=2.0, floor_std_m=0.004)
    prob, th = _float64_problem(foot_model, similarity_scene[2], cfg=cfg)
    k = len(prob.floor.points)
    J, r0 = prob.jacobian(th), prob.residuals(th)
    assert J.shape == (2 * prob.n + 206 + k, 207) and r0.shape == (len(J),)
    heights = prob.floor.world(*prob.layout.unpack(th), prob.sign)[:, 2]
    rest = foot_model.deform(contact_points(foot_model, cfg.floor_band_m))[:, 2]
    assert np.allclose(r0[-k:], (heights - rest) * np.sqrt(2.0 / k) / 0.004)
    for col in [3, 120, 200, 202, 203, 206]:
        d = np.zeros(prob.layout.size)
        d[col] = 1e-7
        num = (prob.residuals(apply_step(th, d, prob.layout))[-k:]
               - prob.residuals(apply_step(th, -d, prob.layout))[-k:]) / 2e-7
        assert np.abs(num - J[-k:, col]).max() < 1e-6 * max(1.0, np.abs(J[-k:, col]).max()), col
    assert np.abs(J[-k:, 206]).max() > 0.1   # t_z moves every contact point
    off, _ = _float64_problem(foot_model, similarity_scene[2])
    assert off.floor is None and len(off.residuals(th)) == 2 * off.n + 206


def test_contact_points_are_heel_and_forefoot_of_the_mean_foot(foot_model):
    """The contact points lie within the band of the mean foot's lowest point and reach from
    the heel to the forefoot, so holding them to the floor levels the foot, not one spot."""
    pts = contact_points(foot_model, 0.002)
    z = foot_model.deform(pts)[:, 2]
    z_all = foot_model.deform(foot_model.verts)[:, 2]
    assert len(pts) >= 10 and z.max() <= z_all.min() + 0.002
    x = foot_model.deform(pts)[:, 0]
    length = np.ptp(foot_model.deform(foot_model.verts)[:, 0])
    assert x.min() < 0.25 * length and x.max() > 0.6 * length, (x.min(), x.max(), length)


def test_floor_term_keeps_a_fit_with_bad_cameras_on_the_floor(foot_model):
    """Three cameras from 60 deg whose focal lengths are 3 % off (as a sheet's poses can be)
    and TOC noise of 0.01: from an initialisation 15 mm too high the fit alone floats more
    than 5 mm above the floor (measured 13.9); with the floor term its sole ends within 2 mm
    of Z = 0 (0.9) and the mesh nearer the truth (mean 9.0 mm against 11.7)."""
    r, s, t = np.array([0.0, 0.0, 0.3]), 1.0, np.array([0.02, 0.0, 0.0])
    gt = foot_model.posed(None, None, r, s, t)
    cams = ring_cameras(3, target=(0.13, 0.03, 0.0), f=F, width=W, height=H, elevations=(60.0,))
    rng = np.random.default_rng(0)
    views = [replace(v, toc=(v.toc + 0.01 * rng.standard_normal(v.toc.shape)).astype(np.float32),
                     camera=replace(v.camera, K=v.camera.K * np.array([[1.03], [1.03], [1.0]])))
             for v in label_views(*gt, foot_model.surface_toc(), cams)]
    toc0, X0 = _init_from_truth(foot_model, gt)
    low, err = {}, {}
    for weight in (0.0, 1.0):
        cfg = OptimConfig(n_samples=150, floor_weight=weight)
        v, _ = fit_model(foot_model, views, toc0, X0 + [0, 0, 0.015], cfg, np.random.default_rng(0)).mesh(foot_model)
        low[weight], err[weight] = v[:, 2].min(), np.linalg.norm(v - gt[0], axis=1).mean()
    assert low[0.0] > 0.005 and abs(low[1.0]) < 0.002, low
    assert err[1.0] < err[0.0] - 1e-3, err


def test_adam_gradient_is_that_of_the_objective(foot_model, similarity_scene):
    """Adam's gradient 2 J^T r, its rotation block turned from the left increment to
    axis-angle, against central differences of the objective in theta's own coordinates."""
    prob, th = _float64_problem(foot_model, similarity_scene[2])
    every = np.ones(prob.layout.size, dtype=bool)
    g = prob.gradient(th, every)
    cost = lambda x: float(prob.residuals(x) @ prob.residuals(x))
    for k in [0, 57, 130, 200, 201, 202, 203, 204, 206]:
        d = np.zeros_like(th)
        d[k] = 1e-6
        num = (cost(th + d) - cost(th - d)) / 2e-6
        assert abs(g[k]) > 1e-6 and abs(num - g[k]) < 1e-5 * abs(g[k]), (k, num, g[k])
    rigid = prob.layout.mask("r", "s", "t")
    g_rigid = prob.gradient(th, rigid)
    assert not g_rigid[~rigid].any() and np.allclose(g_rigid[rigid], g[rigid], rtol=1e-10)


def test_adam_lowers_the_objective_and_a_bad_solver_is_named(foot_model, similarity_scene):
    (r, s, t), gt, views = similarity_scene
    toc0, X0 = _init_from_truth(foot_model, gt)
    cfg = OptimConfig(n_samples=60, solver="adam", adam_steps=(40, 40), adam_lr=1e-3)
    fit = fit_model(foot_model, views, toc0, X0 + 0.002, cfg, np.random.default_rng(0))
    assert fit.losses["all"] < fit.losses["registration"] < 0.1 * fit.losses["init"], fit.losses
    assert np.abs(fit.t - t).max() < 5e-4 and np.abs(fit.r - r).max() < 5e-3   # the 2 mm offset undone
    assert not np.array_equal(fit.z_s, foot_model.shape.mean)   # stage 2 moved the latents
    with pytest.raises(ValueError, match="solver 'sgd'"):
        fit_model(foot_model, views, toc0, X0, OptimConfig(n_samples=20, solver="sgd"), np.random.default_rng(0))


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
