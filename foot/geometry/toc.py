"""Template Object Coordinates: encode template points to [0, 1]^3 and decode them back.

``toc = (p - lo) / (hi - lo)`` for a point p on the template in its rest pose (mean shape),
with (lo, hi) the template's bounding box. Decoding maps a TOC to the nearest template
surface point, returned as (face, barycentric) so the foot model can deform it.
"""
from __future__ import annotations

import igl
import numpy as np

from foot.geometry.mesh import face_normals


def encode(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N, 3) template points (metres) -> (N, 3) TOC."""
    return (np.asarray(points, float) - lo) / (np.asarray(hi) - np.asarray(lo))


def unnormalise(toc: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """(N, 3) TOC -> (N, 3) template-space points (metres)."""
    return np.asarray(toc, float) * (np.asarray(hi) - np.asarray(lo)) + lo


def closest_on_triangles(p: np.ndarray, a: np.ndarray, b: np.ndarray, c: np.ndarray):
    """Closest points on triangles (a, b, c) to p, all (N, 3) (Ericson's regions, vectorised).

    Returns (points (N, 3), barycentric (N, 3)).
    """
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp, cp = p - b, p - c
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom                                    # interior
        bary = np.stack([1 - v - w, v, w], 1)
        cases = [
            ((d1 <= 0) & (d2 <= 0), lambda: np.array([1.0, 0, 0])),
            ((d3 >= 0) & (d4 <= d3), lambda: np.array([0, 1.0, 0])),
            ((d6 >= 0) & (d5 <= d6), lambda: np.array([0, 0, 1.0])),
        ]
        edge_ab = (vc <= 0) & (d1 >= 0) & (d3 <= 0)
        t_ab = d1 / (d1 - d3)
        edge_ac = (vb <= 0) & (d2 >= 0) & (d6 <= 0)
        t_ac = d2 / (d2 - d6)
        edge_bc = (va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    bary = np.where(edge_bc[:, None], np.stack([0 * t_bc, 1 - t_bc, t_bc], 1), bary)
    bary = np.where(edge_ac[:, None], np.stack([1 - t_ac, 0 * t_ac, t_ac], 1), bary)
    bary = np.where(edge_ab[:, None], np.stack([1 - t_ab, t_ab, 0 * t_ab], 1), bary)
    for mask, corner in reversed(cases):
        bary = np.where(mask[:, None], corner(), bary)
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    pts = bary[:, :1] * a + bary[:, 1:2] * b + bary[:, 2:] * c
    return pts, bary


class SurfaceQuery:
    """Exact closest points on a triangle mesh (metres in, metres out).

    Candidates come from libigl's axis-aligned bounding-box tree (built once per mesh), which
    returns the exact closest point over all triangles; the barycentric coordinates are then
    computed on the chosen triangle by :func:`closest_on_triangles`. Query cost grows with
    the log of the face count and barely with the distance to the surface.
    """

    def __init__(self, verts: np.ndarray, faces: np.ndarray):
        self.verts = np.ascontiguousarray(verts, dtype=np.float64)
        self.faces = np.ascontiguousarray(faces, dtype=np.int64)
        if len(self.faces) == 0:
            raise ValueError("cannot query a mesh without faces")
        self.tree = igl.AABB()
        self.tree.init(self.verts, self.faces)

    def closest(self, points: np.ndarray):
        """(N, 3) -> (face (N,), bary (N, 3), closest point (N, 3), distance (N,))."""
        points = np.asarray(points, float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points must be (N, 3), got {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("points contain NaN or inf")
        if len(points) == 0:
            return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        _, face, _ = self.tree.squared_distance(self.verts, self.faces, np.ascontiguousarray(points))
        face = np.asarray(face, np.int64).reshape(-1)
        tri = self.verts[self.faces[face]]
        pts, bary = closest_on_triangles(points, tri[:, 0], tri[:, 1], tri[:, 2])
        return face, bary, pts, np.linalg.norm(pts - points, axis=1)


class TocDecoder:
    """TOC -> nearest template surface point of a :class:`foot.model.numpy_model.FootModel`."""

    def __init__(self, model):
        self.lo, self.hi = np.asarray(model.toc_lo), np.asarray(model.toc_hi)
        self.query = SurfaceQuery(model.verts, model.faces)
        #: (F, 3) outward unit normals of the template's faces
        self.face_normals = face_normals(np.asarray(model.verts, float), np.asarray(model.faces))

    def decode(self, toc: np.ndarray):
        """(N, 3) TOC -> (face (N,), bary (N, 3), template point (N, 3) metres)."""
        toc = np.asarray(toc, float)
        if toc.ndim != 2 or toc.shape[1] != 3:
            raise ValueError(f"toc must be (N, 3), got {toc.shape}")
        face, bary, pts, _ = self.query.closest(unnormalise(toc, self.lo, self.hi))
        return face, bary, pts


def handedness(toc: np.ndarray, mask: np.ndarray, decoder: TocDecoder, max_pixels: int = 4000,
               rng: np.random.Generator | None = None) -> tuple[float | None, int]:
    """Which foot a TOC map shows, from the orientation of the image -> template map alone.

    FIND's template is a left foot and a right foot's points carry the TOC of their mirror
    images, so the map from a view of a left foot onto the template keeps orientation and a
    right foot's reverses it. At a foot pixel whose 4 neighbours are foot too, with T the
    template point of the TOC and n the template's outward normal there, the sign of
    ``(dT/du x dT/dv) . n`` (u along columns, v down rows) is negative for a left foot and
    positive for a right one, from any camera and roll (a mirrored image shows the other foot,
    and the sign flips with it).

    toc (H, W, 3) in [0, 1]^3; mask (H, W) bool foot pixels; decoder: the template's
    :class:`TocDecoder`. At most ``max_pixels`` pixels are decoded (a random subset, from
    ``rng``, default a fixed generator). Returns (p_left, pixels): the share of counted pixels
    voting left (None when no pixel counts) and how many were counted.
    """
    toc, mask = np.asarray(toc, float), np.asarray(mask, bool)
    if toc.ndim != 3 or toc.shape[2] != 3 or mask.shape != toc.shape[:2]:
        raise ValueError(f"toc must be (H, W, 3) and mask (H, W), got {toc.shape} and {mask.shape}")
    inner = mask.copy()
    inner[[0, -1], :] = inner[:, [0, -1]] = False
    inner[1:-1, 1:-1] &= mask[:-2, 1:-1] & mask[2:, 1:-1] & mask[1:-1, :-2] & mask[1:-1, 2:]
    rows, cols = np.nonzero(inner)
    if len(rows) > max_pixels:
        pick = (rng or np.random.default_rng(0)).choice(len(rows), max_pixels, replace=False)
        rows, cols = rows[pick], cols[pick]
    if len(rows) == 0:
        return None, 0
    span = np.asarray(decoder.hi) - np.asarray(decoder.lo)
    du = (toc[rows, cols + 1] - toc[rows, cols - 1]) * span
    dv = (toc[rows + 1, cols] - toc[rows - 1, cols]) * span
    face, _, _ = decoder.decode(toc[rows, cols])
    vote = np.einsum("ij,ij->i", np.cross(du, dv), decoder.face_normals[face])
    vote = vote[vote != 0]
    return (float(np.mean(vote < 0)) if len(vote) else None), int(len(vote))


def closest_point(verts: np.ndarray, faces: np.ndarray,
                  points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact closest surface point of each query (not the nearest vertex).

    Returns ``(closest (N, 3), distance (N,), face_idx (N,))``, metres.
    """
    face, _, closest, dist = SurfaceQuery(verts, faces).closest(np.asarray(points, np.float64))
    return closest, dist, face
