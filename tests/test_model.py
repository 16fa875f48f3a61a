"""The foot model: FIND's field against its ONNX graph, its Jacobians against finite
differences, TOC space, placement, latents, the 5-DoF rig, the batched F, and bad input."""
import json
import shutil

import numpy as np
import pytest
import trimesh

from foot.model import skeleton as sk
from foot.model.batched import BatchedFoot
from foot.model.find import FindField, read_onnx_weights
from foot.model.numpy_model import MODEL_DIR, MESH_LEVEL, load_model
from foot.model.solver import Layout, apply_step, rotation_jacobian, world_jacobian
from foot.io.objfile import read_obj


def _onnx_outputs(points, zs, zp, zt):
    """FIND's own graph on (N, 3) points; onnxruntime when installed, else onnx's evaluator."""
    feeds = {"points": points.astype(np.float32)}
    for name, z in (("shapevec", zs), ("posevec", zp), ("texvec", zt)):
        feeds[name] = np.repeat(z[None].astype(np.float32), len(points), 0)
    try:
        import onnxruntime as ort
        return ort.InferenceSession(str(MODEL_DIR / "model.onnx")).run(None, feeds)
    except ImportError:
        from onnx.reference import ReferenceEvaluator
        return ReferenceEvaluator(str(MODEL_DIR / "model.onnx")).run(None, feeds)


def _random_latents(model, rng):
    return (model.shape.latent(rng.uniform(-2, 2, 3)) + 0.02 * rng.standard_normal(100),
            model.pose.latent(rng.uniform(-2, 2, 3)), model.tex.latent(rng.uniform(-2, 2, 3)))


def test_field_equals_the_onnx_graph(foot_model):
    rng = np.random.default_rng(0)
    pts = foot_model.verts  # the export's Reshape constants fix its batch to the 1002 vertices
    for _ in range(3):
        zs, zp, zt = _random_latents(foot_model, rng)
        disp_ref, col_ref = _onnx_outputs(pts, zs, zp, zt)
        disp, col = foot_model.field(pts, zs, zp, zt)
        assert disp.dtype == col.dtype == np.float32 and disp.shape == col.shape == (len(pts), 3)
        assert np.abs(disp - disp_ref).max() <= 1e-5   # metres
        assert np.abs(col - col_ref).max() <= 1e-5
        assert np.abs(disp_ref).max() > 1e-3 and col_ref.std() > 0.01  # a real comparison


def test_field_takes_shared_or_per_point_latents(foot_model):
    field = foot_model.field
    feat = field.encode(foot_model.verts[:30])
    assert feat.shape == (30, 256) and feat.dtype == np.float32
    zs, zp, zt = _random_latents(foot_model, np.random.default_rng(5))
    shared = field.displacement(feat, zs, zp)
    per_point = field.displacement(feat, np.tile(zs, (30, 1)), np.tile(zp, (30, 1)))
    np.testing.assert_allclose(per_point, shared, atol=1e-7)
    assert field.colour(feat, zt).shape == (30, 3)
    assert field.astype(np.float32) is field and field.astype(np.float64).encode(foot_model.verts[:2]).dtype == np.float64


def test_field_is_per_point_and_batched(foot_model):
    foot = BatchedFoot(foot_model, np.float64)
    rng = np.random.default_rng(1)
    face = rng.integers(0, len(foot_model.faces), 50)
    bary = rng.dirichlet(np.ones(3), 50)
    p = foot.template_points(face, bary)
    lat = [_random_latents(foot_model, rng)[:2] for _ in range(3)]
    zs, zp = np.stack([a for a, _ in lat]), np.stack([b for _, b in lat])
    r, s, t = np.zeros((3, 3)), np.ones(3), np.zeros((3, 3))
    batched = foot(p, zs, zp, r, s, t)
    assert batched.shape == (3, 50, 3)
    for b in range(3):   # batch entries equal single evaluations, and any point subset works alike
        one = foot(p[:7], zs[b:b + 1], zp[b:b + 1], r[:1], s[:1], t[:1])
        np.testing.assert_allclose(one[0], batched[b, :7], atol=1e-12)
    ref = foot_model.deform(p, lat[0][0], lat[0][1])   # the model's own entry point (float32 field)
    np.testing.assert_allclose(batched[0], ref, atol=1e-6)
    assert np.abs(batched[0] - foot_model.to_world(p)).max() > 1e-3   # the field moved the points


