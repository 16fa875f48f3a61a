"""COLMAP sparse models (text and binary) and Foot3D's ``colmap.json``, as :class:`Camera` lists.

COLMAP stores world-to-camera poses in the OpenCV frame (``x_cam = R @ x + t``, quaternion
``qw qx qy qz``) and puts the centre of the top-left pixel at (0.5, 0.5): exactly our
convention, so K, R and t are taken over unchanged. Distortion (SIMPLE_RADIAL, RADIAL,
OPENCV) is read as a :class:`foot.geometry.distortion.Distortion` per view, never dropped:
:class:`foot.scene.folder.Scene` undistorts the images and labels onto the pinhole camera.

Foot3D / FOCUS ``colmap.json`` (written by FOCUS's COLMAP -> PyTorch3D converter)::

    {"camera": {"width": W, "height": H, "f": f, "cx": cx, "cy": cy, "k": k},
     "images": [{"image_id": 1, "pth": "0001.png", "R": 3x3, "T": [3], "C": [3]}, ...]}

with ``R = diag(-1,-1,1) @ R_colmap`` (world-to-camera, column-vector form; FOCUS's loader
transposes it for PyTorch3D's row-vector convention), ``T = diag(-1,-1,1) @ t_colmap`` and
``C`` the camera centre; one shared SIMPLE_RADIAL camera in pixels.
"""
from __future__ import annotations

import os
import struct
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from foot.geometry.camera import Camera
from foot.geometry.distortion import Distortion
from foot.io.atomic import read_json, write_bytes_atomic, write_text_atomic

#: model name -> (COLMAP model id, parameter names)
MODELS: dict[str, tuple[int, tuple[str, ...]]] = {
    "SIMPLE_PINHOLE": (0, ("f", "cx", "cy")),
    "PINHOLE": (1, ("fx", "fy", "cx", "cy")),
    "SIMPLE_RADIAL": (2, ("f", "cx", "cy", "k")),
    "RADIAL": (3, ("f", "cx", "cy", "k1", "k2")),
    "OPENCV": (4, ("fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2")),
}
_MODEL_BY_ID = {mid: name for name, (mid, _) in MODELS.items()}
#: PyTorch3D camera axes (+X left, +Y up) from OpenCV's (+X right, +Y down).
P3D_FROM_CV = np.diag([-1.0, -1.0, 1.0])


# ---- pure conversions -------------------------------------------------------------------
def _params(model: str, params, where: str) -> dict[str, float]:
    if model not in MODELS:
        raise ValueError(f"{where}: unsupported COLMAP camera model {model!r}; supported: {sorted(MODELS)}")
    names = MODELS[model][1]
    if len(params) != len(names):
        raise ValueError(f"{where}: {model} needs {len(names)} params {names}, got {len(params)}")
    return dict(zip(names, map(float, params)))


def intrinsics_from_params(model: str, params, where: str = "") -> np.ndarray:
    """COLMAP camera model + params -> K (3, 3) in pixels (the distortion: :func:`distortion_from_params`)."""
    p = _params(model, params, where)
    fx, fy = (p["f"], p["f"]) if "f" in p else (p["fx"], p["fy"])
    return np.array([[fx, 0.0, p["cx"]], [0.0, fy, p["cy"]], [0.0, 0.0, 1.0]])


def distortion_from_params(model: str, params, where: str = "") -> Distortion:
    """COLMAP camera model + params -> its lens distortion (SIMPLE_RADIAL's ``k`` is k1)."""
    p = _params(model, params, where)
    return Distortion(k1=p.get("k", p.get("k1", 0.0)), k2=p.get("k2", 0.0), p1=p.get("p1", 0.0),
                      p2=p.get("p2", 0.0))


def params_from_camera(K: np.ndarray, dist: Distortion) -> tuple[str, list[float]]:
    """K and a distortion -> the simplest COLMAP model that stores them exactly."""
    if dist.is_identity:
        return params_from_intrinsics(K)
    if dist.p1 == dist.p2 == 0.0 and K[0, 0] == K[1, 1]:
        if dist.k2 == 0.0:
            return "SIMPLE_RADIAL", [K[0, 0], K[0, 2], K[1, 2], dist.k1]
        return "RADIAL", [K[0, 0], K[0, 2], K[1, 2], dist.k1, dist.k2]
    return "OPENCV", [K[0, 0], K[1, 1], K[0, 2], K[1, 2], dist.k1, dist.k2, dist.p1, dist.p2]


