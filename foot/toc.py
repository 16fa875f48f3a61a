"""Template Object Coordinates: encode template points to [0, 1]^3 and decode them back.

``toc = (p - lo) / (hi - lo)`` for a point p on the template in its rest pose (mean shape),
with (lo, hi) the template's bounding box. Decoding maps a TOC to the nearest template
surface point, returned as (face, barycentric) so the foot model can deform it.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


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
    """Exact closest points on a triangle mesh, vectorised.

    Candidate faces come from a KD-tree over face centroids; a query is provably exact because
    any face not examined has its centroid farther than (best distance + largest centroid-to-
    corner distance).
    """

    def __init__(self, verts: np.ndarray, faces: np.ndarray, k: int = 16):
        self.verts = np.asarray(verts, float)
        self.faces = np.asarray(faces, np.int64)
        tri = self.verts[self.faces]
        self.centroids = tri.mean(1)
        self.reach = np.linalg.norm(tri - self.centroids[:, None], axis=-1).max()
        self.tree = cKDTree(self.centroids)
        self.k = min(k, len(self.faces))

    def closest(self, points: np.ndarray, chunk: int = 20000):
        """(N, 3) -> (face (N,), bary (N, 3), closest point (N, 3), distance (N,))."""
        points = np.asarray(points, float)
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points must be (N, 3), got {points.shape}")
        if not np.all(np.isfinite(points)):
            raise ValueError("points contain NaN or inf")
        out = [self._closest(points[i:i + chunk]) for i in range(0, len(points), chunk)]
        if not out:
            return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        return tuple(np.concatenate(parts) for parts in zip(*out))

    def _closest(self, p: np.ndarray):
        face, bary, pts, d = (np.zeros(len(p), np.int64), np.zeros((len(p), 3)),
                              np.zeros((len(p), 3)), np.zeros(len(p)))
        todo, k = np.arange(len(p)), self.k
        # exactness: a face whose centroid lies beyond d + reach cannot be closer, so a row is
        # settled once its k-th candidate centroid is that far; the others retry with more
        while len(todo):
            unsure = []
            for rows in np.array_split(todo, max(1, len(todo) * k // 2_000_000)):  # bound memory
                dist_c, cand = self.tree.query(p[rows], k=k)
                cand, dist_c = cand.reshape(len(rows), -1), dist_c.reshape(len(rows), -1)
                f, b, c, dd = self._best_of(p[rows], cand)
                face[rows], bary[rows], pts[rows], d[rows] = f, b, c, dd
                unsure.append(rows[dist_c[:, -1] <= dd + self.reach])
            if k >= len(self.faces):
                break
            todo, k = np.concatenate(unsure), min(4 * k, len(self.faces))
        return face, bary, pts, d

    def _best_of(self, p: np.ndarray, cand: np.ndarray):
        """Closest point of each p (N, 3) over its candidate faces cand (N, k)."""
        tri = self.verts[self.faces[cand]]  # (N, k, 3, 3)
        pp = np.repeat(p, cand.shape[1], axis=0)
        pts, bary = closest_on_triangles(pp, *(tri[:, :, i].reshape(-1, 3) for i in range(3)))
        d = np.linalg.norm(pts - pp, axis=1).reshape(len(p), -1)
        best = np.argmin(d, axis=1)
        rows = np.arange(len(p))
        pick = rows * cand.shape[1] + best
        return cand[rows, best], bary[pick], pts[pick], d[rows, best]


class TocDecoder:
    """TOC -> nearest template surface point of a :class:`foot.model.FootModel`."""

    def __init__(self, model):
        self.lo, self.hi = np.asarray(model.toc_lo), np.asarray(model.toc_hi)
        self.query = SurfaceQuery(model.verts, model.faces)

    def decode(self, toc: np.ndarray):
        """(N, 3) TOC -> (face (N,), bary (N, 3), template point (N, 3) metres)."""
        toc = np.asarray(toc, float)
        if toc.ndim != 2 or toc.shape[1] != 3:
            raise ValueError(f"toc must be (N, 3), got {toc.shape}")
        face, bary, pts, _ = self.query.closest(unnormalise(toc, self.lo, self.hi))
        return face, bary, pts
