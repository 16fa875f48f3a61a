"""Scene folders: calibrated views, their images, label/prediction EXRs and reconstructions.

Layouts (auto-detected, in this order):

* ``cameras``: the project's own (docs/conventions.md)::

      scene/rgb/NAME.png  scene/cameras.json  scene/mesh.obj
      scene/oracle/NAME.exr  scene/pred/NAME.exr  scene/recon/METHOD/

* ``foot3d``: Foot3D multiview: ``rgb/``, ``colmap.json`` (see :mod:`foot.colmap`), ``mesh.obj``;
* ``colmap``: a COLMAP sparse model in ``sparse/0/``, ``sparse/`` or the folder itself, with
  the images in ``rgb/`` or ``images/``.

All three give the same API: cameras in the OpenCV convention, metres and pixels.
"""
from __future__ import annotations

import io
import json
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np
from PIL import Image

from foot import colmap, mesh_io
from foot.distortion import Distortion, undistort
from foot.camera import Camera
from foot.atomic import write_bytes_atomic
from foot.exr import read_maps, write_maps
from .atomic import replace_folder

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".PNG", ".JPG", ".JPEG")
_COLMAP_DIRS = ("sparse/0", "sparse", ".")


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
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"camera file not found: {path}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON: {e}") from e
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


def _check_method(method: str) -> str:
    if not isinstance(method, str) or not method or "/" in method or method.startswith("."):
        raise ValueError(f"bad reconstruction method name {method!r}")
    return method


@contextmanager
def recon_writers(folder, methods: list[str]) -> Iterator[dict[str, Path]]:
    """Build several ``folder/recon/METHOD/`` together: yields ``{method: temporary folder}``;
    only when every one was written are they all renamed into place (a failure removes them
    all, so no run leaves some methods new beside others old)."""
    recon = Path(folder) / "recon"
    tmps = {m: recon / f".{_check_method(m)}.tmp" for m in methods}
    for p in tmps.values():
        if p.exists():
            shutil.rmtree(p)
        p.mkdir(parents=True)
    try:
        yield tmps
    except BaseException:
        for p in tmps.values():
            shutil.rmtree(p, ignore_errors=True)
        raise
    for m, tmp in tmps.items():
        replace_folder(tmp, recon / m)


@contextmanager
def recon_writer(folder, method: str) -> Iterator[Path]:
    """Build ``folder/recon/METHOD/`` atomically.

    Yields the temporary folder ``recon/.METHOD.tmp`` to write into; on success it replaces
    ``recon/METHOD`` (an old result is removed only then); on an exception it is deleted,
    so a failure never leaves a partial ``recon/METHOD``.
    """
    with recon_writers(folder, [method]) as tmps:
        yield tmps[method]


def detect_layout(folder: Path) -> str:
    """``"cameras"``, ``"foot3d"`` or ``"colmap"`` (see module doc); FileNotFoundError otherwise."""
    if not folder.is_dir():
        raise FileNotFoundError(f"scene folder not found: {folder}")
    if (folder / "cameras.json").is_file():
        return "cameras"
    if (folder / "colmap.json").is_file():
        return "foot3d"
    if _colmap_dir(folder) is not None:
        return "colmap"
    raise FileNotFoundError(f"{folder}: no cameras.json, colmap.json or COLMAP model (sparse/0, sparse/)")


def _colmap_dir(folder: Path) -> Path | None:
    for sub in _COLMAP_DIRS:
        d = folder / sub
        if any((d / f"{s}.{e}").is_file() for s in ("cameras",) for e in ("bin", "txt")):
            return d
    return None


