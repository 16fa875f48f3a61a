"""Sections of a foot mesh in its floor frame, the pieces ``reconstruct.measure`` measures from.

:class:`FootFrame` is the horizontal frame on the floor (``u`` from the heel's back along the
foot's axis, ``w`` to its left, metres); the functions take a mesh ``v`` (V, 3) world metres,
``f`` (F, 3) and a frame, and return extremes of a band along the axis, the girth of a
section, tops and undersides at a fraction of the length. ``skirt``: the lowest metres that
set no extreme (a closed sole's flare).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from foot.geometry.mesh import clip_plane, plane_segments


@dataclass(frozen=True)
class FootFrame:
    """Horizontal frame on the floor: ``u`` along the axis from the heel, ``w`` to its left."""

    origin: np.ndarray  # (2,) floor point of the heel's back, metres
    axis: np.ndarray    # (2,) unit, heel to toes
    length: float       # metres

    @property
    def left(self) -> np.ndarray:
        return np.array([-self.axis[1], self.axis[0]])

    def uw(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) world points -> (u (N,), w (N,)) metres."""
        d = points[:, :2] - self.origin
        return d @ self.axis, d @ self.left

    def plane_at(self, frac: float) -> tuple[np.ndarray, np.ndarray]:
        """(origin (3,), normal (3,)) of the vertical plane at ``frac`` of the length."""
        o = self.origin + frac * self.length * self.axis
        return np.array([o[0], o[1], 0.0]), np.array([self.axis[0], self.axis[1], 0.0])


def band_extremes(v, f, frame: FootFrame, band: tuple[float, float], skirt: float = 0.0) -> dict:
    """Width across the axis (metres) of the part of the mesh in ``band`` (fractions of the
    length) higher than ``skirt`` above the lowest point, exact (triangles clipped at the
    band's planes): ``{"width", "max", "min"}`` with the (3,) points of largest and smallest w."""
    bv = _band_vertices(*_above_skirt_mesh(v, f, skirt), frame, *(frame.length * np.asarray(band)))
    _, w = frame.uw(bv)
    return {"width": float(np.ptp(w)), "max": bv[np.argmax(w)], "min": bv[np.argmin(w)]}


def section_girth(v, f, frame: FootFrame, p_med: np.ndarray, p_lat: np.ndarray,
                  skirt: float = 0.0) -> float:
    """Girth (metres) at the ball: the perimeter of the convex hull of the section by the
    vertical plane through both ball points, as a tape measure spans it (holes and dents are
    bridged). Section points within ``skirt`` of the lowest point are pulled in across to the
    span of the points above it (a flared sole does not widen the tape's loop)."""
    d = (p_med - p_lat)[:2]
    normal = frame.axis if np.linalg.norm(d) < 1e-9 else np.array([d[1], -d[0]]) / np.linalg.norm(d)
    seg, _ = plane_segments(v, f, p_med, np.array([normal[0], normal[1], 0.0]))
    u_mid, _ = frame.uw(seg.mean(axis=1))
    pts = seg[u_mid > 0.4 * frame.length].reshape(-1, 3)  # the forefoot loop, never the heel or leg
    across = pts[:, :2] @ np.array([-normal[1], normal[0]])
    high = pts[:, 2] > v[:, 2].min() + skirt
    if high.sum() >= 3:
        across = np.clip(across, across[high].min(), across[high].max())
    return float(ConvexHull(np.stack([across, pts[:, 2]], axis=1)).area)  # 2-D: the perimeter


def instep_top(v, f, frame: FootFrame, frac: float, window: float) -> np.ndarray:
    """(3,) instep point: the section top of median height among 5 sections over ``frac`` +-
    ``window`` (fractions of the length); sections without surface (holes) are skipped."""
    tops = []
    for x in np.linspace(frac - window, frac + window, 5):
        try:
            tops.append(top_at(v, f, frame, float(x)))
        except ValueError:
            continue
    if not tops:
        raise ValueError(f"measure: no surface at {100 * frac:.0f} % of the foot length")
    tops = np.array(tops)
    return tops[np.argsort(tops[:, 2])[(len(tops) - 1) // 2]]


def top_at(v, f, frame: FootFrame, frac: float) -> np.ndarray:
    """(3,) highest surface point of the section at ``frac`` of the length."""
    pts = _section_points(v, f, frame, frac)
    return pts[np.argmax(pts[:, 2])]


def underside_at(v, f, frame: FootFrame, frac: float, inset: float, medial: float) -> np.ndarray:
    """(3,) lowest surface point on the vertical line ``inset`` of the width in from the
    medial edge of the section at ``frac`` of the length."""
    seg = _section_points(v, f, frame, frac).reshape(-1, 2, 3)
    _, w = frame.uw(seg.reshape(-1, 3))
    w = w.reshape(-1, 2)
    edge = w.max() if medial > 0 else w.min()
    wq = edge - medial * inset * np.ptp(w)
    cross = (w[:, 0] - wq) * (w[:, 1] - wq) <= 0
    w0, w1, s = w[cross, 0], w[cross, 1], seg[cross]
    lam = np.divide(wq - w0, w1 - w0, out=np.zeros_like(w0), where=np.abs(w1 - w0) > 1e-15)
    pts = s[:, 0] + lam[:, None] * (s[:, 1] - s[:, 0])
    if len(pts) == 0:
        raise ValueError(f"measure: no underside at {100 * frac:.0f} % of the foot length")
    return pts[np.argmin(pts[:, 2])]


def _section_points(v, f, frame: FootFrame, frac: float) -> np.ndarray:
    o, n = frame.plane_at(frac)
    seg, _ = plane_segments(v, f, o, n)
    if len(seg) == 0:
        raise ValueError(f"measure: no surface at {100 * frac:.0f} % of the foot length")
    return seg.reshape(-1, 3)


def _band_vertices(v, f, frame: FootFrame, u0: float, u1: float) -> np.ndarray:
    a3 = np.array([frame.axis[0], frame.axis[1], 0.0])
    o3 = np.array([frame.origin[0], frame.origin[1], 0.0])
    bv, bf = clip_plane(v, f, o3 + u0 * a3, a3)
    bv, bf = clip_plane(bv, bf, o3 + u1 * a3, -a3)
    if len(bf) == 0:
        raise ValueError(f"measure: no surface between {u0:.3f} and {u1:.3f} m along the foot")
    return bv[np.unique(bf)]


def _above_skirt_mesh(v, f, skirt: float) -> tuple[np.ndarray, np.ndarray]:
    """The mesh higher than ``skirt`` (metres) above its lowest point (clipped exactly)."""
    if skirt <= 0:
        return v, f
    return clip_plane(v, f, np.array([0.0, 0.0, v[:, 2].min() + skirt]), np.array([0.0, 0.0, 1.0]))


def above_skirt(v, f, skirt: float) -> np.ndarray:
    """(N, 3) vertices of :func:`_above_skirt_mesh` (all of ``v`` when nothing is that high)."""
    av, af = _above_skirt_mesh(v, f, skirt)
    return av[np.unique(af)] if len(af) else v


def band_width(v, f, frame: FootFrame, u0: float, u1: float) -> float:
    return float(np.ptp(frame.uw(_band_vertices(v, f, frame, u0, u1))[1]))
