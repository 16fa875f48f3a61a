"""The foot model: FIND's field in torch against its ONNX graph, TOC space, placement, latents,
the 5-DoF rig, F in numpy and torch, and bad input."""
import json
import shutil

import numpy as np
import pytest
import torch
import trimesh

from foot.model import skeleton as sk
from foot.model.find import FindField, read_onnx_weights
from foot.model.numpy_model import MODEL_DIR, MESH_LEVEL, load_model
from foot.model.torch_model import TorchFoot, axis_angle_to_matrix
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


def test_torch_field_equals_the_onnx_graph(foot_model):
    rng = np.random.default_rng(0)
    pts = foot_model.verts  # the export's Reshape constants fix its batch to the 1002 vertices
    for _ in range(3):
        zs, zp, zt = _random_latents(foot_model, rng)
        disp_ref, col_ref = _onnx_outputs(pts, zs, zp, zt)
        with torch.no_grad():
            disp, col = foot_model.field(torch.as_tensor(pts, dtype=torch.float32), torch.as_tensor(zs).float(),
                                         torch.as_tensor(zp).float(), torch.as_tensor(zt).float())
        assert np.abs(disp.numpy() - disp_ref).max() <= 1e-5   # metres
        assert np.abs(col.numpy() - col_ref).max() <= 1e-5
        assert np.abs(disp_ref).max() > 1e-3 and col_ref.std() > 0.01  # a real comparison


def test_field_is_per_point_and_batched(foot_model):
    foot = TorchFoot(foot_model, torch.float64)
    rng = np.random.default_rng(1)
    face = torch.as_tensor(rng.integers(0, len(foot_model.faces), 50))
    bary = torch.as_tensor(rng.dirichlet(np.ones(3), 50))
    p = foot.template_points(face, bary)
    lat = [_random_latents(foot_model, rng)[:2] for _ in range(3)]
    zs = torch.as_tensor(np.stack([a for a, _ in lat]))
    zp = torch.as_tensor(np.stack([b for _, b in lat]))
    r, s, t = torch.zeros(3, 3, dtype=torch.float64), torch.ones(3, dtype=torch.float64), torch.zeros(3, 3, dtype=torch.float64)
    batched = foot(p, zs, zp, r, s, t)
    for b in range(3):   # batch entries equal single evaluations, and any point subset works alike
        one = foot(p[:7], zs[b:b + 1], zp[b:b + 1], r[:1], s[:1], t[:1])
        np.testing.assert_allclose(one[0].numpy(), batched[b, :7].numpy(), atol=1e-12)
    ref = foot_model.deform(p.numpy(), lat[0][0], lat[0][1])   # numpy entry point (float32 field)
    np.testing.assert_allclose(batched[0].numpy(), ref, atol=1e-6)


def test_displacement_jacobian_is_exact(foot_model):
    field = foot_model.field.double()
    try:
        feat = field.encode(torch.as_tensor(foot_model.verts[:20]))
        z = torch.as_tensor(np.concatenate(_random_latents(foot_model, np.random.default_rng(2))[:2]))
        disp, J = field.displacement_jacobian(feat, z[:100], z[100:])
        ref = torch.func.jacfwd(lambda q: field.displacement(feat, q[:100], q[100:]))(z)
        np.testing.assert_allclose(J.numpy(), ref.numpy(), atol=1e-12)
        np.testing.assert_allclose(disp.numpy(), field.displacement(feat, z[:100], z[100:]).numpy(), atol=1e-15)
    finally:
        foot_model.field.float()


def test_gradcheck(foot_model):
    foot = TorchFoot(foot_model, torch.float64)
    p = torch.as_tensor(foot_model.verts[[3, 400, 900]])
    zs, zp, _ = _random_latents(foot_model, np.random.default_rng(3))
    params = [torch.as_tensor(zs)[None], torch.as_tensor(zp)[None], torch.tensor([[0.1, -0.2, 0.3]]),
              torch.tensor([1.05]), torch.tensor([[0.01, 0.02, 0.0]])]
    params = [x.double().requires_grad_(True) for x in params]
    assert torch.autograd.gradcheck(lambda *a: foot(p, *a, sign=-1.0), params, eps=1e-6, atol=1e-6)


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
    aa = torch.tensor([[0.0, 0, 0], [1e-9, 0, 0], [0.3, -0.2, 1.1]], dtype=torch.float64)
    np.testing.assert_allclose(axis_angle_to_matrix(aa).numpy(), sk.rodrigues(aa.numpy()), atol=1e-12)
    R = sk.rodrigues(np.array([0.3, -0.2, 1.1]))
    np.testing.assert_allclose(sk.rotation_to_axis_angle(R), [0.3, -0.2, 1.1], atol=1e-10)


def test_bad_parameters(foot_model):
    foot = TorchFoot(foot_model)
    p = torch.as_tensor(foot_model.verts[:4], dtype=torch.float32)
    z = torch.zeros(1, 100)
    with pytest.raises(ValueError, match="z_p"):
        foot(p, z, z[:, :40], torch.zeros(1, 3), torch.ones(1), torch.zeros(1, 3))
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
