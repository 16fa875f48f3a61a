"""foot.scene.colmap: COLMAP text/binary models and Foot3D colmap.json, round trips and conventions."""
import json
import struct
import warnings

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from foot.scene import colmap
from foot.geometry.camera import Camera, intrinsics


def _cameras(n=4, seed=0):
    rng = np.random.default_rng(seed)
    cams = []
    for i in range(n):
        R = Rotation.random(random_state=int(rng.integers(1 << 31))).as_matrix()
        fy = 500.0 if i % 2 == 0 else 510.0  # SIMPLE_PINHOLE and PINHOLE
        K = intrinsics(500.0, 480, 640, cx=240.5 + i, cy=319.25, fy=fy)
        cams.append(Camera(K=K, R=R, t=rng.normal(size=3), width=480, height=640, name=f"{i:04d}"))
    return cams


def _assert_same(a: list[Camera], b: list[Camera], atol=1e-12):
    assert [c.name for c in a] == [c.name for c in b]
    for x, y in zip(a, b):
        np.testing.assert_allclose(x.K, y.K, atol=atol)
        np.testing.assert_allclose(x.R, y.R, atol=atol)
        np.testing.assert_allclose(x.t, y.t, atol=atol)
        assert (x.width, x.height) == (y.width, y.height)


@pytest.mark.parametrize("writer", [colmap.write_model_text, colmap.write_model_binary])
def test_model_round_trip(tmp_path, writer):
    cams = _cameras()
    writer(tmp_path, cams)
    _assert_same(colmap.read_model(tmp_path), cams)
    ext = "txt" if writer is colmap.write_model_text else "bin"
    assert (tmp_path / f"points3D.{ext}").is_file()


def test_quaternion_convention():
    # COLMAP's qvec is (qw, qx, qy, qz): 90 deg about +z maps x -> y
    q = [np.cos(np.pi / 4), 0.0, 0.0, np.sin(np.pi / 4)]
    np.testing.assert_allclose(colmap.rotation_from_qvec(q) @ [1, 0, 0], [0, 1, 0], atol=1e-12)
    R = Rotation.random(random_state=3).as_matrix()
    qv = colmap.qvec_from_rotation(R)
    assert qv[0] >= 0
    np.testing.assert_allclose(colmap.rotation_from_qvec(qv), R, atol=1e-12)


COLMAP_DOC_CAMERAS = """# Camera list with one line of data per camera:
#   CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]
# Number of cameras: 3
1 SIMPLE_PINHOLE 3072 2304 2559.81 1536 1152
2 PINHOLE 3072 2304 2560.56 2560.56 1536 1152
3 SIMPLE_RADIAL 3072 2304 2559.69 1536 1152 -0.0218531
"""
COLMAP_DOC_IMAGES = """# Image list with two lines of data per image:
#   IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME
#   POINTS2D[] as (X, Y, POINT3D_ID)
# Number of images: 2, mean observations per image: 2
1 0.851773 0.0165051 0.503764 -0.142941 -0.737434 1.02973 3.74354 1 P1180141.JPG
2362.39 248.498 58396 1784.7 268.254 59027 1784.7 268.254 -1
2 0.851753 0.0165387 0.503793 -0.142896 -0.737418 1.02961 3.74403 3 P1180142.JPG

"""


def test_text_reader_on_colmap_doc_example(tmp_path):
    (tmp_path / "cameras.txt").write_text(COLMAP_DOC_CAMERAS)
    (tmp_path / "images.txt").write_text(COLMAP_DOC_IMAGES)
    cams, dists = colmap.read_model_with_distortion(tmp_path)
    assert [c.name for c in cams] == ["P1180141", "P1180142"]
    np.testing.assert_allclose(cams[0].K, [[2559.81, 0, 1536], [0, 2559.81, 1152], [0, 0, 1]])
    assert cams[1].K[0, 0] == 2559.69
    assert dists["P1180142"].k1 == -0.0218531 and dists["P1180141"].is_identity  # SIMPLE_RADIAL k kept
    q = np.array([0.851773, 0.0165051, 0.503764, -0.142941])
    np.testing.assert_allclose(cams[0].R, Rotation.from_quat([*q[1:], q[0]]).as_matrix(), atol=1e-12)
    np.testing.assert_allclose(cams[0].t, [-0.737434, 1.02973, 3.74354])


