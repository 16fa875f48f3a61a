"""Wavefront OBJ with per-corner texture coordinates (scans arrive like this).

Unlike general mesh loaders this keeps the vertex order and does not split vertices at UV
seams: positions are indexed by ``faces``, texture coordinates by ``face_uv``.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from foot.io.atomic import write_text_atomic


@dataclass(frozen=True)
class ObjMesh:
    """verts (V, 3), faces (F, 3), uv (T, 2) or None, face_uv (F, 3) or None, mtl texture."""

    verts: np.ndarray
    faces: np.ndarray
    uv: np.ndarray | None = None
    face_uv: np.ndarray | None = None
    texture: str | None = None


def _parse_face(tokens: list[str], nv: int, nt: int, path, lineno: int):
    vi, ti = [], []
    for tok in tokens:
        parts = tok.split("/")
        try:
            v = int(parts[0])
            t = int(parts[1]) if len(parts) > 1 and parts[1] else None
        except ValueError:
            raise ValueError(f"{path}:{lineno}: bad face entry {tok!r}") from None
        vi.append(v - 1 if v > 0 else nv + v)
        ti.append(None if t is None else (t - 1 if t > 0 else nt + t))
    return vi, ti


def read_obj(path) -> ObjMesh:
    """Read an OBJ (polygons fan-triangulated). Errors name the file and the problem."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"OBJ file not found: {path}")
    fast = _read_triangles(path)
    return fast if fast is not None else _read_general(path)


def _read_triangles(path: Path) -> ObjMesh | None:
    """The common case, vectorised: ``v x y z`` lines and triangles ``f a b c`` or
    ``f a/t b/t c/t`` with positive indices and no material. None = not that case (the
    general reader then parses the file, with its line-numbered errors)."""
    groups: dict[str, list[str]] = {"v": [], "vt": [], "f": []}
    for line in path.read_text(errors="replace").splitlines():
        head, _, rest = line.partition(" ")
        if head in groups:
            groups[head].append(rest)
        elif head and not head.startswith("#") and head not in ("o", "g", "s", "vn"):
            return None  # mtllib, usemtl, l, ...: the general reader handles them
    try:
        verts = _numbers(groups["v"], 3, np.float64)
        uv = _numbers(groups["vt"], 2, np.float64)
        faces, face_uv = _corners(groups["f"])
    except ValueError:
        return None
    if verts is None or faces is None or (groups["vt"] and uv is None):
        return None
    if faces.min() < 0 or (face_uv is not None and face_uv.min() < 0):
        return None  # relative indices: the general reader resolves them
    _check(path, verts, faces)
    if face_uv is None or uv is None:
        return ObjMesh(verts, faces)
    if face_uv.max() >= len(uv):
        raise ValueError(f"{path}: texture coordinate index out of range")
    return ObjMesh(verts, faces, uv, face_uv)


def _corners(lines: list[str]) -> tuple[np.ndarray | None, np.ndarray | None]:
    """Triangle lines ``a b c`` or ``a/t[/n] ...`` -> (faces (F, 3), face_uv (F, 3) or None),
    0-based; (None, None) when a line is not a triangle."""
    if not lines:
        return None, None
    if "/" not in lines[0]:
        faces = _numbers(lines, 3, np.int64)
        return (None if faces is None else faces - 1), None
    parts = [c.split("/") for c in " ".join(lines).split()]
    if len(parts) != 3 * len(lines) or any(len(q) < 2 or not q[1] for q in parts):
        return None, None
    idx = np.array([q[:2] for q in parts], dtype=np.int64) - 1
    return idx[:, 0].reshape(-1, 3), idx[:, 1].reshape(-1, 3)


def _numbers(lines: list[str], per_line: int, dtype) -> np.ndarray | None:
    """Whitespace-separated numbers, exactly ``per_line`` on every line -> (len, per_line);
    None when there are no lines or a line has another count."""
    if not lines:
        return None
    values = np.array(" ".join(lines).split(), dtype=dtype)
    return values.reshape(-1, per_line) if len(values) == per_line * len(lines) else None


def _check(path: Path, verts: np.ndarray, faces: np.ndarray) -> None:
    if verts.shape[1] != 3 or not np.all(np.isfinite(verts)):
        raise ValueError(f"{path}: vertices must be 3 finite numbers")
    if faces.min() < 0 or faces.max() >= len(verts):
        raise ValueError(f"{path}: face indices out of range (have {len(verts)} vertices)")


def _read_general(path: Path) -> ObjMesh:
    verts, uvs, faces, fuvs, mtllib, texture = [], [], [], [], None, None
    with open(path, "r", errors="replace") as fh:
        for lineno, line in enumerate(fh, 1):
            tok = line.split()
            if not tok:
                continue
            try:
                if tok[0] == "v":
                    verts.append([float(x) for x in tok[1:4]])
                elif tok[0] == "vt":
                    uvs.append([float(x) for x in tok[1:3]])
            except ValueError:
                raise ValueError(f"{path}:{lineno}: bad number in {line.strip()!r}") from None
            if tok[0] == "f":
                vi, ti = _parse_face(tok[1:], len(verts), len(uvs), path, lineno)
                for k in range(1, len(vi) - 1):
                    faces.append([vi[0], vi[k], vi[k + 1]])
                    fuvs.append([ti[0], ti[k], ti[k + 1]])
            elif tok[0] == "mtllib":
                mtllib = " ".join(tok[1:])
    if not verts or not faces:
        raise ValueError(f"{path} is empty: no vertices or no faces")
    verts, faces = np.asarray(verts, np.float64), np.asarray(faces, np.int64)
    _check(path, verts, faces)
    uv, face_uv = None, None
    if uvs and all(t is not None for f in fuvs for t in f):
        uv, face_uv = np.asarray(uvs, np.float64), np.asarray(fuvs, np.int64)
        if face_uv.max() >= len(uv):
            raise ValueError(f"{path}: texture coordinate index out of range")
    if mtllib:
        texture = _texture_from_mtl(path.parent / mtllib)
    return ObjMesh(verts, faces, uv, face_uv, texture)


def _texture_from_mtl(mtl: Path) -> str | None:
    if not mtl.is_file():
        return None
    for line in mtl.read_text(errors="replace").splitlines():
        tok = line.split()
        if tok and tok[0] == "map_Kd" and len(tok) > 1:
            return str(mtl.parent / tok[-1])
    return None


def write_obj(path, mesh: ObjMesh, material: str = "skin") -> None:
    """Write an OBJ (+ ``.mtl`` naming ``mesh.texture`` when set), atomically."""
    path = Path(path)
    lines = []
    if mesh.texture:
        mtl = path.with_suffix(".mtl")
        write_text_atomic(mtl, f"newmtl {material}\nKd 1 1 1\nmap_Kd {Path(mesh.texture).name}\n")
        lines += [f"mtllib {mtl.name}", f"usemtl {material}"]
    lines += [f"v {x:.7f} {y:.7f} {z:.7f}" for x, y, z in mesh.verts]
    if mesh.uv is not None:
        lines += [f"vt {u:.6f} {v:.6f}" for u, v in mesh.uv]
        lines += [f"f {a+1}/{ta+1} {b+1}/{tb+1} {c+1}/{tc+1}"
                  for (a, b, c), (ta, tb, tc) in zip(mesh.faces, mesh.face_uv)]
    else:
        lines += [f"f {a+1} {b+1} {c+1}" for a, b, c in mesh.faces]
    write_text_atomic(path, "\n".join(lines) + "\n")
