"""TOC encoding and decoding, and the exact closest-point query behind it."""
import numpy as np
import pytest
import trimesh

from foot.toc import SurfaceQuery, TocDecoder, closest_on_triangles, encode, unnormalise


def test_vertex_toc_fills_the_unit_box(foot_model):
    toc = foot_model.vertex_toc()
    np.testing.assert_allclose(toc.min(0), 0, atol=1e-12)
    np.testing.assert_allclose(toc.max(0), 1, atol=1e-12)


def test_encode_decode_round_trip(foot_model):
    mesh = trimesh.Trimesh(foot_model.verts, foot_model.faces, process=False)
    pts, _ = trimesh.sample.sample_surface(mesh, 3000, seed=3)
    toc = encode(pts, foot_model.toc_lo, foot_model.toc_hi)
    assert np.all((toc >= 0) & (toc <= 1))
    np.testing.assert_allclose(unnormalise(toc, foot_model.toc_lo, foot_model.toc_hi), pts, atol=1e-12)
    face, bary, back = TocDecoder(foot_model).decode(toc)
    np.testing.assert_allclose(back, pts, atol=1e-9)
    recon = np.einsum("nk,nki->ni", bary, foot_model.verts[foot_model.faces[face]])
    np.testing.assert_allclose(recon, pts, atol=1e-9)
    assert np.all(bary >= -1e-9) and np.allclose(bary.sum(1), 1)


def test_decode_off_surface_is_the_nearest_surface_point(foot_model):
    mesh = trimesh.Trimesh(foot_model.verts, foot_model.faces, process=False)
    pts, _ = trimesh.sample.sample_surface(mesh, 1000, seed=4)
    q = pts + np.random.default_rng(0).normal(scale=0.001, size=pts.shape)
    _, _, back = TocDecoder(foot_model).decode(encode(q, foot_model.toc_lo, foot_model.toc_hi))
    _, dist, _ = trimesh.proximity.closest_point(mesh, q)
    mine = np.linalg.norm(back - q, axis=1)
    assert np.all(mine <= dist + 1e-5)
    assert np.median(np.abs(mine - dist)) < 1e-9


def test_closest_on_triangles_against_brute_force():
    rng = np.random.default_rng(1)
    a, b, c = (rng.normal(size=(400, 3)) for _ in range(3))
    p = rng.normal(size=(400, 3)) * 2
    pts, bary = closest_on_triangles(p, a, b, c)
    u, v = np.meshgrid(np.linspace(0, 1, 80), np.linspace(0, 1, 80))
    keep = u + v <= 1
    u, v = u[keep], v[keep]
    grid = a[:, None] + u[None, :, None] * (b - a)[:, None] + v[None, :, None] * (c - a)[:, None]
    brute = np.linalg.norm(grid - p[:, None], axis=-1).min(1)
    mine = np.linalg.norm(pts - p, axis=1)
    assert np.all(mine <= brute + 1e-12)
    assert np.all(brute - mine < 0.05)
    assert np.all(bary >= -1e-12)


def test_bad_input(foot_model):
    dec = TocDecoder(foot_model)
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        dec.decode(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="NaN"):
        SurfaceQuery(foot_model.verts, foot_model.faces).closest(np.full((2, 3), np.nan))


def test_surface_query_is_exact_against_brute_force(foot_model):
    rng = np.random.default_rng(5)
    q = foot_model.verts[rng.choice(len(foot_model.verts), 60)] + rng.normal(scale=0.004, size=(60, 3))
    q = np.concatenate([q, rng.normal(scale=0.2, size=(5, 3))])   # and a few far away
    _, _, _, d = SurfaceQuery(foot_model.verts, foot_model.faces).closest(q)
    tri = foot_model.verts[foot_model.faces]
    for i, p in enumerate(q):
        pp = np.repeat(p[None], len(tri), 0)
        brute = np.linalg.norm(closest_on_triangles(pp, tri[:, 0], tri[:, 1], tri[:, 2])[0] - pp, axis=1).min()
        assert d[i] == pytest.approx(brute, abs=1e-12)
