"""Shared triangle-mesh helpers: validation, normals, area sampling, closest points, cuts.

All meshes are ``verts (V, 3)`` float metres and ``faces (F, 3)`` integer vertex indices,
counter-clockwise seen from outside (so face normals point out of the solid).
"""
from __future__ import annotations

import numpy as np
from trimesh import intersections


def check_mesh(verts, faces, name: str = "mesh") -> tuple[np.ndarray, np.ndarray]:
    """Validate a triangle mesh and return ``(verts (V, 3) float64, faces (F, 3) int64)``.

    Raises ValueError naming ``name`` and the reason: wrong shape, empty, non-finite
    vertices, or face indices out of range.
    """
    v = np.asarray(verts, dtype=np.float64)
    f = np.asarray(faces)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ValueError(f"{name}: verts must have shape (V, 3), got {v.shape}")
    if f.ndim != 2 or f.shape[1] != 3:
        raise ValueError(f"{name}: faces must have shape (F, 3), got {f.shape}")
    if len(v) == 0 or len(f) == 0:
        raise ValueError(f"{name}: empty mesh ({len(v)} vertices, {len(f)} faces)")
    if not np.issubdtype(f.dtype, np.integer):
        if not np.all(np.mod(f, 1) == 0):
            raise ValueError(f"{name}: faces must hold integer vertex indices")
    f = f.astype(np.int64)
    if not np.all(np.isfinite(v)):
        bad = int(np.count_nonzero(~np.isfinite(v).all(axis=1)))
        raise ValueError(f"{name}: {bad} vertices are NaN or inf")
    if f.min() < 0 or f.max() >= len(v):
        raise ValueError(f"{name}: face indices must lie in [0, {len(v) - 1}], "
                         f"got [{f.min()}, {f.max()}]")
    return v, f


def face_cross(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) un-normalised face normals: cross(v1 - v0, v2 - v0), length = 2 * area."""
    tri = verts[faces]
    return np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])


def face_areas(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F,) triangle areas in square metres."""
    return 0.5 * np.linalg.norm(face_cross(verts, faces), axis=1)


def face_normals(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) unit face normals (zero for degenerate triangles)."""
    return _unit(face_cross(verts, faces))


def vertex_normals(verts: np.ndarray, faces: np.ndarray, weighting: str = "angle") -> np.ndarray:
    """(V, 3) unit vertex normals for smooth shading.

    ``weighting="angle"`` weights each face normal by the triangle's corner angle at the
    vertex, which is what Blender 5.0 does (checked against ``bpy`` Mesh.vertices.normal);
    ``"area"`` weights by triangle area. Vertices without faces get a zero normal.
    """
    verts = np.asarray(verts, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    fn = face_cross(verts, faces)
    if weighting == "area":
        w = np.repeat(fn[:, None, :], 3, axis=1)  # |cross| = 2 * area
    elif weighting == "angle":
        w = _unit(fn)[:, None, :] * corner_angles(verts, faces)[:, :, None]
    else:
        raise ValueError(f"weighting must be 'angle' or 'area', got {weighting!r}")
    out = np.zeros_like(verts)
    for c in range(3):
        np.add.at(out, faces[:, c], w[:, c])
    return _unit(out)


def corner_angles(verts: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """(F, 3) interior angle in radians of each triangle at each of its corners."""
    tri = verts[faces]
    out = np.empty(faces.shape, dtype=np.float64)
    for c in range(3):
        a = _unit(tri[:, (c + 1) % 3] - tri[:, c])
        b = _unit(tri[:, (c + 2) % 3] - tri[:, c])
        out[:, c] = np.arccos(np.clip(np.sum(a * b, axis=1), -1.0, 1.0))
    return out


def sample_surface(verts: np.ndarray, faces: np.ndarray, n: int,
                   rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` points uniform by area: ``(points (n, 3), face_idx (n,))``."""
    areas = face_areas(verts, faces)
    total = areas.sum()
    if not total > 0:
        raise ValueError("cannot sample a mesh of zero area")
    face_idx = rng.choice(len(faces), size=int(n), p=areas / total)
    r1, r2 = rng.random(int(n)), rng.random(int(n))
    s = np.sqrt(r1)
    bary = np.stack([1.0 - s, s * (1.0 - r2), s * r2], axis=1)
    tri = verts[faces[face_idx]]
    return np.einsum("nk,nkd->nd", bary, tri), face_idx


