"""reconstruct.measure: foot measurements on shapes of known dimensions and on model feet."""
import json

import numpy as np
import pytest
import trimesh
from PIL import Image

from reconstruct.measure import main, measure

KEYS = ("length_mm", "ball_width_mm", "heel_width_mm", "ball_girth_mm", "instep_height_mm",
        "arch_height_mm")


def _values(m):
    return np.array([getattr(m, k) for k in KEYS])


def _yaw(verts, angle, shift=(0.0, 0.0)):
    c, s = np.cos(angle), np.sin(angle)
    return verts @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T + [*shift, 0.0]


def test_box_foot_exact():
    L, W, H = 0.26, 0.10, 0.06
    box = trimesh.creation.box(extents=(L, W, H)).subdivide().subdivide()
    v = _yaw(box.vertices + [L / 2, 0.0, H / 2], np.radians(33.0), (0.4, -0.2))
    m = measure(v, box.faces)
    expected = [1000 * L, 1000 * W, 1000 * W, 2000 * (W + H), 1000 * H, 0.0]
    assert np.allclose(_values(m), expected, atol=1e-6)
    assert abs(abs(np.dot(m.axis[:2], [np.cos(np.radians(33)), np.sin(np.radians(33))])) - 1) < 1e-9


def test_ellipsoid_foot_analytic():
    a, b, c = 0.13, 0.05, 0.035  # semi-axes, metres; centred over the floor
    s = trimesh.creation.icosphere(subdivisions=5, radius=1.0)
    m = measure(s.vertices * [a, b, c] + [a, 0.0, c], s.faces)
    k = np.sqrt(1 - 0.2**2)  # section scale at 60 % and at 40 % of the length (0.2 a off centre)
    e1, e2 = b * k, c * k
    h = ((e1 - e2) / (e1 + e2)) ** 2
    girth = np.pi * (e1 + e2) * (1 + 3 * h / (10 + np.sqrt(4 - 3 * h)))  # Ramanujan
    arch = c - c * k * np.sqrt(1 - 0.5**2)  # a quarter width in from the edge
    expected = 1000 * np.array([2 * a, 2 * b * k, 2 * b * 0.8, girth, 2 * c, arch])
    assert np.allclose(_values(m), expected, atol=0.3)
    assert m.side == "right" and m.side_source == "auto"  # symmetric: the documented default


def _footprint_axis_by_sampling(v, f, n, seed):
    """Independent footprint axis: PCA of n random samples of the projected sole triangles."""
    tri = v[f]
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    sole = (nrm[:, 2] < 0) & (tri[:, :, 2].max(axis=1) <= v[:, 2].min() + 0.015)
    flat = v.copy()
    flat[:, 2] = 0.0
    pts, _ = trimesh.sample.sample_surface(trimesh.Trimesh(flat, f[sole], process=False), n,
                                           seed=seed)
    evals, evecs = np.linalg.eigh(np.cov(pts[:, :2].T))
    return evecs[:, -1] * np.sign(evecs[0, -1])


def _vertex_truth(v, axis):
    """Length and band widths straight from the vertices, along ``axis``, metres."""
    left = np.array([-axis[1], axis[0]])
    u, w = v[:, :2] @ axis, v[:, :2] @ left
    L = np.ptp(u)
    band = lambda lo, hi: np.ptp(w[(u >= u.min() + lo * L) & (u <= u.min() + hi * L)])  # noqa: E731
    return np.array([L, band(0.60, 0.75), band(0.10, 0.20)])


@pytest.fixture(scope="module")
def model():
    from foot.model.numpy_model import default_model
    return default_model()


@pytest.mark.parametrize("shape_seed, side", [(None, "right"), (11, "left")])
def test_model_feet_length_and_width_within_1mm(model, shape_seed, side):
    z_s = None if shape_seed is None else model.shape.latent(np.random.default_rng(shape_seed).uniform(-2, 2, 3))
    v, f = model.posed(z_s=z_s, side=side)
    m = measure(v, f)
    assert m.side == side and m.side_source == "auto"
    axis = _footprint_axis_by_sampling(v, f, n=100_000, seed=shape_seed or 0)
    angle = np.degrees(np.arccos(min(1.0, abs(float(np.dot(axis, m.axis[:2]))))))
    assert angle < 0.3
    truth = 1000 * _vertex_truth(v[v[:, 2] <= 0.10], np.asarray(m.axis[:2]))
    assert np.abs(_values(m)[:3] - truth).max() < 1.0
    # the model's long axis is X by construction: the footprint axis is close to it
    assert abs(m.axis[1]) < np.sin(np.radians(5.0))
    assert 60 < m.instep_height_mm < 90 and 0 <= m.arch_height_mm < 25
    assert 0.9 * 2 * (m.ball_width_mm + 40) < m.ball_girth_mm < 1.3 * 2 * (m.ball_width_mm + 60)


def test_two_model_shapes_differ_and_yaw_invariant(model):
    small, big = model.shape.latent([0, -2, 0]), model.shape.latent([0, 2, 0])
    a, b = measure(*model.posed(z_s=small)), measure(*model.posed(z_s=big))
    assert abs(a.length_mm - b.length_mm) > 5.0
    v, f = model.posed(z_s=big)
    turned = measure(_yaw(v, np.radians(-70.0), (0.3, 0.1)), f)
    assert np.allclose(_values(turned), _values(b), atol=0.05)


def test_cli_writes_json_and_png(tmp_path, model, capsys):
    from foot.io.mesh_io import save_mesh
    v, f = model.posed()
    save_mesh(tmp_path / "foot.obj", v, f)
    assert main([f"mesh={tmp_path / 'foot.obj'}", f"out={tmp_path / 'm'}", "side=right"]) == 0
    data = json.loads((tmp_path / "m" / "measurements.json").read_text())
    ref = measure(v, f, side="right")
    for k in KEYS:
        assert data[k] == pytest.approx(getattr(ref, k), abs=1e-6)  # OBJ text round trip
    assert data["settings"]["cut"] == 0.10 and data["side_source"] == "given"
    img = np.asarray(Image.open(tmp_path / "m" / "landmarks.png").convert("RGB"))
    assert img.shape[0] > 300 and img.shape[1] > 500
    assert (img[..., 0] > 150).sum() > 50 and ((img[..., 0] > 150) & (img[..., 1] < 50)).sum() > 50
    assert "length" in capsys.readouterr().out


def test_bad_input():
    s = trimesh.creation.icosphere(subdivisions=2, radius=0.05)
    v = s.vertices + [0.0, 0.0, 0.05]
    with pytest.raises(ValueError, match="lowest point"):
        measure(v + [0, 0, 0.2], s.faces)
    bad = v.copy()
    bad[3] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        measure(bad, s.faces)
    with pytest.raises(ValueError, match="side"):
        measure(v, s.faces, side="both")
    with pytest.raises(SystemExit):
        main(["mesh_path=foo.obj"])
