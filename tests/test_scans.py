"""The stand-in scans and TOC baking (fit the model, transfer TOC and skinning)."""
import json
import shutil

import numpy as np
import pytest
import trimesh
from PIL import Image

from foot.io.objfile import read_obj
from foot.standins.scans import load_baked, load_scan, pose_scan


def _template_mm(model, toc_a, toc_b):
    return np.linalg.norm((toc_a - toc_b) * (model.toc_hi - model.toc_lo), axis=1) * 1000


def test_standin_arrives_like_a_scan(standin_scan, foot_model):
    scan = load_scan(standin_scan)
    assert scan.side == "left"
    mesh = scan.mesh
    assert len(mesh.verts) != len(foot_model.verts)          # its own topology
    assert mesh.uv is not None and mesh.face_uv.shape == mesh.faces.shape
    tm = trimesh.Trimesh(mesh.verts, mesh.faces, process=False)
    assert tm.is_watertight and tm.volume > 0
    assert abs(mesh.verts[:, 2].min()) < 1e-3                # standing on the floor
    tex = np.asarray(Image.open(scan.texture).convert("RGB"), float)
    assert tex.shape[0] >= 512 and tex.std(axis=(0, 1)).max() > 3  # not a flat colour


def test_baked_toc_matches_the_known_correspondence(standin_scan, foot_model):
    baked = load_baked(standin_scan)
    truth = np.load(standin_scan / "truth.npz")
    err = _template_mm(foot_model, baked["toc"], truth["toc"])
    assert np.median(err) <= 1.0
    assert np.percentile(err, 95) <= 3.0
    assert baked["fit"]["side"] == "left"
    assert np.allclose(baked["weights"].sum(1), 1, atol=1e-9)


def test_pose_scan_articulates_the_scan(standin_scan):
    scan = load_scan(standin_scan)
    baked = load_baked(standin_scan)
    v0 = scan.mesh.verts
    np.testing.assert_allclose(pose_scan(v0, baked, np.zeros(5)), v0, atol=1e-12)
    v = pose_scan(v0, baked, [0.3, 0, 0, 0, 0])
    moved = np.linalg.norm(v - v0, axis=1)
    top, heel_sole = v0[:, 2] > 0.13, (v0[:, 2] < 0.005) & (baked["toc"][:, 0] < 0.4)
    assert moved[top].min() > 0.01 and moved[heel_sole].max() < 1e-4
    # dorsiflexion tilts the shin towards the toes (toc x grows towards the toes)
    toes = baked["toc"][:, 0] > 0.9
    toe_dir = v0[toes].mean(0) - v0[top].mean(0)
    assert np.dot((v[top] - v0[top]).mean(0)[:2], toe_dir[:2]) > 0


def test_bad_scan_folders(tmp_path, standin_scan, foot_model):
    with pytest.raises(FileNotFoundError, match="scan folder not found"):
        load_scan(tmp_path / "nope")
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(FileNotFoundError, match="no .obj"):
        load_scan(empty)
    broken = tmp_path / "broken"
    shutil.copytree(standin_scan, broken)
    (broken / "texture.png").write_bytes(b"not a png")
    with pytest.raises(ValueError, match="texture.png"):
        load_scan(broken)
    (broken / "texture.png").unlink()
    with pytest.raises(FileNotFoundError, match="texture"):
        load_scan(broken)
    bad_obj = tmp_path / "bad.obj"
    bad_obj.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    with pytest.raises(ValueError, match="bad.obj.*out of range"):
        read_obj(bad_obj)
    with pytest.raises(FileNotFoundError, match="not baked"):
        load_baked(empty)


def test_bake_fits_a_foot_find_did_not_generate(foot_model):
    """An out-of-model (procedural) foot: no known correspondence, so the fit's surface
    distance is what is checked; TOC stays in the box and follows the foot's long axis."""
    from foot.model.fit import FitConfig, fit_to_surface
    from foot.standins.scans import transfer
    from foot.standins.shapegen import out_of_model_foot

    v, f = out_of_model_foot(None, "left", voxel=0.003, faces=8000)
    fit = fit_to_surface(foot_model, v, f, "left", FitConfig(rounds=6, n_points=2000))
    out = transfer(foot_model, fit, v, 1)
    d = out["surface_dist"] * 1000
    assert np.median(d) < 5.0 and fit.losses["median_mm"] < 5.0, fit.losses
    assert np.all((out["toc"] > -0.05) & (out["toc"] < 1.05))
    heel, toes = v[:, 0] < np.percentile(v[:, 0], 5), v[:, 0] > np.percentile(v[:, 0], 95)
    assert out["toc"][heel, 0].mean() < 0.2 and out["toc"][toes, 0].mean() > 0.8


@pytest.mark.slow
def test_all_eight_standins(cache_dir, foot_model):
    from foot.standins.scans import ensure_scans
    folders = ensure_scans(cache_dir, foot_model)
    assert len(folders) == 8
    sides, lengths = [], []
    for f in folders:
        baked, truth = load_baked(f), np.load(f / "truth.npz")
        err = _template_mm(foot_model, baked["toc"], truth["toc"])
        assert np.median(err) <= 1.0 and np.percentile(err, 95) <= 3.0, f
        assert np.median(baked["surface_dist"]) <= 0.3e-3, f       # the fit's surface distance
        sides.append(json.loads((f / "meta.json").read_text())["side"])
        lengths.append(np.ptp(read_obj(f / "mesh.obj").verts[:, 0]))
    assert set(sides) == {"left", "right"}
    assert np.ptp(lengths) > 0.015  # clearly different sizes
    tones = [np.asarray(Image.open(f / "texture.png").convert("RGB"), float).mean() for f in folders]
    assert np.ptp(tones) > 40       # clearly different skin tones