def _central(f, x, h):
    """Central differences of f (array-valued) at x along every entry: (*f.shape, len(x))."""
    cols = []
    for k in range(len(x)):
        e = np.zeros_like(x)
        e[k] = h
        cols.append((f(x + e) - f(x - e)) / (2 * h))
    return np.stack(cols, -1)


def test_displacement_jacobian_matches_finite_differences(foot_model):
    """The hand-written back-propagation against central differences of the float64 field."""
    field = foot_model.field.astype(np.float64)
    feat = field.encode(foot_model.verts[:20])
    z = np.concatenate(_random_latents(foot_model, np.random.default_rng(2))[:2])
    disp, J = field.displacement_jacobian(feat, z[:100], z[100:])
    assert disp.shape == (20, 3) and J.shape == (20, 3, 200) and J.dtype == np.float64
    # step 1e-5: central differences agree to ~1e-12 (a step of 1e-4 already crosses ReLU kinks)
    num = _central(lambda q: field.displacement(feat, q[:100], q[100:]), z, 1e-5)
    assert np.abs(J).max() > 1e-3                       # d metres / d latent unit
    assert np.abs(J - num).max() <= 1e-9, np.abs(J - num).max()
    np.testing.assert_allclose(disp, field.displacement(feat, z[:100], z[100:]), atol=1e-15)
    left = np.random.default_rng(6).standard_normal((20, 2, 3))    # a fit's rows d residual / d disp
    np.testing.assert_allclose(field.displacement_jacobian(feat, z[:100], z[100:], left)[1],
                               np.einsum("nkj,njl->nkl", left, J), atol=1e-15)
    J32 = foot_model.field.displacement_jacobian(feat.astype(np.float32), z[:100], z[100:])[1]
    assert J32.dtype == np.float32 and np.abs(J32 - J).max() <= 1e-6 * np.abs(J).max()   # float32 rounding


def test_world_jacobian_matches_finite_differences(foot_model):
    """dX / dtheta of the fits (latents, the rotation as a left increment, log s, t) against
    central differences through :func:`apply_step`, mirrored side."""
    lay = Layout(100)
    pts = BatchedFoot(foot_model, np.float64).fixed(foot_model.verts[[3, 400, 900]])
    zs, zp, _ = _random_latents(foot_model, np.random.default_rng(3))
    theta = lay.pack(zs, zp, [0.1, -0.2, 0.3], 1.05, [0.01, 0.02, 0.0])
    X, J = world_jacobian(pts, lay, theta, -1.0)
    assert X.shape == (3, 3) and J.shape == (3, 3, lay.size)
    world = lambda th: pts.world(*lay.unpack(th), -1.0)
    np.testing.assert_allclose(X, world(theta), atol=1e-15)
    num = _central(lambda d: world(apply_step(theta, d, lay)), np.zeros(lay.size), 1e-5)
    assert np.abs(J - num).max() <= 1e-9, np.abs(J - num).max()    # metres per unit (measured 5e-12)
    _, rigid = world_jacobian(pts, lay, theta, -1.0, latents=False)
    assert not rigid[:, :, :200].any() and np.array_equal(rigid[:, :, 200:], J[:, :, 200:])
    left = np.random.default_rng(7).standard_normal((3, 1, 3))      # a fit's rows d residual / d X
    np.testing.assert_allclose(world_jacobian(pts, lay, theta, -1.0, left=left)[1],
                               np.einsum("nkj,njp->nkp", left, J), atol=1e-14)


def test_toc_box_is_the_template_bbox_in_its_own_frame(foot_model):
    raw = read_obj(MODEL_DIR / "template.obj").verts
    np.testing.assert_array_equal(foot_model.verts, raw)            # no axis flipped or swapped
    np.testing.assert_array_equal(foot_model.toc_lo, raw.min(0))
    np.testing.assert_array_equal(foot_model.toc_hi, raw.max(0))
    toc = foot_model.vertex_toc()
    assert toc.min() == 0.0 and toc.max() == 1.0