def params_from_intrinsics(K: np.ndarray) -> tuple[str, list[float]]:
    """K (3, 3) -> (model, params): SIMPLE_PINHOLE when fx == fy, else PINHOLE (no skew)."""
    if abs(K[0, 1]) > 1e-12:
        raise ValueError("COLMAP pinhole models cannot store a skewed K")
    if K[0, 0] == K[1, 1]:
        return "SIMPLE_PINHOLE", [K[0, 0], K[0, 2], K[1, 2]]
    return "PINHOLE", [K[0, 0], K[1, 1], K[0, 2], K[1, 2]]


def rotation_from_qvec(qvec) -> np.ndarray:
    """COLMAP quaternion (qw, qx, qy, qz), any norm -> rotation matrix (3, 3)."""
    q = np.asarray(qvec, dtype=np.float64)
    return Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()


def qvec_from_rotation(R: np.ndarray) -> np.ndarray:
    """Rotation (3, 3) -> COLMAP quaternion (qw, qx, qy, qz) with qw >= 0."""
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return -q if w < 0 else q


def _stem(name: str) -> str:
    return os.path.splitext(os.path.basename(name))[0]


def _camera(K, R, t, width, height, name, where) -> Camera:
    try:
        return Camera(K=K, R=R, t=t, width=width, height=height, name=name)
    except ValueError as e:
        raise ValueError(f"{where}: view {name!r}: {e}") from e


def cameras_from_model(cams: dict, images: list[dict], where: str = "") -> tuple[list[Camera], dict[str, Distortion]]:
    """Parsed COLMAP records -> cameras sorted by image name, named by the image's file stem,
    and the lens distortion of each view (by name).

    Args:
        cams: ``{camera_id: {"model", "width", "height", "params"}}``.
        images: ``[{"id", "qvec", "tvec", "camera_id", "name"}]``.
    """
    out, dists = [], {}
    for im in sorted(images, key=lambda d: d["name"]):
        if im["camera_id"] not in cams:
            raise ValueError(f"{where}: image {im['name']!r} refers to unknown camera {im['camera_id']}")
        c = cams[im["camera_id"]]
        at = f"{where} camera {im['camera_id']}"
        K = intrinsics_from_params(c["model"], c["params"], at)
        cam = _camera(K, rotation_from_qvec(im["qvec"]), im["tvec"], c["width"], c["height"], _stem(im["name"]), where)
        out.append(cam)
        dists[cam.name] = distortion_from_params(c["model"], c["params"], at)
    return out, dists


# ---- text format ------------------------------------------------------------------------
def _data_lines(path: Path) -> list[str]:
    if not path.is_file():
        raise FileNotFoundError(f"COLMAP file not found: {path}")
    return [ln.rstrip("\n") for ln in path.read_text().splitlines() if not ln.startswith("#")]


def read_cameras_text(path) -> dict:
    """``cameras.txt`` -> ``{id: {"model", "width", "height", "params"}}``."""
    path = Path(path)
    cams = {}
    for n, line in enumerate(_data_lines(path)):
        el = line.split()
        if not el:
            continue
        if len(el) < 5:
            raise ValueError(f"{path}: malformed camera line {n + 1}: {line!r}")
        cams[int(el[0])] = {"model": el[1], "width": int(el[2]), "height": int(el[3]),
                            "params": [float(v) for v in el[4:]]}
    return cams


def read_images_text(path) -> list[dict]:
    """``images.txt`` (two lines per image, the second the 2-D points) -> image records."""
    path = Path(path)
    lines = _data_lines(path)
    while lines and not lines[0].strip():
        lines.pop(0)
    images = []
    for k in range(0, len(lines), 2):
        el = lines[k].split(maxsplit=9)
        if not el:
            continue
        if len(el) != 10:
            raise ValueError(f"{path}: malformed image line {lines[k]!r} "
                             "(want IMAGE_ID QW QX QY QZ TX TY TZ CAMERA_ID NAME)")
        images.append({"id": int(el[0]), "qvec": [float(v) for v in el[1:5]],
                       "tvec": [float(v) for v in el[5:8]], "camera_id": int(el[8]), "name": el[9]})
    return images


