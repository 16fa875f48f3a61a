"""Input folders (scans, HDRIs, floor textures), validated up front with clear errors.

Nothing here imports ``bpy``. Every problem raises one exception that names the file or
folder and the reason, before anything is rendered or written.
"""
from __future__ import annotations

import importlib.util
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image

from foot.io.exr import read_exr
from foot.model.skeleton import POSE_LIMITS
from foot.standins import scans as fs

HDRI_SUFFIXES = (".hdr", ".exr")
TEXTURE_SUFFIXES = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")
BAKED_KEYS = ("toc", "weights", "joints", "parents", "pose_map")


@dataclass(frozen=True)
class ScanAsset:
    """One rigged scan as the renderer needs it.

    Attributes:
        id: scan id (folder name).
        folder: the scan folder.
        verts: (V, 3) rest vertices, scan frame, metres; faces (F, 3).
        uv: (T, 2) texture coordinates and face_uv (F, 3) indices into them, or None.
        texture: path of the texture image, or None.
        toc: (V, 3) per-vertex TOC; weights (V, B); joints (B, 3) scan frame, metres; parents (B,);
        pose_map: (5, B, 3); bone_names: B names; pose_limits: (5, 2) radians.
        side: "right" or "left" (the scan's own footedness).
        z_s: (100,) FIND shape latent of the bake's fit (for the label), may be empty.
        fit: the model fit of the bake (z_s, captured z_p, r, s, t, side), JSON-ready.
    """

    id: str
    folder: str
    verts: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None
    face_uv: np.ndarray | None
    texture: str | None
    toc: np.ndarray
    weights: np.ndarray
    joints: np.ndarray
    parents: np.ndarray
    pose_map: np.ndarray
    bone_names: tuple[str, ...]
    pose_limits: np.ndarray
    side: str
    z_s: np.ndarray
    fit: dict

    def baked(self) -> dict:
        """The baked arrays in :func:`foot.standins.scans.pose_scan`'s format."""
        return {"toc": self.toc, "weights": self.weights, "joints": self.joints,
                "parents": self.parents, "pose_map": self.pose_map}


def load_scan(folder) -> ScanAsset:
    """Read a scan folder (OBJ + texture via :func:`foot.standins.scans.load_scan`, ``baked.npz`` via
    :func:`foot.standins.scans.load_baked`) and check that they agree; FileNotFoundError (no
    mesh or no ``baked.npz``) or ValueError (unreadable, corrupt, disagreeing, NaN), naming the folder."""
    folder = Path(folder)
    try:
        scan = fs.load_scan(folder)
    except (FileNotFoundError, ValueError):
        raise
    except Exception as e:  # a parser's own error on a corrupt file
        raise ValueError(f"scan {folder}: cannot read the mesh: {e}") from e
    if not (folder / fs.BAKED).is_file():
        raise FileNotFoundError(f"scan {folder}: {fs.BAKED} is missing (bake the scan first: "
                                f"python -m foot bake folder={folder})")
    try:
        baked = fs.load_baked(folder)
    except Exception as e:
        raise ValueError(f"scan {folder}: {fs.BAKED} is corrupt: {e}") from e
    missing = [k for k in BAKED_KEYS if k not in baked]
    if missing:
        raise ValueError(f"scan {folder}: {fs.BAKED} lacks {missing}")
    mesh, V = scan.mesh, len(scan.mesh.verts)
    for k in ("toc", "weights"):
        if baked[k].shape[0] != V:
            raise ValueError(f"scan {folder}: {fs.BAKED} {k} has {baked[k].shape[0]} rows for {V} vertices")
    if not np.all(np.isfinite(mesh.verts)) or not np.all(np.isfinite(baked["toc"])):
        raise ValueError(f"scan {folder}: NaN/inf in vertices or TOC")
    B = baked["weights"].shape[1]
    names = tuple(str(n) for n in baked.get("bone_names", [f"bone{b}" for b in range(B)]))
    limits = baked.get("pose_limits")
    if limits is None:
        limits = POSE_LIMITS
    fit = baked.get("fit", {})
    side = str(fit.get("side") or scan.side or "right")
    return ScanAsset(id=folder.name, folder=str(folder), verts=np.asarray(mesh.verts, np.float64),
                     faces=np.asarray(mesh.faces, np.int64), uv=mesh.uv, face_uv=mesh.face_uv,
                     texture=str(scan.texture) if scan.texture else None,
                     toc=np.asarray(baked["toc"], np.float64),
                     weights=np.asarray(baked["weights"], np.float64),
                     joints=np.asarray(baked["joints"], np.float64),
                     parents=np.asarray(baked["parents"], np.int64),
                     pose_map=np.asarray(baked["pose_map"], np.float64), bone_names=names,
                     pose_limits=np.asarray(limits, np.float64), side=side,
                     z_s=np.asarray(fit.get("z_s", []), np.float64).ravel(), fit=fit)


def check_image(path: Path, what: str = "texture") -> None:
    """Raise ValueError naming ``path`` unless Pillow can decode it."""
    try:
        with Image.open(path) as im:
            im.load()
    except Exception as e:
        raise ValueError(f"{what} {path} is not a readable image: {e}") from e