def test_pixel_convention_matches_colmap(tmp_path):
    """COLMAP puts the centre of the top-left pixel at (0.5, 0.5) and cx = W/2 at the image centre:
    ours too, so a point on the principal ray lands at (W/2, H/2) and pixel (0, 0)'s centre
    ray hits (0.5, 0.5)."""
    (tmp_path / "cameras.txt").write_text("1 SIMPLE_PINHOLE 4 2 10.0 2.0 1.0\n")
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 0 1 a.png\n\n")
    (cam,) = colmap.read_model(tmp_path)
    np.testing.assert_allclose(cam.project(np.array([[0, 0, 3.0]]))[0][0], [2.0, 1.0])
    np.testing.assert_allclose(cam.pixel_centers()[0], [0.5, 0.5])
    # COLMAP's SIMPLE_PINHOLE: u = f x / z + cx
    X = np.array([[-0.15, -0.05, 1.0]])
    np.testing.assert_allclose(cam.project(X)[0][0], [10 * -0.15 + 2.0, 10 * -0.05 + 1.0])
    np.testing.assert_allclose(cam.project(X)[0][0], [0.5, 0.5])


def test_pixel_convention_against_pycolmap():
    pycolmap = pytest.importorskip("pycolmap")
    cam = _cameras(1)[0]
    pc = pycolmap.Camera(model="PINHOLE", width=480, height=640,
                         params=[cam.K[0, 0], cam.K[1, 1], cam.K[0, 2], cam.K[1, 2]])
    Xc = np.array([[0.1, -0.2, 1.5], [0.0, 0.0, 2.0]])
    uv_ref = np.array(pc.img_from_cam(Xc))
    X = (Xc - cam.t) @ cam.R
    np.testing.assert_allclose(cam.project(X)[0], uv_ref[:, :2], atol=1e-9)


def test_binary_skips_points2d(tmp_path):
    cams = _cameras(2)
    colmap.write_model_binary(tmp_path, cams)
    # rewrite images.bin with 2-D points for the first image
    ims = colmap.read_images_binary(tmp_path / "images.bin")
    data = struct.pack("<Q", len(ims))
    for k, im in enumerate(ims):
        data += struct.pack("<idddddddi", im["id"], *im["qvec"], *im["tvec"], im["camera_id"])
        data += im["name"].encode() + b"\0"
        npts = 3 if k == 0 else 0
        data += struct.pack("<Q", npts) + b"".join(struct.pack("<ddq", 1.0, 2.0, -1) for _ in range(npts))
    (tmp_path / "images.bin").write_bytes(data)
    _assert_same(colmap.read_model(tmp_path), cams)
    (tmp_path / "images.bin").write_bytes(data[:-10])
    with pytest.raises(ValueError, match="truncated"):
        colmap.read_model(tmp_path)


def test_bad_models(tmp_path):
    with pytest.raises(FileNotFoundError, match="no COLMAP model"):
        colmap.read_model(tmp_path)
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 0 1 a.png\n\n")
    for line, msg in [("1 FISHEYE 4 2 10 2 1\n", "unsupported"), ("1 PINHOLE 4 2 10 2 1\n", "needs 4 params"),
                      ("1 PINHOLE 4\n", "malformed")]:
        (tmp_path / "cameras.txt").write_text(line)
        with pytest.raises(ValueError, match=msg):
            colmap.read_model(tmp_path)
    (tmp_path / "cameras.txt").write_text("2 SIMPLE_PINHOLE 4 2 10 2 1\n")
    with pytest.raises(ValueError, match="unknown camera 1"):
        colmap.read_model(tmp_path)
    (tmp_path / "images.txt").write_text("1 1 0 0 0 0 0 2\n\n")
    with pytest.raises(ValueError, match="malformed image line"):
        colmap.read_model(tmp_path)