def _model_records(cameras: list[Camera], image_names: list[str] | None, distortions: dict | None = None):
    names = image_names or [f"{c.name}.png" for c in cameras]
    if len(names) != len(cameras):
        raise ValueError(f"{len(names)} image names for {len(cameras)} cameras")
    cams, images = {}, []
    for i, (cam, name) in enumerate(zip(cameras, names), start=1):
        model, params = params_from_camera(cam.K, (distortions or {}).get(cam.name, Distortion()))
        cams[i] = {"model": model, "width": cam.width, "height": cam.height, "params": params}
        images.append({"id": i, "qvec": qvec_from_rotation(cam.R), "tvec": cam.t, "camera_id": i, "name": name})
    return cams, images


def _atomic_text(path: Path, text: str) -> None:
    write_text_atomic(path, text)


def write_model_text(folder, cameras: list[Camera], image_names: list[str] | None = None,
                     distortions: dict[str, Distortion] | None = None) -> None:
    """Write ``cameras.txt``, ``images.txt`` and an empty ``points3D.txt`` (one camera per view;
    ``distortions`` by view name make SIMPLE_RADIAL / RADIAL / OPENCV cameras)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cams, images = _model_records(cameras, image_names, distortions)
    cl = ["# CAMERA_ID, MODEL, WIDTH, HEIGHT, PARAMS[]"]
    cl += [f"{i} {c['model']} {c['width']} {c['height']} " + " ".join(repr(float(p)) for p in c["params"])
           for i, c in cams.items()]
    il = ["# IMAGE_ID, QW, QX, QY, QZ, TX, TY, TZ, CAMERA_ID, NAME", "# POINTS2D[] as (X, Y, POINT3D_ID)"]
    for im in images:
        vals = " ".join(repr(float(v)) for v in [*im["qvec"], *im["tvec"]])
        il += [f"{im['id']} {vals} {im['camera_id']} {im['name']}", ""]
    _atomic_text(folder / "cameras.txt", "\n".join(cl) + "\n")
    _atomic_text(folder / "images.txt", "\n".join(il) + "\n")
    _atomic_text(folder / "points3D.txt", "# POINT3D_ID, X, Y, Z, R, G, B, ERROR, TRACK[]\n")


# ---- binary format ----------------------------------------------------------------------
def _read(f, fmt: str, path: Path):
    size = struct.calcsize(fmt)
    data = f.read(size)
    if len(data) != size:
        raise ValueError(f"{path}: truncated COLMAP binary file")
    return struct.unpack(fmt, data)


def read_cameras_binary(path) -> dict:
    """``cameras.bin`` -> ``{id: {"model", "width", "height", "params"}}``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"COLMAP file not found: {path}")
    cams = {}
    with open(path, "rb") as f:
        (n,) = _read(f, "<Q", path)
        for _ in range(n):
            cid, mid, w, h = _read(f, "<iiQQ", path)
            if mid not in _MODEL_BY_ID:
                raise ValueError(f"{path}: camera {cid}: unsupported COLMAP model id {mid}")
            model = _MODEL_BY_ID[mid]
            params = _read(f, "<" + "d" * len(MODELS[model][1]), path)
            cams[cid] = {"model": model, "width": w, "height": h, "params": list(params)}
    return cams


def _read_name(f, path: Path) -> str:
    out = bytearray()
    while (c := f.read(1)) != b"\x00":
        if not c:
            raise ValueError(f"{path}: truncated image name")
        out += c
    return out.decode("utf-8")


def read_images_binary(path) -> list[dict]:
    """``images.bin`` -> image records (2-D points are skipped)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"COLMAP file not found: {path}")
    images = []
    with open(path, "rb") as f:
        (n,) = _read(f, "<Q", path)
        for _ in range(n):
            iid, qw, qx, qy, qz, tx, ty, tz, cid = _read(f, "<idddddddi", path)
            name = _read_name(f, path)
            (npts,) = _read(f, "<Q", path)
            f.seek(24 * npts, os.SEEK_CUR)  # (x, y: double, point3D_id: int64) each
            images.append({"id": iid, "qvec": [qw, qx, qy, qz], "tvec": [tx, ty, tz],
                           "camera_id": cid, "name": name})
    return images


def write_model_binary(folder, cameras: list[Camera], image_names: list[str] | None = None,
                       distortions: dict[str, Distortion] | None = None) -> None:
    """Write ``cameras.bin``, ``images.bin`` and an empty ``points3D.bin``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    cams, images = _model_records(cameras, image_names, distortions)
    cb = struct.pack("<Q", len(cams))
    for i, c in cams.items():
        cb += struct.pack("<iiQQ", i, MODELS[c["model"]][0], c["width"], c["height"])
        cb += struct.pack("<" + "d" * len(c["params"]), *c["params"])
    ib = struct.pack("<Q", len(images))
    for im in images:
        ib += struct.pack("<idddddddi", im["id"], *im["qvec"], *im["tvec"], im["camera_id"])
        ib += im["name"].encode("utf-8") + b"\x00" + struct.pack("<Q", 0)
    for name, data in (("cameras.bin", cb), ("images.bin", ib), ("points3D.bin", struct.pack("<Q", 0))):
        write_bytes_atomic(folder / name, data)


