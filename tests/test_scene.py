"""foot.scene (scene folders, three layouts, atomic recon folders) and foot.io.mesh_io."""
import json

import numpy as np
import pytest
from PIL import Image

from foot.scene import colmap
from foot.io import mesh_io
from foot.geometry.camera import Camera, intrinsics
from foot.scene.folder import Scene, recon_writer
from foot.scene.cameras import write_cameras

W, H = 12, 16


def _cams(n=3):
    K = intrinsics(20.0, W, H)
    target = np.array([0.1, 0.0, 0.03])
    return [Camera.look_at(target + [0.4 * np.cos(a), 0.4 * np.sin(a), 0.3], target, K, W, H, name=f"{i:04d}")
            for i, a in enumerate(np.linspace(0, 2 * np.pi, n, endpoint=False))]


def _images(cams, seed=0):
    rng = np.random.default_rng(seed)
    return [rng.integers(0, 256, (c.height, c.width, 3), dtype=np.uint8) for c in cams]


def _tetra():
    v = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], dtype=np.float64)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return v, f


def _assert_same_cams(a, b):
    assert [c.name for c in a] == [c.name for c in b]
    for x, y in zip(a, b):
        for k in ("K", "R", "t"):
            np.testing.assert_allclose(getattr(x, k), getattr(y, k), atol=1e-12)


def test_write_and_read_scene(tmp_path):
    cams, imgs = _cams(), _images(_cams())
    write_cameras(tmp_path, cams, imgs)
    sc = Scene(tmp_path)
    assert sc.layout == "cameras"
    assert sc.names() == ["0000", "0001", "0002"]
    _assert_same_cams(sc.cameras(), cams)
    for name, img in zip(sc.names(), imgs):
        np.testing.assert_array_equal(sc.image(name), img)
    doc = json.loads((tmp_path / "cameras.json").read_text())
    assert doc["views"][0]["image"] == "rgb/0000.png" and doc["views"][0]["width"] == W
    assert sc.gt_mesh() is None
    with pytest.raises(KeyError, match="no view 'nope'"):
        sc.camera("nope")
    assert not [p for p in tmp_path.rglob(".*")]  # no temp files left


def test_maps_and_mesh(tmp_path):
    cams = _cams()
    write_cameras(tmp_path, cams)
    sc = Scene(tmp_path)
    toc = np.random.default_rng(1).random((H, W, 3))
    sc.write_maps("oracle", "0001", {"toc": toc, "mask": np.ones((H, W))})
    assert sc.has("oracle", "0001") and not sc.has("pred", "0001")
    np.testing.assert_allclose(sc.oracle("0001")["toc"], toc, atol=1e-6)
    sc.write_maps("pred", "0002", {"toc_std": toc})
    assert set(sc.pred("0002")) == {"toc_std"}
    with pytest.raises(FileNotFoundError, match="no pred maps for view '0000'"):
        sc.pred("0000")
    with pytest.raises(ValueError, match="camera is"):
        sc.write_maps("pred", "0000", {"mask": np.ones((H, W + 1))})
    with pytest.raises(ValueError, match="kind"):
        sc.write_maps("labels", "0000", {"mask": np.ones((H, W))})
    v, f = _tetra()
    mesh_io.save_mesh(tmp_path / "mesh.obj", v, f)
    gv, gf = sc.gt_mesh()
    np.testing.assert_allclose(gv, v)
    np.testing.assert_array_equal(gf, f)


