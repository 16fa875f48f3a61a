"""The ``cameras`` layout's camera file: ``cameras.json`` (OpenCV K, R, t, width, height per
view; docs/conventions.md) read into and written from :class:`Camera` lists, with the views'
images beside it."""
from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np
from PIL import Image

from foot.geometry.camera import Camera
from foot.io.atomic import read_json, write_bytes_atomic


def _rotation_error(R: np.ndarray) -> str | None:
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
        return "R is not orthonormal (R @ R.T != I within 1e-6)"
    if np.linalg.det(R) < 0:
        return "R is a reflection (det < 0)"
    return None


def camera_from_record(rec: dict, where: str, index: int) -> Camera:
    """One ``cameras.json`` view record -> Camera, with errors naming ``where`` and the view."""
    if not isinstance(rec, dict):
        raise ValueError(f"{where}: view {index} is not an object")
    view = f"{where}: view {index} ({rec.get('name', '?')!r})"
    missing = [k for k in ("name", "K", "R", "t", "width", "height") if k not in rec]
    if missing:
        raise ValueError(f"{view} lacks {missing}")
    try:
        K, R, t = (np.asarray(rec[k], dtype=np.float64) for k in ("K", "R", "t"))
    except (TypeError, ValueError) as e:
        raise ValueError(f"{view}: K, R, t must be numeric arrays ({e})") from e
    for key, arr, shape in (("K", K, (3, 3)), ("R", R, (3, 3)), ("t", t, (3,))):
        if arr.shape != shape:
            raise ValueError(f"{view}: {key} must be {shape}, got {arr.shape}")
        if not np.all(np.isfinite(arr)):
            raise ValueError(f"{view}: {key} contains NaN or inf")
    if (err := _rotation_error(R)) is not None:
        raise ValueError(f"{view}: {err}")
    if K[0, 0] <= 0 or K[1, 1] <= 0 or not np.allclose(K[2], [0, 0, 1]) or K[1, 0] != 0:
        raise ValueError(f"{view}: K must be [[fx,s,cx],[0,fy,cy],[0,0,1]] with fx, fy > 0")
    w, h = rec["width"], rec["height"]
    if not all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in (w, h)):
        raise ValueError(f"{view}: width and height must be positive integers, got {w!r} x {h!r}")
    return Camera(K=K, R=R, t=t, width=w, height=h, name=str(rec["name"]))


def read_cameras_json(path) -> tuple[list[Camera], dict[str, str]]:
    """``cameras.json`` -> (cameras in file order, {name: image path relative to the folder})."""
    path = Path(path)
    doc = read_json(path, "camera file")
    views = doc.get("views") if isinstance(doc, dict) else None
    if not isinstance(views, list) or not views:
        raise ValueError(f"{path}: want {{'views': [...]}} with at least one view")
    cams = [camera_from_record(rec, str(path), i) for i, rec in enumerate(views)]
    names = [c.name for c in cams]
    if len(set(names)) != len(names):
        raise ValueError(f"{path}: duplicate view names {sorted({n for n in names if names.count(n) > 1})}")
    images = {c.name: str(rec.get("image", f"rgb/{c.name}.png")) for c, rec in zip(cams, views)}
    return cams, images


def _png_bytes(rgb: np.ndarray) -> bytes:
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    return buf.getvalue()


def write_cameras(folder, cameras: list[Camera], images: list[np.ndarray] | None = None,
                  image_paths: dict[str, str] | None = None) -> Path:
    """Write ``cameras.json`` (atomic) and, when given, the (H, W, 3) uint8 images as ``rgb/NAME.png``.

    Each image's size must match its camera. ``image_paths`` ({name: path relative to the
    folder}) records images already there (e.g. photos in ``images/``). Returns the path of
    ``cameras.json``.
    """
    folder = Path(folder)
    names = [c.name for c in cameras]
    if not cameras or any(not n for n in names) or len(set(names)) != len(names):
        raise ValueError(f"{folder}: cameras need unique, non-empty names, got {names}")
    if images is not None:
        if len(images) != len(cameras):
            raise ValueError(f"{folder}: {len(images)} images for {len(cameras)} cameras")
        for cam, rgb in zip(cameras, images):
            rgb = np.asarray(rgb)
            if rgb.dtype != np.uint8 or rgb.shape != (cam.height, cam.width, 3):
                raise ValueError(f"{folder}: image of view {cam.name!r} must be uint8 "
                                 f"{(cam.height, cam.width, 3)}, got {rgb.dtype} {rgb.shape}")
            write_bytes_atomic(folder / "rgb" / f"{cam.name}.png", _png_bytes(rgb))
    paths = image_paths or {}
    views = [{"name": c.name, "image": paths.get(c.name, f"rgb/{c.name}.png"), **c.to_dict()} for c in cameras]
    path = folder / "cameras.json"
    write_bytes_atomic(path, json.dumps({"views": views}, indent=1).encode("utf-8"))
    return path
