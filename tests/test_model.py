"""The parametric foot model: template, skeleton, shape space, F in numpy and torch."""
import numpy as np
import pytest
import torch
import trimesh

from foot.model import FootModel, build_model, model_from_template_obj, ModelConfig
from foot.model_torch import TorchFoot, axis_angle_to_matrix
from foot.objfile import ObjMesh, write_obj
from foot.shapegen import ShapeSpaceConfig
from foot.skeleton import POSE_NAMES, rodrigues
from foot.template import TemplateConfig, build_template


def test_template_is_a_watertight_adult_foot(foot_model):
    m = trimesh.Trimesh(foot_model.verts, foot_model.faces, process=False)
    assert m.is_watertight and m.is_winding_consistent and m.volume > 0
    assert m.euler_number == 2  # a sphere: no handles
    assert 5000 <= len(foot_model.verts) <= 30000
    lo, hi = m.bounds
    assert 0.24 <= hi[0] - lo[0] <= 0.28           # length along x
    assert hi[0] - lo[0] > 2 * (hi[1] - lo[1])     # long axis is x
    assert abs(lo[2]) < 1e-9 and hi[2] <= 0.151    # sole on z = 0, leg cut at 15 cm
    sole = foot_model.verts[:, 2] < 1e-4
    assert sole.sum() > 100                        # a flat sole rests on the floor


def test_template_has_five_separate_toes(foot_model):
    m = trimesh.Trimesh(foot_model.verts, foot_model.faces, process=False)
    # a vertical cut across the toes, just behind the tips of toes 1-4: four separate loops
    section = m.section(plane_origin=[0.215, 0, 0], plane_normal=[1, 0, 0])
    assert section is not None
    loops = [e for e in section.discrete if len(e) > 3]
    assert len(loops) >= 4
    # the little toe reaches beyond the forefoot on its own
    tip5 = foot_model.verts[foot_model.weights[:, 6] > 0.9]
    assert len(tip5) > 20 and tip5[:, 0].max() > 0.2


def test_template_build_is_deterministic():
    cfg = TemplateConfig(voxel=0.004, faces=3000)
    a, b = build_template(cfg), build_template(cfg)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_shape_space(foot_model):
    K = foot_model.n_shape
    assert K >= 8
    np.testing.assert_allclose(foot_model.shaped(np.zeros(K)), foot_model.verts)
    flat = foot_model.shape_basis.reshape(K, -1)
    gram = flat @ flat.T
    assert np.allclose(gram - np.diag(np.diag(gram)), 0, atol=1e-9 * gram.max())  # PCA: orthogonal
    lengths = [np.ptp(foot_model.shaped(z)[:, 0]) for z in (-2 * np.eye(K)[0], 2 * np.eye(K)[0])]
    assert abs(lengths[1] - lengths[0]) > 0.01  # the first component changes length by cm


def test_skinning_weights_and_rest_pose(foot_model):
    w = foot_model.weights
    assert np.all(w >= -1e-12) and np.allclose(w.sum(1), 1)
    v, _ = foot_model.posed()
    np.testing.assert_allclose(v, foot_model.verts, atol=1e-12)
    assert POSE_NAMES == foot_model.pose_names and foot_model.pose_limits.shape == (5, 2)


@pytest.mark.parametrize("dof,sign_axis", [(0, (0, +1)), (3, (2, +1))])
def test_articulation_moves_the_right_parts(foot_model, dof, sign_axis):
    z_p = np.zeros(5)
    z_p[dof] = 0.3
    v, _ = foot_model.posed(z_p=z_p)
    moved = np.linalg.norm(v - foot_model.verts, axis=1)
    sole_heel = (foot_model.verts[:, 2] < 0.01) & (foot_model.verts[:, 0] < 0.12)
    assert moved[sole_heel].max() < 1e-6  # the sole under the heel stays on the floor
    if dof == 0:   # dorsiflexion: the top of the leg moves towards the toes
        top = foot_model.verts[:, 2] > 0.14
        assert np.all(v[top, 0] > foot_model.verts[top, 0] + 0.01)
    else:          # toe extension lifts the toe tips
        tips = foot_model.verts[:, 0] > 0.24
        assert np.all(v[tips, 2] > foot_model.verts[tips, 2] + 0.005)


def test_left_foot_is_the_mirror_image(foot_model):
    vr, fr = foot_model.posed(z_p=[0.1, 0.1, 0.1, 0.1, 0.1])
    vl, fl = foot_model.posed(z_p=[0.1, 0.1, 0.1, 0.1, 0.1], side="left")
    np.testing.assert_allclose(vl, vr * [1, -1, 1])
    assert trimesh.Trimesh(vl, fl, process=False).volume > 0