def test_placement_puts_the_mean_foot_on_the_floor(foot_model):
    v, f = foot_model.posed(side="left")
    m = trimesh.Trimesh(v, f, process=False)
    assert m.is_watertight and m.volume > 0 and len(f) == 2000 * 4 ** MESH_LEVEL
    lo, hi = m.bounds
    assert abs(lo[2]) < 1e-3 and abs(lo[0]) < 1e-3                  # sole on Z = 0, heel at X = 0
    assert 0.25 < hi[0] - lo[0] < 0.28 and hi[0] - lo[0] > 2.5 * (hi[1] - lo[1])  # long axis X
    R = foot_model.place_R                                          # one rigid transform: a turn about Z
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(R[2], [0, 0, 1], atol=1e-12)
    # FIND's template is a left foot: its medial (arch) side is -y, where the sole lifts
    mid = (v[:, 0] > 0.10) & (v[:, 0] < 0.16)
    assert v[mid & (v[:, 1] < -0.02), 2].min() > v[mid & (v[:, 1] > 0.02), 2].min() + 0.01


def test_right_foot_is_the_mirror_image(foot_model):
    zs, zp, _ = _random_latents(foot_model, np.random.default_rng(4))
    vl, fl = foot_model.posed(zs, zp, side="left", level=1)
    vr, fr = foot_model.posed(zs, zp, side="right", level=1)
    np.testing.assert_allclose(vr, vl * [1, -1, 1])
    assert trimesh.Trimesh(vr, fr, process=False).volume > 0
    assert foot_model.mirror_sign("left") == 1.0 and foot_model.mirror_sign("right") == -1.0


def test_posed_surface_is_the_deformed_template_with_its_features_kept(foot_model):
    zs, zp, _ = _random_latents(foot_model, np.random.default_rng(9))
    for _ in range(2):  # the second call reads the kept encoding
        v, _ = foot_model.posed(zs, zp, r=[0.1, -0.2, 0.3], s=1.1, t=[0.01, 0.0, 0.02], side="right", level=1)
        want = foot_model.place(foot_model.deform(foot_model.surface(1)[0], zs, zp), [0.1, -0.2, 0.3], 1.1,
                                [0.01, 0.0, 0.02], "right")
        np.testing.assert_allclose(v, want, atol=1e-9)
    assert foot_model.surface_features(1).shape == (len(v), foot_model.field.width)


def test_latent_prior(foot_model):
    pr = foot_model.shape
    np.testing.assert_allclose(pr.dirs @ pr.dirs.T, np.eye(3), atol=1e-5)
    c = np.array([1.5, -2.0, 0.5])
    w = pr.whitening() @ (pr.latent(c) - pr.mean)
    np.testing.assert_allclose(w[:3], c, atol=1e-5)
    assert np.abs(w[3:]).max() < 1e-3
    # +-2 std along the second direction: a foot several millimetres longer or shorter
    lengths = [np.ptp(foot_model.posed(pr.latent([0, k, 0]), level=0)[0][:, 0]) for k in (-2, 2)]
    assert 0.003 < abs(lengths[1] - lengths[0]) < 0.02


def test_dense_surface_lies_on_the_template(foot_model):
    from foot.geometry.toc import SurfaceQuery
    v, f = foot_model.surface(2)
    assert len(f) == 32000 and trimesh.Trimesh(v, f, process=False).is_watertight
    d = SurfaceQuery(foot_model.verts, foot_model.faces).closest(v)[3]
    assert d.max() < 1e-12
    np.testing.assert_allclose(foot_model.surface_toc(2)[:len(foot_model.verts)], foot_model.vertex_toc())


def test_rig_weights_and_articulation(foot_model):
    w = foot_model.weights
    assert np.all(w >= -1e-12) and np.allclose(w.sum(1), 1)
    assert sk.POSE_NAMES == foot_model.pose_names and foot_model.pose_limits.shape == (5, 2)
    v0 = foot_model.to_world(foot_model.verts)
    j, pm, par = foot_model.joints_rest, foot_model.pose_map, foot_model.parents
    up = sk.lbs(v0, w, j, [0.3, 0, 0, 0, 0], pm, par)
    heel_sole = (v0[:, 2] < 0.01) & (v0[:, 0] < 0.12)
    assert np.linalg.norm(up - v0, axis=1)[heel_sole].max() < 1e-6   # the sole stays down
    top = v0[:, 2] > 0.13
    assert np.all(up[top, 0] > v0[top, 0] + 0.01)                     # dorsiflexion: shin forward
    ext = sk.lbs(v0, w, j, [0, 0, 0, 0.3, 0], pm, par)
    tips = v0[:, 0] > 0.25
    assert tips.sum() > 3 and np.all(ext[tips, 2] > v0[tips, 2] + 0.003)  # toe extension lifts tips


