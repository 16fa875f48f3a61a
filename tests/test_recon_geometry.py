"""reconstruct: triangulation, sub-pixel matching, filters and normal aggregation (no rendering)."""
import numpy as np
import pytest

from foot.geometry.camera import Camera, intrinsics
from reconstruct.filters import aggregate_normals, floor_filter, reprojection_filter, statistical_outliers
from reconstruct.matching import bilerp_patch, refine_exact, refine_grid, sample_pixels
from reconstruct.triangulate import dlt, reprojection_errors, triangulate
from reconstruct.views import interior, spread_views


def _ring(n, w=480, h=640, f=560.0):
    K = intrinsics(f, w, h)
    cams = []
    for k in range(n):
        a = 2 * np.pi * k / n
        eye = np.array([0.12 + 0.45 * np.cos(a), 0.45 * np.sin(a), 0.25 + 0.1 * (k % 2)])
        cams.append(Camera.look_at(eye, (0.12, 0.0, 0.04), K, w, h, name=f"{k:04d}"))
    return cams


def _tracks(rng, cams, M=2000, p_obs=0.4):
    X = rng.uniform([0.0, -0.05, 0.0], [0.25, 0.05, 0.1], (M, 3))
    uv = np.stack([c.project(X)[0] for c in cams], 1)
    valid = rng.random((M, len(cams))) < p_obs
    valid[:, :2] = True
    return X, uv, valid


@pytest.mark.parametrize("homogeneous", [False, True])
def test_noiseless_matches_triangulate_to_1e6(homogeneous):
    rng = np.random.default_rng(0)
    cams = _ring(12)
    X, uv, valid = _tracks(rng, cams)
    Y = dlt(uv, valid, cams, homogeneous=homogeneous)
    assert np.abs(Y - X).max() < 1e-6
    assert np.abs(triangulate(uv, valid, cams) - X).max() < 1e-6


def test_gauss_newton_lowers_reprojection_error_under_noise():
    rng = np.random.default_rng(1)
    cams = _ring(10)
    X, uv, valid = _tracks(rng, cams)
    noisy = uv + rng.normal(0, 0.5, uv.shape)
    lin = dlt(noisy, valid, cams)
    ref = triangulate(noisy, valid, cams, refine_iters=3)
    e_lin = np.nansum(reprojection_errors(lin, noisy, valid, cams) ** 2, 1)
    e_ref = np.nansum(reprojection_errors(ref, noisy, valid, cams) ** 2, 1)
    assert np.all(e_ref <= e_lin + 1e-9) and e_ref.mean() < e_lin.mean()
    assert np.linalg.norm(ref - X, axis=1).mean() < 1e-3


def test_refinement_leaves_a_degenerate_start_and_refines_the_rest():
    """Starts at a camera's centre and in its image plane (Jacobians infinite, or ~1e20 and
    of rank one: numpy's solve raised "Singular matrix") stop nothing: the other points are
    refined as usual."""
    from reconstruct.triangulate import refine

    rng = np.random.default_rng(2)
    cams = _ring(6)
    X, uv, valid = _tracks(rng, cams, M=50)
    start = X + rng.normal(0, 1e-3, X.shape)
    start[0] = cams[0].center
    start[1] = cams[0].center + 0.01 * cams[0].R[0] + 1e-9 * cams[0].R[2]  # in its image plane
    valid[:2, 0] = True
    got = refine(start, uv, valid, cams, iters=3)
    assert np.all(got[0] == start[0]) and np.all(np.isfinite(got))
    assert np.abs(got[2:] - X[2:]).max() < 1e-6


def test_triangulate_rejects_single_view_tracks():
    cams = _ring(3)
    uv = np.zeros((2, 3, 2))
    valid = np.array([[True, True, False], [True, False, False]])
    with pytest.raises(ValueError, match="at least 2"):
        triangulate(uv, valid, cams)


def _linear_patches(rng, n):
    """3x3 TOC patches of a random affine TOC field and queries at known sub-pixel offsets."""
    A = rng.normal(0, 0.004, (n, 3, 2))
    c = rng.uniform(0.2, 0.8, (n, 3))
    o = np.arange(-1, 2)
    dy, dx = np.meshgrid(o, o, indexing="ij")
    patches = c[:, None, None, :] + A[:, None, None, :, 0] * dx[None, :, :, None] \
        + A[:, None, None, :, 1] * dy[None, :, :, None]
    true = rng.uniform(-0.9, 0.9, (n, 2))
    query = c + np.einsum("nij,nj->ni", A, true)
    return patches, query, true


