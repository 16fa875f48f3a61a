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


def _subcentroid_bary(level: int) -> np.ndarray:
    """(4^level, 3) barycentric centroids of a triangle's ``level``-times midpoint subdivision."""
    tris = np.eye(3)[None]  # (T, 3 corners, 3 bary)
    for _ in range(level):
        a, b, c = tris[:, 0], tris[:, 1], tris[:, 2]
        ab, bc, ca = (a + b) / 2, (b + c) / 2, (c + a) / 2
        tris = np.concatenate([np.stack(t, 1) for t in ((a, ab, ca), (ab, b, bc), (ca, bc, c), (ab, bc, ca))])
    return tris.mean(1)


class SurfaceQuery:
    """Exact closest points on a triangle mesh, vectorised.

    Candidate faces come from a KD-tree over sample points of the faces: each face's centroid,
    or for a face larger than the typical one the centroids of its midpoint subdivision (every
    point of a face lies within ``reach`` of one of its samples). A query is provably exact:
    a face none of whose samples was examined is farther than (k-th sample distance - reach).
    """

    def __init__(self, verts: np.ndarray, faces: np.ndarray, k: int = 16):
        self.verts = np.asarray(verts, float)
        self.faces = np.asarray(faces, np.int64)
        tri = self.verts[self.faces]
        centroids = tri.mean(1)
        reach = np.linalg.norm(tri - centroids[:, None], axis=-1).max(1)
        target = max(float(np.median(reach)) if len(reach) else 0.0, 1e-12)
        level = np.clip(np.ceil(np.log2(np.maximum(reach, 1e-300) / target)), 0, 6).astype(int)
        samples, parent, reaches = [], [], []
        for lv in np.unique(level):
            sel = np.flatnonzero(level == lv)
            b = _subcentroid_bary(int(lv))
            samples.append(np.einsum("sk,fki->fsi", b, tri[sel]).reshape(-1, 3))
            parent.append(np.repeat(sel, len(b)))
            reaches.append(reach[sel] / 2 ** lv)
        self.samples = np.concatenate(samples) if samples else np.zeros((0, 3))
        self.parent = np.concatenate(parent) if parent else np.zeros(0, np.int64)
        self.reach = float(np.concatenate(reaches).max()) if reaches else 0.0
        self.tree = cKDTree(self.samples)
        self.k = min(k, len(self.samples))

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
        # exactness: a face whose samples all lie beyond d + reach cannot be closer, so a row is
        # settled once its k-th candidate sample is that far; the others retry with more
        while len(todo):
            unsure = []
            for rows in np.array_split(todo, max(1, len(todo) * k // 2_000_000)):  # bound memory
                dist_c, cand = self.tree.query(p[rows], k=k)
                cand, dist_c = cand.reshape(len(rows), -1), dist_c.reshape(len(rows), -1)
                f, b, c, dd = self._best_of(p[rows], self.parent[cand])
                face[rows], bary[rows], pts[rows], d[rows] = f, b, c, dd
                unsure.append(rows[dist_c[:, -1] <= dd + self.reach])
            if k >= len(self.samples):
                break
            todo, k = np.concatenate(unsure), min(4 * k, len(self.samples))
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
