"""Screened Poisson surface reconstruction (pymeshlab) and mesh cropping.

Meshes are (verts (V, 3) float64 metres, faces (F, 3) int64) in the world frame. pymeshlab
loads with this module: no rendering process imports ``reconstruct`` (Blender's bpy must load
before pymeshlab where both are used, docs/conventions.md).
"""
from __future__ import annotations

import numpy as np
import pymeshlab


def screened_poisson(points: np.ndarray, normals: np.ndarray, depth: int = 7,
                     point_weight: float = 4.0, threads: int = 1,
                     samples_per_node: float = 4.0, full_depth: int = 3,
                     iters: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """Oriented points (N, 3), unit normals (N, 3) -> watertight triangle mesh.

    ``point_weight`` > 0 screens the solution towards the points (Kazhdan and Hoppe 2013);
    0 is the unscreened Poisson of the reference code.
    """
    if len(points) < 10:
        raise ValueError(f"Poisson needs at least 10 oriented points, got {len(points)}")
    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=np.ascontiguousarray(points, np.float64),
                               v_normals_matrix=np.ascontiguousarray(normals, np.float64)))
    ms.generate_surface_reconstruction_screened_poisson(
        depth=int(depth), pointweight=float(point_weight), threads=int(threads),
        samplespernode=float(samples_per_node), fulldepth=int(full_depth), iters=int(iters),
        preclean=False)
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), np.float64), np.asarray(m.face_matrix(), np.int64)


def remove_unreferenced(verts: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Drop vertices no face uses; faces are renumbered."""
    used = np.unique(faces)
    remap = np.full(len(verts), -1, np.int64)
    remap[used] = np.arange(len(used))
    return verts[used], remap[faces]


def crop_box(verts: np.ndarray, faces: np.ndarray, lo: np.ndarray, hi: np.ndarray):
    """Keep the faces whose three vertices lie in the box [lo, hi] (each (3,), metres)."""
    inside = np.all((verts >= lo) & (verts <= hi), axis=1)
    return remove_unreferenced(verts, faces[inside[faces].all(1)])


def onto_floor(verts: np.ndarray, floor: float = 0.0) -> np.ndarray:
    """Vertices below the floor plane Z = ``floor`` moved up onto it (the foot stands on the
    floor; Poisson's smooth surface overshoots the flat contact patch by a fraction of a
    millimetre, and cropping it there would cut a hole in the sole)."""
    out = np.array(verts, np.float64)
    out[:, 2] = np.maximum(out[:, 2], floor)
    return out


def crop_to_points(verts: np.ndarray, faces: np.ndarray, points: np.ndarray, margin: float,
                   height_range: tuple[float, float]):
    """Crop a surface to the points' bounding box grown by ``margin`` and to Z in ``height_range``."""
    lo = points.min(0) - margin
    hi = points.max(0) + margin
    lo[2] = max(lo[2], height_range[0])
    hi[2] = min(hi[2], height_range[1])
    return crop_box(verts, faces, lo, hi)
