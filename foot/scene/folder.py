"""Scene folders: calibrated views, their images, label/prediction EXRs and reconstructions.

Layouts (auto-detected, in this order):

* ``cameras``: the project's own (docs/conventions.md)::

      scene/rgb/NAME.png  scene/cameras.json  scene/mesh.obj
      scene/oracle/NAME.exr  scene/pred/NAME.exr  scene/recon/METHOD/

* ``foot3d``: Foot3D multiview: ``rgb/``, ``colmap.json`` (see :mod:`foot.scene.colmap`), ``mesh.obj``;
* ``colmap``: a COLMAP sparse model in ``sparse/0/``, ``sparse/`` or the folder itself, with
  the images in ``rgb/`` or ``images/``.

All three give the same API: cameras in the OpenCV convention, metres and pixels.
"""
from __future__ import annotations

import json
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator

import numpy as np
from PIL import Image

from foot.geometry.camera import Camera
from foot.geometry.distortion import Distortion, undistort
from foot.io import mesh_io
from foot.io.atomic import replace_folder
from foot.io.exr import read_maps, write_maps
from foot.scene import colmap
from foot.scene.cameras import read_cameras_json

IMAGE_EXTS = (".png", ".jpg", ".jpeg", ".PNG", ".JPG", ".JPEG")
_COLMAP_DIRS = ("sparse/0", "sparse", ".")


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