def _focus_colmap_json(cams: list[Camera]) -> dict:
    """colmap.json built the way FOCUS's COLMAP -> PyTorch3D converter does (independent of foot.scene.colmap)."""
    flip = np.diag([-1.0, -1.0, 1.0])
    images = []
    for i, c in enumerate(cams, start=1):
        C = -c.R.T @ c.t
        R = flip @ c.R  # (I @ R_colmap.T).T, then the axis flip
        images.append({"image_id": i, "pth": f"{c.name}.jpg", "R": R.tolist(), "C": C.tolist(),
                       "T": (-R @ C).tolist()})
    k = cams[0].K
    return {"camera": {"width": 480, "height": 640, "f": k[0, 0], "cx": k[0, 2], "cy": k[1, 2], "k": 0.0},
            "images": images}


def test_foot3d_json(tmp_path):
    K = intrinsics(500.0, 480, 640, cx=241.0, cy=318.0)
    cams = [Camera(K=K, R=c.R, t=c.t, width=480, height=640, name=c.name) for c in _cameras(3)]
    (tmp_path / "colmap.json").write_text(json.dumps(_focus_colmap_json(cams)))
    got = colmap.read_foot3d_json(tmp_path / "colmap.json")
    _assert_same(got, cams, atol=1e-12)
    # PyTorch3D screen projection with the stored R, T (row vectors: X_view = X @ R^T_stored + T),
    # +X left, +Y up: u = cx - f x / z, v = cy - f y / z must equal ours
    doc = _focus_colmap_json(cams)
    X = np.array([[0.05, 0.02, 0.03], [-0.1, 0.04, 0.0]]) + cams[0].center * 0.5
    im = doc["images"][0]
    Xv = X @ np.array(im["R"]).T + np.array(im["T"])
    uv_p3d = np.stack([241.0 - 500.0 * Xv[:, 0] / Xv[:, 2], 318.0 - 500.0 * Xv[:, 1] / Xv[:, 2]], axis=1)
    np.testing.assert_allclose(got[0].project(X)[0], uv_p3d, atol=1e-9)
    # our writer produces the same document
    mine = colmap.foot3d_json(cams, [f"{c.name}.jpg" for c in cams])
    for a, b in zip(mine["images"], doc["images"]):
        np.testing.assert_allclose(a["R"], b["R"], atol=1e-12)
        np.testing.assert_allclose(a["T"], b["T"], atol=1e-12)


def test_foot3d_json_errors(tmp_path):
    p = tmp_path / "colmap.json"
    with pytest.raises(FileNotFoundError, match="colmap.json"):
        colmap.read_foot3d_json(p)
    p.write_text("{")
    with pytest.raises(ValueError, match="not valid JSON"):
        colmap.read_foot3d_json(p)
    doc = _focus_colmap_json(_cameras(1))
    del doc["camera"]["f"]
    p.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match=r"camera lacks \['f'\]"):
        colmap.read_foot3d_json(p)
    doc = _focus_colmap_json(_cameras(2))
    doc["images"][1]["R"] = np.diag([1.0, 1.0, 2.0]).tolist()
    p.write_text(json.dumps(doc))
    with pytest.raises(ValueError, match="view '0001'.*rotation"):
        colmap.read_foot3d_json(p)
    doc = _focus_colmap_json(_cameras(1))
    doc["camera"]["k"] = 0.01
    p.write_text(json.dumps(doc))
    _, dists = colmap.read_foot3d_with_distortion(p)
    assert {d.k1 for d in dists.values()} == {0.01}  # kept, not dropped
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        doc["camera"]["k"] = 0.0
        p.write_text(json.dumps(doc))
        colmap.read_foot3d_json(p)
