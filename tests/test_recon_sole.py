"""reconstruct.sole and the noisy-TOC smoothing of matching: the unseen sole from the
silhouettes, on a foot-like loaf that stands on the floor (exact ray-cast labels)."""
from dataclasses import replace

import numpy as np
import pytest

from foot.geometry.metrics import evaluate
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
    from foot.geometry.mesh import vertex_normals
    off = v + 0.002 * vertex_normals(v, f)  # a model 2 mm too fat: it folds against every point
    wrong = _hybrid(pc, sole, Result(off, f), cfg, StageTimer(), np.random.default_rng(0))
    assert wrong.counts["fill_points"] == 0 and wrong.counts["sole_points"] > 1000
    for res in (exact, wrong):
        assert evaluate((res.verts, res.faces), (v, f), n=3000)["chamfer_mm"]["mean"] < 1.0


# ---- sole='find': the model's underside deformed to the seam (reconstruct.sole_model) ----
def _loaf_surface(v, f, shift=(0.0, 0.0, 0.0), scale=1.0):
    """The loaf as its own 'model' (TOC = its bounding-box coordinates, as the labels'),
    optionally misfitted: scaled about its centre and shifted (metres)."""
    from reconstruct.sole_model import ModelSurface

    toc = (v - v.min(0)) / (v.max(0) - v.min(0))
    c = v.mean(0)
    return ModelSurface((v - c) * scale + c + np.asarray(shift), f, toc, v.max(0) - v.min(0))


def test_harmonic_fill_reproduces_a_linear_field_inside_a_grid():
    from reconstruct.sole_model import harmonic_fill, uniform_laplacian

    n = 9
    x, y = np.meshgrid(np.arange(n, dtype=float), np.arange(n, dtype=float))
    idx = np.arange(n * n).reshape(n, n)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    lin = np.stack([2 * x.ravel() - y.ravel(), 0.5 * y.ravel(), np.ones(n * n)], 1)
    rim = (x.ravel() == 0) | (y.ravel() == 0) | (x.ravel() == n - 1) | (y.ravel() == n - 1)
    out = harmonic_fill(uniform_laplacian(n * n, faces), rim, np.where(rim[:, None], lin, 0.0))
    assert np.abs(out - lin).max() < 1e-6


def test_seam_offsets_follow_the_tocs_not_the_nearest_vertex(loaf):
    from reconstruct.sole_model import seam_offsets

    v, f, _ = loaf
    surf = _loaf_surface(v, f, shift=(0.004, 0.0, 0.002))
    top = v[:, 2] > 0.02  # the seen part
    seen, off = seam_offsets(surf, v[top], surf.toc[top])
    assert seen[top].all() and not seen[~top].any()
    assert np.allclose(off[top], [-0.004, 0.0, -0.002], atol=1e-9)


def test_model_sole_of_a_misfitted_model_meets_the_seam_and_the_floor(loaf):
    from foot.geometry.toc import closest_point
    from reconstruct.sole_model import model_sole_points

    v, f, views = loaf
    cfg = SfmConfig(match=MatchConfig(n_samples=1500), poisson_depth=7, sole="find")
    pc = oriented_points(views, cfg, np.random.default_rng(0))
    wrong = _loaf_surface(v, f, shift=(0.0, 0.0, 0.004), scale=1.04)  # 4 mm up, 4 % too big
    pts, nrm = model_sole_points(views, pc.points, pc.tracks.toc, wrong, cfg, np.random.default_rng(0))
    moved = closest_point(v, f, pts)[1]
    assert len(pts) > 500 and np.mean(nrm[:, 2] < 0) > 0.85
    raw = closest_point(v, f, wrong.verts[wrong.verts[:, 2] < 0.012])[1]
    assert np.median(moved) < 0.0006 and np.median(raw) > 0.0025, (np.median(moved), np.median(raw))
    sole = sole_completion(views, pc, cfg, surface=wrong, rng=np.random.default_rng(0))
    e = evaluate(mesh_from_points(pc.points, pc.normals, cfg, (sole,)), (v, f), n=4000)
    assert e["chamfer_mm"]["mean"] < 1.0, e["chamfer_mm"]


def test_sole_modes_and_the_old_booleans():
    assert SfmConfig().sole == "find" and SfmConfig(sole=False).sole == "none"
    assert SfmConfig(sole=True).sole == "flat"
    with pytest.raises(ValueError, match="sfm.sole"):
        SfmConfig(sole="plane")


def test_seam_offsets_without_a_matching_point_are_float_and_unseen():
    """No SfM point names a model vertex (all TOCs far from the template): nothing is seen,
    the offsets are floats (no integer division), and the model sole declines (None)."""
    import numpy as np
    from reconstruct.sole_model import ModelSurface, seam_offsets
    verts = np.random.default_rng(0).random((20, 3))
    surf = ModelSurface(verts, np.array([[0, 1, 2]]), verts.copy(), np.ones(3))
    seen, offset = seam_offsets(surf, np.zeros((4, 3)), np.full((4, 3), 50.0))
    assert not seen.any() and offset.dtype == np.float64 and not offset.any()
