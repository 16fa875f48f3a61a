"""reconstruct: the issues' accuracy targets at full size (480x640, 15 views, oracle and noisy labels).

Slow tier (``make test-slow``). The scene is a FIND foot that no stand-in scan uses; timings
are not asserted here (``benchmarks/reconstruction.py`` reports them).
"""
import numpy as np
import pytest

from foot.geometry.metrics import evaluate
from reconstruct.config import MatchConfig, OptimConfig, ReconConfig, SfmConfig
from reconstruct.optim import fit_model
from reconstruct.run import point_metrics, run_methods
from reconstruct.sfm import oriented_points
from tests.helpers.synthetic import add_noise, label_views, ring_cameras

pytestmark = pytest.mark.slow

#: FIND shape / pose coefficients (std units) of the eval foot; the stand-ins use other ones
SHAPE, POSE = (-1.2, 1.6, 0.4), (0.8, -0.5, 0.3)


@pytest.fixture(scope="module")
def find_scene(foot_model):
    v, f = foot_model.posed(foot_model.shape.latent(SHAPE), foot_model.pose.latent(POSE),
                            [0.0, 0.0, 0.3], 1.02, [0.01, 0.0, 0.0], side="right")
    v[:, 2] -= v[:, 2].min()
    cams = ring_cameras(15, target=(float(v[:, 0].mean()), float(v[:, 1].mean()), 0.05))
    return (v, f), label_views(v, f, foot_model.surface_toc(), cams)


def test_sfm_point_cloud_targets(find_scene):
    """FIND's surface has fine creases (0.8 % of its faces fold over, at every subdivision
    level), where the true normal turns within a millimetre: the mean normal error carries
    that tail (8.2 deg measured), the median is the SfM normals' own accuracy."""
    gt, views = find_scene
    pc = oriented_points(views, SfmConfig(), np.random.default_rng(0))
    m = point_metrics(pc.points, pc.normals, gt)
    assert m["distance_mm"]["mean"] <= 0.05 and m["normal_deg"]["median"] <= 3.0, m
    assert m["normal_deg"]["mean"] <= 10.0, m


def test_focus_o_targets_and_lm_beats_adam(foot_model, find_scene):
    gt, views = find_scene
    pc = oriented_points(views, SfmConfig(match=MatchConfig(n_samples=300)), np.random.default_rng(0))
    fit = fit_model(foot_model, views, pc.tracks.toc, pc.points, OptimConfig(), np.random.default_rng(0))
    e = evaluate(fit.mesh(foot_model), gt)
    assert e["chamfer_mm"]["mean"] <= 0.3 and e["normal_deg"]["mean"] <= 3.0, e
    adam = fit_model(foot_model, views, pc.tracks.toc, pc.points,
                     OptimConfig(solver="adam", adam_steps=(100, 200)), np.random.default_rng(0))
    assert fit.losses["all"] <= adam.losses["all"]


def test_sfm_plus_o_target(foot_model, find_scene):
    gt, views = find_scene
    out = run_methods(views, ["sfm+o"], ReconConfig(), foot_model)
    e = evaluate((out["sfm+o"].verts, out["sfm+o"].faces), gt)
    assert e["chamfer_mm"]["mean"] <= 0.5, e["chamfer_mm"]


def test_noisy_ablations(foot_model, find_scene):
    gt, views = find_scene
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
        errs[unc] = evaluate(fit.mesh(foot_model), gt, n=3000)["chamfer_mm"]["mean"]
    assert errs[True] < errs[False], errs