def test_image_size_checked(tmp_path):
    cams = _cams(1)
    write_cameras(tmp_path, cams)
    (tmp_path / "rgb").mkdir()
    Image.fromarray(np.zeros((H // 2, W // 2, 3), np.uint8)).save(tmp_path / "rgb" / "0000.png")
    with pytest.raises(ValueError, match=r"0000.png: image is 6x8 but camera '0000' is 12x16"):
        Scene(tmp_path).image("0000")
    sc = Scene(tmp_path, rescale_to_images=True)
    assert sc.image("0000").shape == (H // 2, W // 2, 3)
    np.testing.assert_allclose(sc.camera("0000").K[0, 0], 10.0)
    Image.fromarray(np.zeros((H, W // 2, 3), np.uint8)).save(tmp_path / "rgb" / "0000.png")
    with pytest.raises(ValueError, match="not a uniform scaling"):
        Scene(tmp_path, rescale_to_images=True).cameras()
    (tmp_path / "rgb" / "0000.png").unlink()
    with pytest.raises(FileNotFoundError, match="image of view '0000' not found"):
        Scene(tmp_path).image("0000")
    with pytest.raises(ValueError, match="must be uint8"):
        write_cameras(tmp_path, cams, [np.zeros((H, W, 3), np.float32)])


def _bad_scene(tmp_path, mutate):
    write_cameras(tmp_path, _cams(2))
    doc = json.loads((tmp_path / "cameras.json").read_text())
    mutate(doc["views"][1])
    (tmp_path / "cameras.json").write_text(json.dumps(doc))
    return Scene(tmp_path)


@pytest.mark.parametrize("mutate, msg", [
    (lambda v: v.pop("K"), r"view 1 \('0001'\) lacks \['K'\]"),
    (lambda v: v.update(R=[[1, 0, 0], [0, 1, 0], [0, 0, 2]]), r"'0001'.*not orthonormal"),
    (lambda v: v.update(R=[[1, 0, 0], [0, 1, 0], [0, 0, -1]]), r"'0001'.*reflection"),
    (lambda v: v.update(t=[0, 0]), r"'0001'.*t must be \(3,\)"),
    (lambda v: v.update(K=[[1, 0, 0], [0, 1, 0], [0, 0, float("nan")]]), r"'0001'.*K contains NaN"),
    (lambda v: v.update(K=[[-5, 0, 6], [0, 5, 8], [0, 0, 1]]), r"'0001'.*fx, fy > 0"),
    (lambda v: v.update(width=0), r"'0001'.*positive integers"),
    (lambda v: v.update(height=16.5), r"'0001'.*positive integers"),
    (lambda v: v.update(R="eye"), r"'0001'.*numeric|'0001'.*R must be"),
    (lambda v: v.update(name="0000"), r"duplicate view names \['0000'\]"),
])
def test_bad_cameras_json(tmp_path, mutate, msg):
    sc = _bad_scene(tmp_path, mutate)
    with pytest.raises(ValueError, match=msg) as e:
        sc.cameras()
    assert "cameras.json" in str(e.value)


def test_bad_scene_folders(tmp_path):
    with pytest.raises(FileNotFoundError, match="scene folder not found"):
        Scene(tmp_path / "nope")
    with pytest.raises(FileNotFoundError, match="no cameras.json, colmap.json"):
        Scene(tmp_path)
    (tmp_path / "cameras.json").write_text('{"views": []}')
    with pytest.raises(ValueError, match="at least one view"):
        Scene(tmp_path).cameras()
    (tmp_path / "cameras.json").write_text("{oops")
    with pytest.raises(ValueError, match="cameras.json: not valid JSON"):
        Scene(tmp_path).cameras()


def test_recon_writer_atomic(tmp_path):
    write_cameras(tmp_path, _cams(1))
    sc = Scene(tmp_path)
    with sc.recon_writer("sfm") as d:
        assert d.name == ".sfm.tmp" and not sc.recon_dir("sfm").exists()
        (d / "metrics.json").write_text('{"v": 1}')
    assert json.loads((sc.recon_dir("sfm") / "metrics.json").read_text()) == {"v": 1}
    with pytest.raises(RuntimeError, match="poisson failed"):
        with recon_writer(tmp_path, "sfm") as d:
            (d / "metrics.json").write_text('{"v": 2}')
            raise RuntimeError("poisson failed")
    assert json.loads((sc.recon_dir("sfm") / "metrics.json").read_text()) == {"v": 1}  # old result kept
    assert sorted(p.name for p in (tmp_path / "recon").iterdir()) == ["sfm"]
    with pytest.raises(RuntimeError):
        with recon_writer(tmp_path, "optim") as d:
            raise RuntimeError("x")
    assert not (tmp_path / "recon" / "optim").exists()
    with sc.recon_writer("sfm") as d:  # replacing an old result
        (d / "mesh.ply").write_bytes(b"x")
    assert sorted(p.name for p in sc.recon_dir("sfm").iterdir()) == ["mesh.ply"]
    for bad in ("", "../x", ".hidden"):
        with pytest.raises(ValueError, match="method name"):
            sc.recon_dir(bad)


def test_foot3d_layout(tmp_path):
    cams, imgs = _cams(), _images(_cams(), seed=2)
    (tmp_path / "rgb").mkdir()
    for c, img in zip(cams, imgs):
        Image.fromarray(img).save(tmp_path / "rgb" / f"{c.name}.png")
    names = [f"{c.name}.png" for c in cams]
    (tmp_path / "colmap.json").write_text(json.dumps(colmap.foot3d_json(cams, names)))
    v, f = _tetra()
    mesh_io.save_mesh(tmp_path / "mesh.obj", v, f)
    sc = Scene(tmp_path)
    assert sc.layout == "foot3d"
    _assert_same_cams(sc.cameras(), cams)
    np.testing.assert_array_equal(sc.image("0001"), imgs[1])
    assert sc.gt_mesh()[1].shape == (4, 3)


def test_colmap_layout(tmp_path):
    cams, imgs = _cams(), _images(_cams(), seed=3)
    colmap.write_model_binary(tmp_path / "sparse" / "0", cams, [f"{c.name}.jpg" for c in cams])
    (tmp_path / "images").mkdir()
    for c, img in zip(cams, imgs):
        Image.fromarray(img).save(tmp_path / "images" / f"{c.name}.png")
    sc = Scene(tmp_path)
    assert sc.layout == "colmap"
    _assert_same_cams(sc.cameras(), cams)
    np.testing.assert_array_equal(sc.image("0002"), imgs[2])


# ---- foot.io.mesh_io ---------------------------------------------------------------------------
@pytest.mark.parametrize("ext", ["obj", "ply"])
def test_mesh_round_trip_keeps_order(tmp_path, ext):
    rng = np.random.default_rng(4)
    v = rng.random((30, 3))
    f = rng.permutation(np.array([rng.choice(30, 3, replace=False) for _ in range(20)]))
    n = rng.normal(size=(30, 3))
    p = mesh_io.save_mesh(tmp_path / f"m.{ext}", v, f, normals=n / np.linalg.norm(n, axis=1, keepdims=True),
                          colors=rng.random((30, 3)))
    gv, gf = mesh_io.load_mesh(p)
    assert gv.dtype == np.float64 and gf.dtype == np.int64
    np.testing.assert_allclose(gv, v, atol=1e-6 if ext == "ply" else 0)  # PLY stores float32
    np.testing.assert_array_equal(gf, f)
    assert [x.name for x in tmp_path.iterdir()] == [f"m.{ext}"]


def test_mesh_ply_is_what_trimesh_reads_with_normals_and_colours(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    rng = np.random.default_rng(6)
    v, f = rng.random((12, 3)), np.array([rng.choice(12, 3, replace=False) for _ in range(9)])
    n = rng.normal(size=(12, 3))
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    c = rng.integers(0, 256, size=(12, 4), dtype=np.uint8)
    got = trimesh.load(str(mesh_io.save_mesh(tmp_path / "m.ply", v, f, normals=n, colors=c)), process=False)
    np.testing.assert_allclose(got.vertices, v, atol=1e-6)
    np.testing.assert_array_equal(got.faces, f)
    np.testing.assert_allclose(got.vertex_normals, n, atol=1e-6)
    np.testing.assert_array_equal(got.visual.vertex_colors, c)
    bare = trimesh.load(str(mesh_io.save_mesh(tmp_path / "b.ply", v, f)), process=False)
    assert len(bare.vertices) == 12 and not bare.metadata["_ply_raw"]["vertex"]["data"].dtype.names[3:]


def test_mesh_polygons_and_errors(tmp_path):
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvt 0 0\nf 1/1 2/1 3/1 -1/1\n")
    v, f = mesh_io.load_mesh(tmp_path / "q.obj")
    np.testing.assert_array_equal(f, [[0, 1, 2], [0, 2, 3]])  # quad fanned, negative index resolved
    with pytest.raises(FileNotFoundError, match="missing.obj"):
        mesh_io.load_mesh(tmp_path / "missing.obj")
    (tmp_path / "e.obj").write_text("# nothing\n")
    with pytest.raises(ValueError, match="e.obj is empty"):
        mesh_io.load_mesh(tmp_path / "e.obj")
    (tmp_path / "b.obj").write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    with pytest.raises(ValueError, match="face indices"):
        mesh_io.load_mesh(tmp_path / "b.obj")
    (tmp_path / "g.ply").write_text("garbage")
    with pytest.raises(ValueError, match="cannot read mesh .*g.ply"):
        mesh_io.load_mesh(tmp_path / "g.ply")
    with pytest.raises(ValueError, match="unsupported mesh format"):
        mesh_io.load_mesh(tmp_path / "x.stl")
    with pytest.raises(ValueError, match="verts contain NaN"):
        mesh_io.save_mesh(tmp_path / "n.ply", np.full((3, 3), np.nan), [[0, 1, 2]])
    with pytest.raises(ValueError, match="face indices"):
        mesh_io.save_mesh(tmp_path / "n.ply", np.zeros((3, 3)), [[0, 1, 3]])
    assert not (tmp_path / "n.ply").exists()


def test_points_ply(tmp_path):
    rng = np.random.default_rng(5)
    pts, nrm = rng.random((100, 3)), rng.normal(size=(100, 3))
    p = mesh_io.save_points_ply(tmp_path / "points.ply", pts, nrm)
    gp, gn = mesh_io.load_points_ply(p)
    np.testing.assert_allclose(gp, pts, atol=1e-6)
    np.testing.assert_allclose(gn, nrm, atol=1e-6)
    gp, gn = mesh_io.load_points_ply(mesh_io.save_points_ply(tmp_path / "p2.ply", pts))
    assert gn is None and gp.shape == (100, 3)
    with pytest.raises(ValueError, match="normals must be"):
        mesh_io.save_points_ply(tmp_path / "p3.ply", pts, nrm[:5])


def test_check_scene_cli(tmp_path, capsys):
    from foot.scene.check import main

    cams = _cams(2)
    write_cameras(tmp_path, cams, _images(cams))
    Scene(tmp_path).write_maps("oracle", "0000", {"mask": np.ones((H, W))})
    assert main([f"folder={tmp_path}"]) == 0
    assert "layout cameras, 2 views, 1 oracle, 0 pred, mesh no" in capsys.readouterr().out
    (tmp_path / "rgb" / "0001.png").unlink()
    (tmp_path / "mesh.obj").write_text("")
    assert main([f"folder={tmp_path}"]) == 1
    out = capsys.readouterr().out
    assert "image of view '0001' not found" in out and "mesh.obj is empty" in out
    assert main([f"folder={tmp_path / 'nope'}"]) == 1


def test_scene_model_digest(tmp_path):
    from foot.scene.folder import scene_model_digest
    assert scene_model_digest(tmp_path) is None
    (tmp_path / "scene.json").write_text('{"foot": {"model_digest": "abc123"}}')
    assert scene_model_digest(tmp_path) == "abc123"
    (tmp_path / "scene.json").write_text('not json')
    assert scene_model_digest(tmp_path) is None


def test_obj_fast_path_reads_what_the_general_reader_reads(tmp_path):
    from foot.io.objfile import ObjMesh, _read_general, _read_triangles, read_obj, write_obj

    rng = np.random.default_rng(0)
    v = rng.random((30, 3))
    f = rng.integers(0, 30, (40, 3))
    uv, fuv = rng.random((25, 2)), rng.integers(0, 25, (40, 3))
    for name, mesh in (("plain", ObjMesh(v, f)), ("uv", ObjMesh(v, f, uv, fuv))):
        write_obj(tmp_path / f"{name}.obj", mesh)
        fast, general = _read_triangles(tmp_path / f"{name}.obj"), _read_general(tmp_path / f"{name}.obj")
        assert fast is not None
        assert np.array_equal(fast.verts, general.verts) and np.array_equal(fast.faces, general.faces)
        if name == "uv":
            assert np.array_equal(fast.face_uv, general.face_uv) and np.allclose(fast.uv, general.uv)
    # quads, relative indices and materials go to the general reader, with the same result
    (tmp_path / "q.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\nf -4 -3 -2\n")
    assert _read_triangles(tmp_path / "q.obj") is None
    assert read_obj(tmp_path / "q.obj").faces.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 2]]
    (tmp_path / "bad.obj").write_text("v 0 0 0\nv 1 0 0\nv 1 1 0\nf 1 2 9\n")
    with pytest.raises(ValueError, match="out of range"):
        read_obj(tmp_path / "bad.obj")
