"""The procedural template foot: an implicit surface of smoothly joined primitives.

The template is a right foot plus the lower leg, in metres: heel near x = 0, toes towards +x,
the big toe on the medial side (+y), the sole flat on z = 0, the leg cut at ``leg_top``.
It is built deterministically: signed distances on a regular grid, marching cubes, then a
quadric decimation to a target face count. The result is watertight and manifold.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from skimage.measure import marching_cubes

#: toe name, MTP joint (x, y, z), tip (x, y, z), radius; right foot, metres
TOES: tuple[tuple[str, tuple[float, float, float], tuple[float, float, float], float], ...] = (
    ("hallux", (0.200, 0.030, 0.025), (0.251, 0.040, 0.0160), 0.0125),
    ("toe2", (0.196, 0.006, 0.021), (0.239, 0.0095, 0.0110), 0.0085),
    ("toe3", (0.188, -0.011, 0.019), (0.229, -0.0140, 0.0100), 0.0080),
    ("toe4", (0.178, -0.026, 0.017), (0.216, -0.0345, 0.0093), 0.0075),
    ("toe5", (0.166, -0.038, 0.015), (0.199, -0.0520, 0.0086), 0.0070),
)

ANKLE = (0.062, 0.0, 0.078)  #: ankle joint centre (pitch/yaw/roll pivot)


@dataclass(frozen=True)
class TemplateConfig:
    """How the template mesh is made."""

    voxel: float = 0.00125
    """Marching-cubes voxel size in metres (small enough to open the 3 mm toe gaps)."""
    faces: int = 24000
    """Face count after decimation (about faces / 2 vertices)."""
    leg_top: float = 0.15
    """Height in metres where the lower leg is cut flat."""
    blend: float = 0.012
    """Smooth-union radius (metres) between the foot body parts."""
    toe_blend: float = 0.0035
    """Smooth-union radius (metres) between each toe and the forefoot (keeps toe gaps open)."""
    margin: float = 0.01
    """Grid margin around the shape, metres."""
    bounds: tuple = field(default=((-0.02, 0.28), (-0.075, 0.07), (-0.005, 0.16)))
    """Axis-aligned sampling box (x, y, z) in metres before the margin."""


def _ellipsoid(p: np.ndarray, c, r) -> np.ndarray:
    """Approximate signed distance (metres) to an axis-aligned ellipsoid; p (..., 3)."""
    q = (p - np.asarray(c)) / np.asarray(r)
    k = np.linalg.norm(q, axis=-1)
    return (k - 1.0) * np.min(r)


def _capsule(p: np.ndarray, a, b, radius: float) -> np.ndarray:
    """Signed distance to a capsule from a to b; p (..., 3)."""
    a, b = np.asarray(a), np.asarray(b)
    ab = b - a
    h = np.clip(((p - a) @ ab) / (ab @ ab), 0.0, 1.0)
    return np.linalg.norm(p - (a + h[..., None] * ab), axis=-1) - radius


def _smin(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    """Polynomial smooth minimum (smooth union of two SDFs)."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b * (1 - h) + a * h - k * h * (1 - h)


def _smax(a: np.ndarray, b: np.ndarray, k: float) -> np.ndarray:
    return -_smin(-a, -b, k)


def foot_sdf(p: np.ndarray, cfg: TemplateConfig) -> np.ndarray:
    """Signed distance (metres, negative inside) of the template foot at points p (..., 3)."""
    body = _ellipsoid(p, (0.050, 0.000, 0.036), (0.052, 0.032, 0.040))   # heel
    mid = _ellipsoid(p, (0.115, 0.000, 0.036), (0.080, 0.042, 0.036))    # midfoot
    body = _smin(body, mid, cfg.blend)
    ball = _ellipsoid(p, (0.170, -0.004, 0.026), (0.034, 0.050, 0.027))
    body = _smin(body, ball, cfg.blend)
    leg = _capsule(p, (0.058, 0.0, 0.06), (0.052, 0.0, 0.30), 0.034)
    body = _smin(body, leg, 1.6 * cfg.blend)
    arch = _ellipsoid(p, (0.112, 0.043, -0.002), (0.050, 0.026, 0.013))   # medial arch cavity
    body = _smax(body, -arch, 0.006)
    for _, mtp, tip, radius in TOES:
        start = np.asarray(mtp) - 0.8 * (np.asarray(tip) - np.asarray(mtp))
        body = _smin(body, _capsule(p, start, tip, radius), cfg.toe_blend)
    body = np.maximum(body, -p[..., 2])                 # flat sole on z = 0
    return np.maximum(body, p[..., 2] - cfg.leg_top)    # flat cut of the leg


def build_template(cfg: TemplateConfig = TemplateConfig()) -> tuple[np.ndarray, np.ndarray]:
    """Mesh the template: (verts (V, 3) float64 metres, faces (F, 3) int64), watertight."""
    axes = [np.arange(lo - cfg.margin, hi + cfg.margin, cfg.voxel) for lo, hi in cfg.bounds]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    sdf = foot_sdf(grid, cfg)
    verts, faces, _, _ = marching_cubes(sdf, level=0.0, spacing=(cfg.voxel,) * 3)
    verts = verts + np.array([ax[0] for ax in axes])
    faces = np.ascontiguousarray(faces)
    verts, faces = decimate(verts, faces, cfg.faces)
    verts[:, 2] -= verts[:, 2].min()
    return verts, faces


def decimate(verts: np.ndarray, faces: np.ndarray, n_faces: int) -> tuple[np.ndarray, np.ndarray]:
    """Quadric edge-collapse decimation to ``n_faces`` that preserves topology and boundary."""
    import pymeshlab  # noqa: PLC0415  (after bpy in a rendering process: both bundle Embree; heavy)

    ms = pymeshlab.MeshSet()
    ms.add_mesh(pymeshlab.Mesh(vertex_matrix=verts, face_matrix=faces.astype(np.int32)))
    ms.meshing_merge_close_vertices()
    ms.meshing_decimation_quadric_edge_collapse(
        targetfacenum=int(n_faces), preservetopology=True, preservenormal=True,
        qualitythr=0.5, optimalplacement=True, planarquadric=True)
    ms.meshing_remove_unreferenced_vertices()
    m = ms.current_mesh()
    return np.asarray(m.vertex_matrix(), dtype=np.float64), np.asarray(m.face_matrix(), dtype=np.int64)
