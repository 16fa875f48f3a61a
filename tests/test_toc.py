"""TOC encoding and decoding, and the exact closest-point query behind it."""
import numpy as np
import pytest
import trimesh

from foot.geometry.toc import SurfaceQuery, TocDecoder, closest_on_triangles, encode, unnormalise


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


@pytest.mark.parametrize("side", ["left", "right"])
def test_handedness_names_the_foot_from_exact_labels(foot_model, side):
    """Exact TOC labels of the posed FIND foot (the FIND boundary: the template is a left foot,
    a right foot carries its mirror image's TOC) vote for the side shown from any camera and
    roll; a mirrored image votes for the other foot and a quarter turn changes nothing."""
    from foot.geometry.camera import Camera, intrinsics
    from foot.geometry.raster import render_labels
    from foot.geometry.toc import handedness
    verts, faces = foot_model.posed(side=side, level=1)
    toc = foot_model.surface_toc(level=1)
    dec = TocDecoder(foot_model)
    centre = verts.mean(0)
    for eye, roll in (((0.0, 0.0, 0.6), 0.0), ((0.35, -0.4, 0.25), 1.2), ((-0.45, 0.2, 0.3), -2.5)):
        cam = Camera.look_at(centre + np.array(eye), centre, intrinsics(120.0, 64, 80), 64, 80, roll=roll)
        lab = render_labels(verts, faces, toc, cam)
        mask = lab["mask"] > 0.5
        p, n = handedness(lab["toc"], mask, dec)
        assert n > 100 and (p > 0.95 if side == "left" else p < 0.05), (eye, p, n)
        p_flip, _ = handedness(lab["toc"][:, ::-1], mask[:, ::-1], dec)
        p_turn, _ = handedness(np.rot90(lab["toc"]), np.rot90(mask), dec)
        assert abs(p_flip - (1 - p)) < 0.05 and abs(p_turn - p) < 0.05


def test_handedness_bad_input(foot_model):
    from foot.geometry.toc import handedness
    dec = TocDecoder(foot_model)
    with pytest.raises(ValueError, match="toc must be"):
        handedness(np.zeros((4, 4, 2)), np.ones((4, 4), bool), dec)
    assert handedness(np.zeros((4, 4, 3)), np.zeros((4, 4), bool), dec) == (None, 0)