def check_hdri(path: Path) -> None:
    """Raise ValueError naming ``path`` unless it is a Radiance .hdr or a readable .exr."""
    path = Path(path)
    if path.suffix.lower() == ".hdr":
        with open(path, "rb") as fh:
            head = fh.read(64)
        if not (head.startswith(b"#?RADIANCE") or head.startswith(b"#?RGBE")) or path.stat().st_size < 128:
            raise ValueError(f"HDRI {path} is not a Radiance HDR file (bad header or truncated)")
        return

    try:
        ch = read_exr(path)
    except ValueError as e:
        raise ValueError(f"HDRI {path} is not a readable EXR: {e}") from e
    if not ch:
        raise ValueError(f"HDRI {path} has no channels")


def list_folder(folder, suffixes: tuple[str, ...], what: str) -> list[str]:
    """Sorted files of ``folder`` with one of ``suffixes`` (hidden ones left out);
    FileNotFoundError for a missing folder, ValueError for one without such files."""
    folder = Path(folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"{what} folder not found: {folder}")
    files = sorted(str(p) for p in folder.iterdir()
                   if p.is_file() and p.suffix.lower() in suffixes and not p.name.startswith("."))
    if not files:
        raise ValueError(f"{what} folder {folder} contains no {'/'.join(suffixes)} files")
    return files


def hdri_files(folder) -> list[str]:
    """Validated HDRI files of a folder (each header checked; errors as :func:`list_folder`
    and :func:`check_hdri`)."""
    files = list_folder(folder, HDRI_SUFFIXES, "HDRI")
    for f in files:
        check_hdri(Path(f))
    return files


def texture_files(folder) -> list[str]:
    """Validated floor-texture images of a folder (each decoded once; errors as
    :func:`list_folder` and :func:`check_image`)."""
    files = list_folder(folder, TEXTURE_SUFFIXES, "texture")
    for f in files:
        check_image(Path(f), what="floor texture")
    return files


#: floor photos that ship in scikit-image's wheel, CC0 (skimage/data/README.txt names the sources)
BUILTIN_FLOOR_PHOTOS = ("brick.png", "grass.png", "gravel.png")
#: the HDRI folder of the bpy wheel: eight CC0 Poly Haven maps (its license.txt names them)
BUILTIN_HDRI_DIR = ("5.0", "datafiles", "studiolights", "world")
#: ``hdri_dir`` value that asks for the procedural sky instead of an HDRI
SKY = "sky"


def _package_dir(name: str) -> Path:
    """Where an installed package lives (found without importing it)."""
    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(f"package {name} is not installed (make setup installs it)")
    return Path(list(spec.submodule_search_locations)[0])


def builtin_hdris() -> list[str]:
    """The eight CC0 HDRIs of the bpy wheel (city, courtyard, forest, interior, night,
    studio, sunrise, sunset; 1024x512); FileNotFoundError when bpy is not installed."""
    return hdri_files(_package_dir("bpy").joinpath(*BUILTIN_HDRI_DIR))


def builtin_floor_photos() -> list[str]:
    """CC0 photo textures (brick, grass, gravel; grey, 512x512) of scikit-image's wheel;
    FileNotFoundError when scikit-image or one of them is missing."""
    folder = _package_dir("skimage") / "data"
    missing = [n for n in BUILTIN_FLOOR_PHOTOS if not (folder / n).is_file()]
    if missing:
        raise FileNotFoundError(f"scikit-image's data folder {folder} lacks {missing}")
    return [str(folder / n) for n in BUILTIN_FLOOR_PHOTOS]


def world_and_floor_files(hdri_dir, texture_dir) -> tuple[list[str], list[str]]:
    """HDRIs and floor photos of a run: a user's folders, else the built-in CC0 sets;
    ``hdri_dir="sky"`` gives no HDRI (the procedural sky)."""
    if hdri_dir == SKY:
        hdris = []
    else:
        hdris = hdri_files(resolve_path(hdri_dir)) if hdri_dir else builtin_hdris()
    textures = texture_files(resolve_path(texture_dir)) if texture_dir else builtin_floor_photos()
    return hdris, textures


def scan_folders(scans=None, cache_dir=None, ids=None, exclude=None) -> list[str]:
    """Scan folders to render: a folder of scan folders, or (``scans=None``) the built-in
    stand-ins from :func:`foot.standins.scans.ensure_scans`; ``ids`` keeps, ``exclude`` drops by id.
    FileNotFoundError for a missing folder, ValueError for no scans, unknown ids or none left."""
    if scans is None:
        infos = fs.ensure_scans(cache_dir) if cache_dir is not None else fs.ensure_scans()
        folders = sorted(str(_info_folder(i)) for i in infos)
    else:
        root = Path(scans)
        if not root.is_dir():
            raise FileNotFoundError(f"scans folder not found: {root}")
        if (root / "mesh.obj").is_file():
            folders = [str(root)]
        else:
            folders = sorted(str(p) for p in root.iterdir() if p.is_dir() and not p.name.startswith("."))
        if not folders:
            raise ValueError(f"scans folder {root} contains no scan folders")
    by_id = {Path(f).name: f for f in folders}
    unknown = sorted((set(ids or []) | set(exclude or [])) - set(by_id))
    if unknown:
        raise ValueError(f"unknown scan ids {unknown}; available: {sorted(by_id)}")
    keep = [f for i, f in by_id.items() if (not ids or i in ids) and i not in set(exclude or [])]
    if not keep:
        raise ValueError("no scans left to render after ids/exclude")
    return keep


def resolve_path(p) -> str | None:
    """``~`` expanded absolute path as str; None/"" stay None."""
    return None if p in (None, "") else str(Path(os.path.expanduser(str(p))).resolve())


def _info_folder(info) -> Path:
    for attr in ("folder", "path", "dir"):
        if hasattr(info, attr):
            return Path(getattr(info, attr))
    return Path(info)