class Scene:
    """A scene folder (any layout of the module doc).

    Args:
        folder: the scene folder.
        rescale_to_images: when an image's size differs from its camera's by one uniform
            factor (e.g. Foot3D images downsampled after calibration), scale the camera to
            the image instead of raising.
    """

    def __init__(self, folder, rescale_to_images: bool = False):
        self.folder = Path(folder)
        self.layout = detect_layout(self.folder)
        self.rescale_to_images = rescale_to_images
        self._raw: tuple[list[Camera], dict[str, str]] | None = None
        self._dist: dict[str, Distortion] = {}
        self._cams: dict[str, Camera] | None = None

    def __repr__(self) -> str:
        return f"Scene({str(self.folder)!r}, layout={self.layout!r})"

    # ---- cameras ------------------------------------------------------------------------
    def _read(self) -> tuple[list[Camera], dict[str, str]]:
        """Cameras as stored and the {name: image path} of the ``cameras`` layout."""
        if self._raw is None:
            if self.layout == "cameras":
                self._raw = read_cameras_json(self.folder / "cameras.json")
            elif self.layout == "foot3d":
                cams, self._dist = colmap.read_foot3d_with_distortion(self.folder / "colmap.json")
                self._raw = cams, {}
            else:
                cams, self._dist = colmap.read_model_with_distortion(_colmap_dir(self.folder))
                self._raw = cams, {}
        return self._raw

    def _load(self) -> dict[str, Camera]:
        if self._cams is None:
            cams = self._read()[0]
            if self.rescale_to_images:
                cams = [self._fit_to_image(c) for c in cams]
            self._cams = {c.name: c for c in cams}
        return self._cams

    def _fit_to_image(self, cam: Camera) -> Camera:
        with Image.open(self.image_path(cam.name)) as im:
            w, h = im.size
        if (w, h) == (cam.width, cam.height):
            return cam
        f = w / cam.width
        if not self._dist.get(cam.name, Distortion()).is_identity:
            raise ValueError(f"{self.folder}: view {cam.name!r}: image {w}x{h} differs from its distorted "
                             f"camera's {cam.width}x{cam.height} (rescaling a lens model is not supported)")
        if abs(h - cam.height * f) > 0.5:
            raise ValueError(f"{self.folder}: view {cam.name!r}: image {w}x{h} is not a uniform "
                             f"scaling of the camera's {cam.width}x{cam.height}")
        return cam.scaled(f)

    def cameras(self) -> list[Camera]:
        """All views (cameras.json order; COLMAP/Foot3D sorted by image name)."""
        return list(self._load().values())

    def names(self) -> list[str]:
        """View names, in :meth:`cameras` order."""
        return list(self._load())

    def camera(self, name: str) -> Camera:
        cams = self._load()
        if name not in cams:
            raise KeyError(f"{self.folder}: no view {name!r}; views: {list(cams)}")
        return cams[name]

    def distortion(self, name: str) -> Distortion:
        """The lens distortion of view ``name``'s capture (identity for pinhole cameras).
        Images and oracle maps are undistorted onto :meth:`camera` as they are read;
        predictions (made from the undistorted images) are pinhole already."""
        self.camera(name)
        return self._dist.get(name, Distortion())

    # ---- files --------------------------------------------------------------------------
    def image_path(self, name: str) -> Path:
        """The image file of view ``name`` (``image`` field, else ``rgb/``/``images/`` NAME.png|jpg)."""
        images = self._read()[1]
        if name in images:
            return self.folder / images[name]
        for sub in ("rgb", "images"):
            for ext in IMAGE_EXTS:
                p = self.folder / sub / f"{name}{ext}"
                if p.is_file():
                    return p
        return self.folder / "rgb" / f"{name}.png"

    def image(self, name: str) -> np.ndarray:
        """(H, W, 3) uint8 RGB of view ``name``; its size must equal the camera's."""
        cam, path = self.camera(name), self.image_path(name)
        if not path.is_file():
            raise FileNotFoundError(f"{self.folder}: image of view {name!r} not found: {path}")
        try:
            with Image.open(path) as im:
                rgb = np.asarray(im.convert("RGB"))
        except OSError as e:
            raise ValueError(f"{path}: cannot read image of view {name!r}: {e}") from e
        if rgb.shape[:2] != (cam.height, cam.width):
            raise ValueError(f"{path}: image is {rgb.shape[1]}x{rgb.shape[0]} but camera {name!r} is "
                             f"{cam.width}x{cam.height} (Scene(..., rescale_to_images=True) scales it)")
        return undistort(rgb, cam, self.distortion(name))

    def _maps(self, kind: str, name: str) -> dict[str, np.ndarray]:
        cam, path = self.camera(name), self.folder / kind / f"{name}.exr"
        if not path.is_file():
            raise FileNotFoundError(f"{self.folder}: no {kind} maps for view {name!r}: {path}")
        maps = read_maps(path)
        for key, arr in maps.items():
            if arr.shape[:2] != (cam.height, cam.width):
                raise ValueError(f"{path}: map {key!r} is {arr.shape[:2]}, camera {name!r} is "
                                 f"{(cam.height, cam.width)}")
        return maps

    def oracle(self, name: str) -> dict[str, np.ndarray]:
        """Ground-truth maps of view ``name`` (``oracle/NAME.exr``): toc, normal, mask, depth
        (undistorted like the image: nearest pixel, so values stay exact)."""
        cam, dist = self.camera(name), self.distortion(name)
        return {k: undistort(v, cam, dist, nearest=True) for k, v in self._maps("oracle", name).items()}

    def pred(self, name: str) -> dict[str, np.ndarray]:
        """Predicted maps (``pred/NAME.exr``): toc, toc_std, normal, normal_unc, mask."""
        return self._maps("pred", name)

    def map_names(self, kind: str) -> list[str]:
        """Views that have ``kind`` (``oracle``/``pred``) EXRs, by file stem (sorted)."""
        folder = self.folder / kind
        return sorted(p.stem for p in folder.glob("*.exr")) if folder.is_dir() else []

    def has(self, kind: str, name: str) -> bool:
        """Whether ``oracle``/``pred`` maps exist for view ``name``."""
        return (self.folder / kind / f"{name}.exr").is_file()

    def write_maps(self, kind: str, name: str, maps: dict[str, np.ndarray], float_normals: bool = False) -> Path:
        """Write ``kind/NAME.exr`` (kind: ``oracle`` or ``pred``) atomically; sizes are checked."""
        if kind not in ("oracle", "pred"):
            raise ValueError(f"kind must be 'oracle' or 'pred', got {kind!r}")
        cam = self.camera(name)
        for key, arr in maps.items():
            if np.shape(arr)[:2] != (cam.height, cam.width):
                raise ValueError(f"{kind} map {key!r} of view {name!r} is {np.shape(arr)[:2]}, "
                                 f"camera is {(cam.height, cam.width)}")
        path = self.folder / kind / f"{name}.exr"
        path.parent.mkdir(parents=True, exist_ok=True)
        write_maps(path, maps, float_normals=float_normals)
        return path

    def gt_mesh(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Ground truth ``(verts (V, 3) metres, faces (F, 3))`` from ``mesh.obj``/``mesh.ply``, or None."""
        for fname in ("mesh.obj", "mesh.ply"):
            if (self.folder / fname).is_file():
                return mesh_io.load_mesh(self.folder / fname)
        return None

    def recon_dir(self, method: str) -> Path:
        """``recon/METHOD`` (may not exist yet)."""
        return self.folder / "recon" / _check_method(method)

    def recon_writer(self, method: str):
        """Context manager building ``recon/METHOD`` atomically (see :func:`recon_writer`)."""
        return recon_writer(self.folder, method)


def scene_model_digest(folder) -> str | None:
    """The foot-model digest a synthetic scene's TOCs were made with (``scene.json``), if known."""
    path = Path(folder) / "scene.json"
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text()).get("foot", {}).get("model_digest") or None
    except (json.JSONDecodeError, AttributeError):
        return None


if __name__ == "__main__":  # python -m foot.scene folder=DIR: the check of foot.scene_check
    from foot.scene_check import main

    raise SystemExit(main())