def test_axis_angle_small_and_large():
    aa = np.array([[0.0, 0, 0], [1e-9, 0, 0], [0.3, -0.2, 1.1]])
    R = sk.rodrigues(aa)
    np.testing.assert_allclose(R[0], np.eye(3), atol=1e-15)
    np.testing.assert_allclose(R[1], [[1, 0, 0], [0, 1, -1e-9], [0, 1e-9, 1]], atol=1e-15)
    np.testing.assert_allclose(sk.rotation_to_axis_angle(R[2]), [0.3, -0.2, 1.1], atol=1e-10)


@pytest.mark.parametrize("r", [[0.0, 0.0, 0.0], [1e-8, 0.0, 0.0], [0.3, -0.2, 1.1], [2.0, 1.0, -0.5]])
def test_rotation_jacobian_maps_axis_angle_steps_to_left_increments(r):
    """Rot(r + dr) = Rot(J dr) Rot(r) to first order: J = rotation_jacobian(r), checked by
    central differences of omega(dr), the axial vector of the skew part of
    Rot(r + dr) Rot(r)^T (sin|omega| / |omega| omega: the same derivative at dr = 0)."""
    r = np.asarray(r, float)
    R0 = sk.rodrigues(r)

    def omega(dr):
        M = sk.rodrigues(r + dr) @ R0.T
        return np.array([M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]]) / 2

    num = _central(omega, np.zeros(3), 1e-5)
    np.testing.assert_allclose(rotation_jacobian(r), num, atol=1e-9)
    if np.linalg.norm(r) > 0.1:
        assert np.abs(rotation_jacobian(r) - np.eye(3)).max() > 0.05   # not the identity


def test_bad_parameters(foot_model):
    foot = BatchedFoot(foot_model)
    p = foot_model.verts[:4]
    z = np.zeros((1, 100))
    with pytest.raises(ValueError, match="z_p"):
        foot(p, z, z[:, :40], np.zeros((1, 3)), np.ones(1), np.zeros((1, 3)))
    with pytest.raises(ValueError, match="bary"):
        foot.template_points(np.arange(4), np.ones((4, 2)))
    field = foot_model.field
    with pytest.raises(ValueError, match="points"):
        field.encode(p[:, :2])
    feat = field.encode(p)
    with pytest.raises(ValueError, match="feat"):
        field.displacement(feat[:, :100], z[0], z[0])
    with pytest.raises(ValueError, match="z_pose"):
        field.displacement(feat, z[0], z[0, :40])
    with pytest.raises(ValueError, match="z_shape"):
        field.displacement_jacobian(feat, np.zeros((3, 100)), z[0])   # (N, L) with the wrong N
    with pytest.raises(ValueError, match="z_tex"):
        field.colour(feat, np.zeros(101))
    with pytest.raises(ValueError, match="left"):
        field.displacement_jacobian(feat, z[0], z[0], np.zeros((4, 2, 2)))
    with pytest.raises(ValueError, match="z_s"):
        foot_model.posed(z_s=np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        foot_model.posed(z_p=np.full(100, np.nan))
    with pytest.raises(ValueError, match="side"):
        foot_model.posed(side="middle")
    with pytest.raises(ValueError, match="coefficients"):
        foot_model.shape.latent([1.0, 2.0])


def test_bad_model_folders(tmp_path):
    with pytest.raises(FileNotFoundError, match="model.onnx"):
        load_model(tmp_path)
    for name in ("template.obj", "latents.json", "model.onnx"):
        shutil.copy(MODEL_DIR / name, tmp_path / name)
    (tmp_path / "model.onnx").write_bytes(b"garbage")
    with pytest.raises(ValueError, match="model.onnx"):
        load_model(tmp_path)
    shutil.copy(MODEL_DIR / "model.onnx", tmp_path / "model.onnx")
    lat = json.loads((tmp_path / "latents.json").read_text())
    del lat["pose"]["V"]
    (tmp_path / "latents.json").write_text(json.dumps(lat))
    with pytest.raises(ValueError, match="latents.json.*pose"):
        load_model(tmp_path)
    assert set(read_onnx_weights(MODEL_DIR / "model.onnx")) >= {"B", "freq", "mlp_disp.6.weight"}


def test_vendored_files_keep_the_licence():
    text = (MODEL_DIR / "LICENSE").read_text()
    assert "MIT" in text and "Boyne" in text
    assert FindField.from_onnx(MODEL_DIR / "model.onnx").freq == pytest.approx(2 * np.pi, rel=1e-6)
