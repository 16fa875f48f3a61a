"""Triangle-mesh and point-cloud files (OBJ / PLY), metres, vertex order preserved.

OBJ is read and written by a small exact parser (``v``/``f`` records, vertex order kept,
polygons fanned into triangles, texture/normal indices ignored). PLY is written by a small
binary writer (float32, the layout trimesh writes) and read through trimesh with
``process=False`` (no merging or reordering of vertices). Writes are atomic (hidden
temporary name, then rename).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import trimesh

from foot.io.atomic import atomic_path, write_bytes_atomic
from foot.io.objfile import read_obj

_FORMATS = (".obj", ".ply")


def _check_suffix(path: Path) -> str:
    ext = path.suffix.lower()
    if ext not in _FORMATS:
        raise ValueError(f"{path}: unsupported mesh format {ext!r}; use one of {_FORMATS}")
    return ext


def load_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """OBJ/PLY file -> ``verts (V, 3) float64`` (file units, metres by convention), ``faces (F, 3) int64``.

    Quads and polygons are triangulated. Raises FileNotFoundError when missing and
    ValueError when the file is unreadable, has no faces, or indexes missing vertices.
    """
    path = Path(path)
    _check_suffix(path)
    if not path.is_file():
        raise FileNotFoundError(f"mesh file not found: {path}")
    if path.suffix.lower() == ".obj":
        verts, faces = _read_obj(path)
    else:
        verts, faces = _read_ply(path)
    if len(verts) == 0 or len(faces) == 0:
        raise ValueError(f"mesh {path} is empty ({len(verts)} vertices, {len(faces)} faces)")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise ValueError(f"mesh {path}: face indices outside [0, {len(verts)})")
    if not np.all(np.isfinite(verts)):
        raise ValueError(f"mesh {path}: vertices contain NaN or inf")
    return verts, faces


def _read_ply(path: Path) -> tuple[np.ndarray, np.ndarray]:
    try:
        mesh = trimesh.load(str(path), process=False, force="mesh")
    except Exception as e:  # trimesh raises many types on garbage
        raise ValueError(f"cannot read mesh {path}: {e}") from e
    verts = np.asarray(getattr(mesh, "vertices", np.zeros((0, 3))), dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(getattr(mesh, "faces", np.zeros((0, 3))), dtype=np.int64).reshape(-1, 3)
    return verts, faces


def _check_arrays(verts, faces=None, normals=None, colors=None, what: str = "mesh"):
    verts = np.asarray(verts, dtype=np.float64)
    if verts.ndim != 2 or verts.shape[1] != 3 or len(verts) == 0:
        raise ValueError(f"{what}: verts must be a non-empty (V, 3) array, got {verts.shape}")
    if not np.all(np.isfinite(verts)):
        raise ValueError(f"{what}: verts contain NaN or inf")
    if faces is not None:
        faces = np.asarray(faces, dtype=np.int64)
        if faces.ndim != 2 or faces.shape[1] != 3:
            raise ValueError(f"{what}: faces must be (F, 3), got {faces.shape}")
        if faces.size and (faces.min() < 0 or faces.max() >= len(verts)):
            raise ValueError(f"{what}: face indices outside [0, {len(verts)})")
    if normals is not None:
        normals = np.asarray(normals, dtype=np.float64)
        if normals.shape != verts.shape:
            raise ValueError(f"{what}: normals must be {verts.shape}, got {normals.shape}")
    if colors is not None:
        colors = np.asarray(colors)
        if colors.shape[0] != len(verts) or colors.ndim != 2 or colors.shape[1] not in (3, 4):
            raise ValueError(f"{what}: colors must be (V, 3|4), got {colors.shape}")
        if colors.dtype.kind == "f":
            colors = np.clip(np.round(colors * 255.0), 0, 255)
        colors = colors.astype(np.uint8)
    return verts, faces, normals, colors


def save_mesh(path, verts, faces, normals=None, colors=None) -> Path:
    """Write a triangle mesh as PLY (binary little-endian, float32 positions, the layout
    trimesh writes) or OBJ, atomically; vertex order is kept.

    Args:
        verts: (V, 3) metres. faces: (F, 3) vertex indices.
        normals: optional (V, 3) vertex normals. colors: optional (V, 3|4) uint8 or 0..1 floats.
    """
    path = Path(path)
    ext = _check_suffix(path)
    verts, faces, normals, colors = _check_arrays(verts, faces, normals, colors, str(path))
    if ext == ".obj":
        write_bytes_atomic(path, _obj_text(verts, faces, normals, colors).encode("ascii"))
        return path
    header, rec = _vertex_records(verts, normals, colors)
    tris = np.empty(len(faces), dtype=[("n", "u1"), ("v", "<i4", (3,))])
    tris["n"], tris["v"] = 3, faces
    header += [f"element face {len(faces)}", "property list uchar int vertex_indices"]
    write_bytes_atomic(path, _ply_header(header) + rec.tobytes() + tris.tobytes())
    return path


def _obj_text(verts, faces, normals, colors) -> str:
    lines = []
    for k, v in enumerate(verts):
        c = "" if colors is None else " " + " ".join(f"{x / 255.0:.6g}" for x in colors[k, :3])
        lines.append(f"v {v[0]!r} {v[1]!r} {v[2]!r}{c}")
    if normals is not None:
        lines += [f"vn {n[0]:.8g} {n[1]:.8g} {n[2]:.8g}" for n in normals]
        lines += [f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in faces + 1]
    else:
        lines += [f"f {a} {b} {c}" for a, b, c in faces + 1]
    return "\n".join(lines) + "\n"


def _read_obj(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """OBJ positions and triangles, vertex order kept (see :func:`foot.io.objfile.read_obj`)."""
    obj = read_obj(path)
    return obj.verts, obj.faces


def save_points_ply(path, points, normals=None, colors=None) -> Path:
    """Write an (N, 3) point cloud (metres) with optional (N, 3) normals / colours as binary PLY."""
    path = Path(path)
    if path.suffix.lower() != ".ply":
        raise ValueError(f"{path}: point clouds are written as .ply")
    points, _, normals, colors = _check_arrays(points, None, normals, colors, str(path))
    header, rec = _vertex_records(points, normals, colors)
    write_bytes_atomic(path, _ply_header(header) + rec.tobytes())
    return path


def _vertex_records(points: np.ndarray, normals, colors) -> tuple[list[str], np.ndarray]:
    """The PLY header lines and (N,) records of a vertex element: float32 x y z, nx ny nz
    when ``normals`` (N, 3) is given, uchar red green blue [alpha] when ``colors`` (N, 3|4)
    uint8 is."""
    header = ["ply", "format binary_little_endian 1.0", f"element vertex {len(points)}"]
    fields = [(n, "<f4") for n in "xyz"] + ([(n, "<f4") for n in ("nx", "ny", "nz")] if normals is not None else [])
    if colors is not None:
        fields += [(n, "u1") for n in ("red", "green", "blue", "alpha")[: colors.shape[1]]]
    header += [f"property {'float' if t == '<f4' else 'uchar'} {n}" for n, t in fields]
    rec = np.empty(len(points), dtype=fields)
    for k, n in enumerate("xyz"):
        rec[n] = points[:, k]
        if normals is not None:
            rec["n" + n] = normals[:, k]
    if colors is not None:
        for k, (n, _) in enumerate(fields[-colors.shape[1]:]):
            rec[n] = colors[:, k]
    return header, rec


def _ply_header(lines: list[str]) -> bytes:
    return ("\n".join(lines + ["end_header"]) + "\n").encode("ascii")


def load_points_ply(path) -> tuple[np.ndarray, np.ndarray | None]:
    """PLY point cloud -> ``points (N, 3) float64``, ``normals (N, 3) or None``."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"point cloud not found: {path}")
    try:
        pc = trimesh.load(str(path), process=False)
    except Exception as e:
        raise ValueError(f"cannot read point cloud {path}: {e}") from e
    pts = np.asarray(pc.vertices, dtype=np.float64)
    ply = pc.metadata.get("_ply_raw", {}).get("vertex", {}).get("data")
    normals = None
    if ply is not None and all(n in ply.dtype.names for n in ("nx", "ny", "nz")):
        normals = np.stack([ply["nx"], ply["ny"], ply["nz"]], axis=1).astype(np.float64).reshape(-1, 3)
    return pts, normals