def cut_below(verts: np.ndarray, faces: np.ndarray, z: float) -> tuple[np.ndarray, np.ndarray]:
    """The part of the mesh with Z <= ``z``; triangles across the plane are clipped exactly.

    Returns ``(verts (V', 3), faces (F', 3))``, possibly with zero faces.
    """
    return clip_plane(verts, faces, origin=(0.0, 0.0, float(z)), normal=(0.0, 0.0, -1.0))


def clip_plane(verts: np.ndarray, faces: np.ndarray, origin, normal) -> tuple[np.ndarray, np.ndarray]:
    """The part of the mesh on the side of the plane that ``normal`` points to (distance >= 0),
    triangles across the plane clipped exactly: ``(verts (V', 3), faces (F', 3))``."""
    verts = np.asarray(verts, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    origin, normal = np.asarray(origin, np.float64), np.asarray(normal, np.float64)
    keep = faces[np.any((verts[faces] - origin) @ normal >= 0, axis=1)]
    if len(keep) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    v, f, _ = intersections.slice_faces_plane(verts, keep, plane_normal=normal,
                                              plane_origin=origin)
    return np.asarray(v, dtype=np.float64), np.asarray(f, dtype=np.int64)


def plane_segments(verts: np.ndarray, faces: np.ndarray, origin,
                   normal) -> tuple[np.ndarray, np.ndarray]:
    """Cross-section of a mesh by a plane as unordered segments, vectorised.

    Returns ``(segments (S, 2, 3), face_idx (S,))``: one segment per triangle crossing the
    plane (vertices exactly on it count as the positive side). The perimeter of the section
    is the sum of the segment lengths; no loop ordering is needed.
    """
    verts = np.asarray(verts, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    d = (verts - np.asarray(origin, np.float64)) @ np.asarray(normal, np.float64)
    side = d[faces] >= 0  # (F, 3)
    n_pos = side.sum(axis=1)
    idx = np.nonzero((n_pos == 1) | (n_pos == 2))[0]
    tri, dist, pos = verts[faces[idx]], d[faces[idx]], side[idx]
    lone = np.where(n_pos[idx] == 1, np.argmax(pos, axis=1), np.argmin(pos, axis=1))
    rows = np.arange(len(idx))
    ends = []
    for k in (1, 2):  # the two edges from the lone vertex to the others
        other = (lone + k) % 3
        a, b = tri[rows, lone], tri[rows, other]
        da, db = dist[rows, lone], dist[rows, other]
        ends.append(a + (da / (da - db))[:, None] * (b - a))
    return np.stack(ends, axis=1), idx


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.divide(v, n, out=np.zeros_like(v), where=n > 0)


def subdivide_midpoint(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """One flat 1-to-4 midpoint subdivision: the surface is unchanged, every new vertex lies on
    an edge of the input. Returns ``(verts (V + E, 3), faces (4F, 3))``; the input vertices keep
    their indices, and the orientation of every face is kept."""
    verts, faces = np.asarray(verts, np.float64), np.asarray(faces, np.int64)
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(edges, axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    mid = len(verts) + inv.reshape(3, -1).T  # (F, 3): midpoints of edges 01, 12, 20
    new_verts = np.concatenate([verts, 0.5 * (verts[uniq[:, 0]] + verts[uniq[:, 1]])])
    a, b, c = faces.T
    m01, m12, m20 = mid.T
    new_faces = np.concatenate([np.stack(f, 1) for f in
                                ((a, m01, m20), (m01, b, m12), (m20, m12, c), (m01, m12, m20))])
    return new_verts, new_faces
