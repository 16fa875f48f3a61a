"""reconstruct: the issue's targets at full size (480x640, 15 views, oracle and noisy labels).

Slow tier (``make test-slow``); timings are asserted on CPU seconds with slack, since wall
time on a shared 2-core machine varies with load (benchmarks/reconstruction.py reports both).
"""
import time

import numpy as np
import pytest

from foot.metrics import evaluate
from reconstruct.config import MatchConfig, OptimConfig, SfmConfig
from reconstruct.optim import fit_model
from reconstruct.run import point_metrics
from reconstruct.sfm import oriented_points
from reconstruct.synthetic import add_noise, label_views, ring_cameras
from reconstruct.timing import StageTimer

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def model_scene(foot_model):
    rng = np.random.default_rng(11)
    lim = foot_model.pose_limits
    z_s, z_p = rng.normal(size=foot_model.n_shape), rng.uniform(lim[:, 0] / 2, lim[:, 1] / 2)
    v, f = foot_model.posed(z_s, z_p, [0.0, 0.0, 0.3], 1.0, [0.0, 0.0, 0.0])
    cams = ring_cameras(15, target=(float(v[:, 0].mean()), float(v[:, 1].mean()), 0.05))
    return (v, f), label_views(v, f, foot_model.vertex_toc(), cams)


def test_sfm_point_cloud_targets(model_scene):
    gt, views = model_scene
    timer = StageTimer()
    pc = oriented_points(views, SfmConfig(), np.random.default_rng(0), timer)
    m = point_metrics(pc.points, pc.normals, gt)
    assert m["distance_mm"]["mean"] <= 0.05 and m["normal_deg"]["mean"] <= 3.0, m
    assert timer.total()["cpu_s"] < 2.0 * 1.5, timer.stages


def test_focus_o_targets_and_lm_beats_adam(foot_model, model_scene):
    gt, views = model_scene
    pc = oriented_points(views, SfmConfig(match=MatchConfig(n_samples=300)), np.random.default_rng(0))
    c0 = time.process_time()
    fit = fit_model(foot_model, views, pc.tracks.toc, pc.points, OptimConfig(), np.random.default_rng(0))
    cpu = time.process_time() - c0
    v, f = fit.mesh(foot_model)
    assert np.linalg.norm(v - gt[0], axis=1).mean() <= 3e-4
    assert evaluate((v, f), gt)["chamfer_mm"]["mean"] <= 0.5
    assert cpu < 3.0 * 1.5
    adam = fit_model(foot_model, views, pc.tracks.toc, pc.points,
                     OptimConfig(solver="adam", adam_steps=(200, 200)), np.random.default_rng(0))
    assert fit.losses["all"] <= adam.losses["all"]


def test_noisy_ablations(foot_model, model_scene):
    gt, views = model_scene
    noisy = add_noise(views, np.random.default_rng(3))
    pts = {}
    for name, cfg in {"exact": SfmConfig(), "none": SfmConfig(match=MatchConfig(subpixel="none")),
                      "single": SfmConfig(aggregate_normals=False)}.items():
        pc = oriented_points(noisy, cfg, np.random.default_rng(0))
        pts[name] = (pc, point_metrics(pc.points, pc.normals, gt))
    assert pts["exact"][1]["distance_mm"]["mean"] < pts["none"][1]["distance_mm"]["mean"]
    assert pts["exact"][1]["normal_deg"]["mean"] < pts["single"][1]["normal_deg"]["mean"]
    pc = pts["exact"][0]
    errs = {}
    for unc in (True, False):
        fit = fit_model(foot_model, noisy, pc.tracks.toc, pc.points, OptimConfig(uncertainty=unc),
                        np.random.default_rng(0))
        v, _ = fit.mesh(foot_model)
        errs[unc] = np.linalg.norm(v - gt[0], axis=1).mean()
    assert errs[True] < errs[False], errs