def _params(K, B=2, dtype=torch.float64, seed=0):
    g = torch.Generator().manual_seed(seed)
    return (torch.randn(B, K, generator=g, dtype=dtype), 0.2 * torch.randn(B, 5, generator=g, dtype=dtype),
            0.3 * torch.randn(B, 3, generator=g, dtype=dtype), 1 + 0.1 * torch.rand(B, generator=g, dtype=dtype),
            0.05 * torch.randn(B, 3, generator=g, dtype=dtype))


@pytest.mark.parametrize("side", ["right", "left"])
def test_torch_matches_numpy(foot_model, side):
    foot = TorchFoot(foot_model, torch.float64)
    z_s, z_p, r, s, t = _params(foot_model.n_shape)
    sign = 1.0 if side == "right" else -1.0
    V = foot.vertices(z_s, z_p, r, s, t, sign)
    for b in range(2):
        ref, _ = foot_model.posed(z_s[b].numpy(), z_p[b].numpy(), r[b].numpy(), float(s[b]), t[b].numpy(), side)
        np.testing.assert_allclose(V[b].numpy(), ref, atol=1e-12)


def test_points_interpolate_vertices(foot_model):
    foot = TorchFoot(foot_model, torch.float64)
    params = _params(foot_model.n_shape, B=1)
    face = torch.tensor([0, 5, 100])
    bary = torch.tensor([[1.0, 0, 0], [0.2, 0.3, 0.5], [0, 0, 1.0]], dtype=torch.float64)
    P = foot.points(face, bary, *params)
    V = foot.vertices(*params)
    f = foot.faces[face]
    np.testing.assert_allclose(P[0, 0].numpy(), V[0, f[0, 0]].numpy())
    np.testing.assert_allclose(P[0, 1].numpy(), (0.2 * V[0, f[1, 0]] + 0.3 * V[0, f[1, 1]] + 0.5 * V[0, f[1, 2]]).numpy())


def test_gradcheck(foot_model):
    foot = TorchFoot(foot_model, torch.float64)
    face = torch.tensor([10, 2000, 9000])
    bary = torch.tensor([[0.2, 0.3, 0.5]] * 3, dtype=torch.float64)
    params = [p.requires_grad_(True) for p in _params(foot_model.n_shape, B=1)]
    assert torch.autograd.gradcheck(lambda *a: foot.points(face, bary, *a), params, eps=1e-6, atol=1e-6)


def test_axis_angle_small_and_large():
    aa = torch.tensor([[0.0, 0, 0], [1e-9, 0, 0], [0.3, -0.2, 1.1]], dtype=torch.float64)
    np.testing.assert_allclose(axis_angle_to_matrix(aa).numpy(), rodrigues(aa.numpy()), atol=1e-12)


def test_bad_parameters(foot_model):
    foot = TorchFoot(foot_model)
    z_s, z_p, r, s, t = _params(foot_model.n_shape, dtype=torch.float32)
    with pytest.raises(ValueError, match="z_p"):
        foot.vertices(z_s, z_p[:, :4], r, s, t)
    with pytest.raises(ValueError, match="z_s"):
        foot_model.posed(z_s=np.zeros(3))
    with pytest.raises(ValueError, match="finite"):
        foot_model.posed(z_p=[np.nan, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="side"):
        foot_model.posed(side="middle")


def test_save_load_round_trip(foot_model, tmp_path):
    foot_model.save(tmp_path / "m.npz")
    back = FootModel.load(tmp_path / "m.npz")
    np.testing.assert_array_equal(back.verts, foot_model.verts)
    np.testing.assert_array_equal(back.shape_basis, foot_model.shape_basis)
    assert back.bone_names == foot_model.bone_names and back.meta == foot_model.meta
    with pytest.raises(FileNotFoundError, match="missing.npz"):
        FootModel.load(tmp_path / "missing.npz")


def test_user_template_obj_defines_the_toc_space(tmp_path):
    v, f = build_template(TemplateConfig(voxel=0.004, faces=3000))
    write_obj(tmp_path / "template.obj", ObjMesh(v, f))
    cfg = ModelConfig(shape=ShapeSpaceConfig(n_samples=30, n_components=8))
    m = model_from_template_obj(tmp_path / "template.obj", cfg)
    assert len(m.verts) == len(v) and m.n_shape == 8
    toc = m.vertex_toc()
    assert toc.min() == pytest.approx(0) and toc.max() == pytest.approx(1)
    write_obj(tmp_path / "mm.obj", ObjMesh(v * 1000, f))   # millimetres: refused with a reason
    with pytest.raises(ValueError, match="metres"):
        model_from_template_obj(tmp_path / "mm.obj", cfg)