def read_model(folder) -> list[Camera]:
    """Cameras of a COLMAP sparse model folder (``.bin`` preferred over ``.txt``), by image name."""
    return read_model_with_distortion(folder)[0]


def read_model_with_distortion(folder) -> tuple[list[Camera], dict[str, Distortion]]:
    """Cameras of a COLMAP sparse model folder and each view's lens distortion (by name)."""
    folder = Path(folder)
    if (folder / "cameras.bin").is_file() and (folder / "images.bin").is_file():
        cams, ims = read_cameras_binary(folder / "cameras.bin"), read_images_binary(folder / "images.bin")
    elif (folder / "cameras.txt").is_file() and (folder / "images.txt").is_file():
        cams, ims = read_cameras_text(folder / "cameras.txt"), read_images_text(folder / "images.txt")
    else:
        raise FileNotFoundError(f"no COLMAP model (cameras/images .bin or .txt) in {folder}")
    return cameras_from_model(cams, ims, str(folder))


# ---- Foot3D colmap.json -----------------------------------------------------------------
def read_foot3d_json(path) -> list[Camera]:
    """Foot3D / FOCUS ``colmap.json`` (layout in the module doc) -> cameras sorted by image name."""
    return read_foot3d_with_distortion(path)[0]


def read_foot3d_with_distortion(path) -> tuple[list[Camera], dict[str, Distortion]]:
    """Foot3D ``colmap.json`` -> cameras sorted by image name and their (shared) distortion."""
    path = Path(path)
    doc = read_json(path, "Foot3D camera file")
    cam = doc.get("camera")
    if not isinstance(cam, dict) or not isinstance(doc.get("images"), list):
        raise ValueError(f"{path}: want {{'camera': {{...}}, 'images': [...]}}")
    missing = [k for k in ("width", "height", "f", "cx", "cy") if k not in cam]
    if missing:
        raise ValueError(f"{path}: camera lacks {missing}")
    params = [cam["f"], cam["cx"], cam["cy"], cam.get("k", 0.0)]
    K = intrinsics_from_params("SIMPLE_RADIAL", params, str(path))
    dist = distortion_from_params("SIMPLE_RADIAL", params, str(path))
    out = []
    for i, im in enumerate(doc["images"]):
        lack = [k for k in ("pth", "R", "T") if k not in im]
        if lack:
            raise ValueError(f"{path}: image {i} ({im.get('pth', '?')!r}) lacks {lack}")
        R = P3D_FROM_CV @ np.asarray(im["R"], dtype=np.float64)
        t = P3D_FROM_CV @ np.asarray(im["T"], dtype=np.float64)
        out.append(_camera(K, R, t, int(cam["width"]), int(cam["height"]), _stem(im["pth"]), str(path)))
    out.sort(key=lambda c: c.name)
    return out, {c.name: dist for c in out}


def foot3d_json(cameras: list[Camera], image_names: list[str] | None = None, k: float = 0.0) -> dict:
    """Cameras sharing one K (fx == fy) -> the Foot3D ``colmap.json`` document."""
    c0 = cameras[0]
    for c in cameras:
        if not np.allclose(c.K, c0.K) or (c.width, c.height) != (c0.width, c0.height):
            raise ValueError(f"Foot3D colmap.json needs one shared camera; view {c.name!r} differs")
    if c0.K[0, 0] != c0.K[1, 1]:
        raise ValueError("Foot3D colmap.json needs fx == fy")
    names = image_names or [f"{c.name}.png" for c in cameras]
    images = [{"image_id": i, "pth": n, "R": (P3D_FROM_CV @ c.R).tolist(),
               "T": (P3D_FROM_CV @ c.t).tolist(), "C": c.center.tolist()}
              for i, (c, n) in enumerate(zip(cameras, names), start=1)]
    camera = {"width": c0.width, "height": c0.height, "f": float(c0.K[0, 0]),
              "cx": float(c0.K[0, 2]), "cy": float(c0.K[1, 2]), "k": float(k)}
    return {"camera": camera, "images": images}
