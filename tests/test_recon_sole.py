"""reconstruct.sole and the noisy-TOC smoothing of matching: the unseen sole from the
silhouettes, on a foot-like loaf that stands on the floor (exact ray-cast labels)."""
from dataclasses import replace

import numpy as np
import pytest

from foot.metrics import evaluate
from reconstruct.config import MatchConfig, SfmConfig
from reconstruct.matching import smooth_toc
from reconstruct.poisson import onto_floor
from reconstruct.sfm import mesh_from_points, oriented_points, sole_completion
from reconstruct.sole import hull_inside, underside_heights
from tests.helpers.synthetic import ellipsoid, label_views, ring_cameras

W, H, F = 240, 320, 280.0


@pytest.fixture(scope="module")
def loaf():
    """An ellipsoid sunk 12 mm into the floor and flattened there: a flat contact patch
    (an ellipse of semi-axes about 71 x 27 mm) under walls that bulge out above it, so the
    lowest part of the walls and the whole sole are never seen from the ring."""
    v, f, _ = ellipsoid(radii=(0.12, 0.045, 0.04), subdivisions=5)
    v = v - [0.0, 0.0, 0.012]
    v[:, 2] = np.maximum(v[:, 2], 0.0)
    toc = (v - v.min(0)) / (v.max(0) - v.min(0))
    cams = ring_cameras(8, f=F, width=W, height=H)
    return v, f, label_views(v, f, toc, cams)


def _contact(x, y):
    """Inside the loaf's contact ellipse, with the ellipsoid's centre at (0.12, 0)."""
    r = np.sqrt(1 - (0.028 / 0.04) ** 2)
    return ((x - 0.12) / (0.12 * r)) ** 2 + (y / (0.045 * r)) ** 2 <= 1


def test_hull_inside_keeps_the_solid_and_carves_the_floor_around_it(loaf):
    _, _, views = loaf
    inside = hull_inside(np.array([[0.12, 0.0, 0.01], [0.12, 0.0, 0.0], [0.12, 0.08, 0.0],
                                   [0.30, 0.0, 0.0]]), views)
    assert inside.tolist() == [True, True, False, False]


def test_underside_is_the_contact_patch_and_nothing_outside(loaf):
    _, _, views = loaf
    xy, h = underside_heights(views, np.array([0.0, -0.06]), np.array([0.24, 0.06]),
                              spacing=0.003, height=0.02, step=0.001)
    x, y = xy[..., 0], xy[..., 1]
    core = _contact(0.12 + (x - 0.12) * 1.15, y * 1.15)  # 15 % inside the patch's rim
    assert core.sum() > 300 and np.all(h[core] == 0.0)
    far = ((x - 0.12) / 0.13) ** 2 + (y / 0.055) ** 2 > 1  # a centimetre off the widest wall
    assert np.all(np.isnan(h[far]))


def test_sole_completion_closes_the_bottom(loaf):
    v, f, views = loaf
    cfg = SfmConfig(match=MatchConfig(n_samples=1500), poisson_depth=7)
    pc = oriented_points(views, cfg, np.random.default_rng(0))
    sole = sole_completion(views, pc, cfg)
    assert len(sole[0]) > 100 and np.all(sole[1][:, 2] < 0)
    assert len(sole_completion(views, pc, replace(cfg, sole=False))[0]) == 0
    with_sole = evaluate(mesh_from_points(pc.points, pc.normals, cfg, (sole,)), (v, f), n=4000)
    without = evaluate(mesh_from_points(pc.points, pc.normals, cfg), (v, f), n=4000)
    assert with_sole["gt_to_pred"]["chamfer_mm"]["mean"] < 0.5 * without["gt_to_pred"]["chamfer_mm"]["mean"]
    assert with_sole["chamfer_mm"]["mean"] < 1.0, with_sole["chamfer_mm"]


def test_onto_floor_moves_only_what_dips_below():
    v = np.array([[0.0, 0.0, -0.001], [0.1, 0.0, 0.02], [0.0, 0.1, 0.0]])
    out = onto_floor(v)
    assert out[:, 2].tolist() == [0.0, 0.02, 0.0] and v[0, 2] == -0.001


def test_smooth_toc_removes_declared_noise_and_leaves_exact_maps(loaf):
    _, _, views = loaf
    view = views[0]
    same, sigma = smooth_toc(view, 0.0015, 2.0)
    assert same is view and sigma == 0.0
    rng = np.random.default_rng(1)
    std = np.where(view.mask[..., None], 0.005, 0.0).astype(np.float32).repeat(3, -1)
    noisy = replace(view, toc=(view.toc + rng.normal(0, 0.005, view.toc.shape) * view.mask[..., None]
                               ).astype(np.float32), toc_std=std)
    smooth, sigma = smooth_toc(noisy, 0.0015, 2.0)
    assert sigma == pytest.approx(0.005 / (2 * np.sqrt(np.pi) * 0.0015))
    from reconstruct.views import interior
    inner = interior(view.mask, 3)
    before = np.abs(noisy.toc - view.toc)[inner].mean()
    after = np.abs(smooth.toc - view.toc)[inner].mean()
    assert after < 0.45 * before, (before, after)
    assert np.all(smooth.toc[~view.mask] == 0)


def test_hybrid_fills_from_the_model_only_where_it_agrees_with_the_points(loaf):
    from reconstruct.config import ReconConfig
    from reconstruct.run import Result, _hybrid
    from reconstruct.timing import StageTimer

    v, f, views = loaf
    cfg = ReconConfig(sfm=SfmConfig(match=MatchConfig(n_samples=1500), poisson_depth=7))
    pc = oriented_points(views, cfg.sfm, np.random.default_rng(0))
    sole = sole_completion(views, pc, cfg.sfm)
    exact = _hybrid(pc, sole, Result(v, f), cfg, StageTimer(), np.random.default_rng(0))
    assert exact.counts["fill_points"] > 1000 and exact.counts["sole_points"] == 0
    from foot.geometry import vertex_normals
    off = v + 0.002 * vertex_normals(v, f)  # a model 2 mm too fat: it folds against every point
    wrong = _hybrid(pc, sole, Result(off, f), cfg, StageTimer(), np.random.default_rng(0))
    assert wrong.counts["fill_points"] == 0 and wrong.counts["sole_points"] > 1000
    for res in (exact, wrong):
        assert evaluate((res.verts, res.faces), (v, f), n=3000)["chamfer_mm"]["mean"] < 1.0