def test_exact_subpixel_recovers_offsets_and_beats_grid():
    rng = np.random.default_rng(2)
    patches, query, true = _linear_patches(rng, 500)
    exact = refine_exact(patches, query)
    grid = refine_grid(patches, query, upsample=8)
    assert np.abs(exact - true).max() < 1e-6
    err_grid = np.abs(grid - true).max(1)
    assert np.median(err_grid) <= 1 / 16 + 1e-9 and err_grid.mean() > 1e-3
    val = bilerp_patch(patches, exact[:, 0], exact[:, 1])
    assert np.abs(val - query).max() < 1e-8
    d_grid = np.linalg.norm(bilerp_patch(patches, grid[:, 0], grid[:, 1]) - query, axis=1)
    assert d_grid.mean() > 100 * np.linalg.norm(val - query, axis=1).mean()


def test_sampling_excludes_boundary_pixels():
    mask = np.zeros((40, 50), bool)
    mask[5:30, 10:45] = True
    inner = interior(mask, 1)
    assert inner.sum() == 23 * 33
    rows, cols = sample_pixels(inner, 300, np.random.default_rng(0))
    assert len(rows) == 300 and len(set(zip(rows, cols))) == 300
    assert rows.min() >= 6 and rows.max() <= 28 and cols.min() >= 11 and cols.max() <= 43


def test_reprojection_filter_drops_bad_track():
    err = np.array([[0.1, np.nan, 2.9], [0.1, 3.5, np.nan], [np.inf, 0.0, 0.0]])
    assert reprojection_filter(err, 3.0).tolist() == [True, False, False]
    # the paper's mean filter lets the one bad view of the second track through
    assert reprojection_filter(err, 3.0, "mean").tolist() == [True, True, False]
    with pytest.raises(ValueError, match="stat"):
        reprojection_filter(err, 3.0, "median")


def test_floor_filter():
    pts = np.array([[0, 0, 0.01], [0, 0, -0.0005], [0, 0, -0.002]])
    assert floor_filter(pts, 0.001).tolist() == [True, True, False]


def test_statistical_outliers_removes_far_points_only():
    rng = np.random.default_rng(3)
    cloud = rng.normal(0, 0.01, (2000, 3))
    far = np.array([[0.2, 0, 0], [0, -0.3, 0.1]])
    keep = statistical_outliers(np.concatenate([cloud, far]), k=16, std_ratio=2.5)
    assert not keep[-2:].any() and keep[:-2].mean() > 0.97


def test_normal_aggregation_averages_unit_vectors_across_the_wrap():
    # two views see the same normal pointing near azimuth +-pi: angle averaging would give ~0
    cams = _ring(2)
    R = np.stack([c.R for c in cams])
    n_w = np.array([[np.cos(np.pi - 0.1), np.sin(np.pi - 0.1), 0.0],
                    [np.cos(-np.pi + 0.1), np.sin(-np.pi + 0.1), 0.0]])
    n_cam = np.stack([R[0] @ n_w[0], R[1] @ n_w[1]])[None]  # (1, 2, 3)
    valid = np.ones((1, 2), bool)
    out = aggregate_normals(n_cam, valid, R)
    assert np.allclose(out[0], [-1.0, 0.0, 0.0], atol=1e-9)
    single = aggregate_normals(n_cam, valid, R, ref=np.array([1]))
    assert np.allclose(single[0], n_w[1], atol=1e-9)


def test_spread_views_picks_evenly_spaced_azimuths():
    cams = _ring(30)
    pick = spread_views(cams, 5)
    assert pick == [0, 6, 12, 18, 24]
    assert spread_views(cams, 40) == list(range(30))


def test_weighted_refinement_follows_the_confident_view():
    cams = _ring(3)
    X = np.array([[0.1, 0.01, 0.03]])
    uv = np.stack([c.project(X)[0] for c in cams], 1)
    uv[0, 2] += [6.0, 0.0]  # view 2 is off by 6 px
    valid = np.ones((1, 3), bool)
    equal = triangulate(uv, valid, cams, 5)
    trusted = triangulate(uv, valid, cams, 5, weights=np.array([[1.0, 1.0, 1e-4]]))
    assert np.linalg.norm(trusted - X) < 0.1 * np.linalg.norm(equal - X)
