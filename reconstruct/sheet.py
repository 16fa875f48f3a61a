"""A plain sheet of paper (A4, US Letter) under the foot: its four corners in a photo.

The sheet is the largest bright, unsaturated region of the photo. Its convex hull (which
bridges where the foot and leg hide parts of it) is reduced to a quadrilateral, and each of
the four edges is then found to a fraction of a pixel: the grey profile across the edge is
sampled at many places along it, the point where it crosses half-way between paper and floor
is kept, and a line is fitted through those points with the ones the foot hides trimmed away.
Neighbouring lines meet at the corners.

A rectangle looks the same turned by 180 deg, so which corner is which comes from the foot:
the corner order is the one that puts the toes (high TOC x) towards the sheet's +X, the way
a person stands on the paper (its long side along the foot).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SheetConfig:
    """Tunables of :func:`detect_sheet` (pixels of the photo unless stated)."""

    min_area: float = 0.02
    """Smallest sheet, as a fraction of the photo's area."""
    profile_px: float = 6.0
    """Half-length of the grey profile sampled across an edge."""
    samples: int = 80
    """Profiles per edge (spread over its middle 80 %)."""
    min_contrast: float = 0.15
    """Paper minus floor grey (0..1) a profile needs to count."""
    trim_px: float = 0.75
    """Edge points farther than this from the fitted line are dropped, and the line refitted."""


def whiteness(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W) float in [0, 1]: bright and unsaturated is high (paper)."""
    x = np.asarray(rgb, np.float32) / 255.0
    return np.clip(x.mean(-1) - (x.max(-1) - x.min(-1)), 0.0, 1.0)


def rough_quad(white: np.ndarray, cfg: SheetConfig) -> np.ndarray | None:
    """(4, 2) corners (project pixel convention, centres at +0.5) of the largest bright
    region's convex hull reduced to four vertices, or None when there is no such region."""
    import cv2  # noqa: PLC0415

    u8 = np.clip(white * 255, 0, 255).astype(np.uint8)
    _, binary = cv2.threshold(u8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=8)
    if n < 2:
        return None
    k = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    if stats[k, cv2.CC_STAT_AREA] < cfg.min_area * white.size:
        return None
    contours, _ = cv2.findContours((labels == k).astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    hull = cv2.convexHull(max(contours, key=len))
    perimeter = cv2.arcLength(hull, True)
    for eps in np.linspace(0.005, 0.1, 40):
        quad = cv2.approxPolyDP(hull, eps * perimeter, True)
        if len(quad) == 4:
            return quad.reshape(4, 2).astype(np.float64) + 0.5
        if len(quad) < 4:
            return None
    return None


def _sample(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear grey values of ``img`` (H, W) at project pixel coordinates ``uv`` (..., 2)."""
    from scipy.ndimage import map_coordinates  # noqa: PLC0415

    flat = uv.reshape(-1, 2) - 0.5
    out = map_coordinates(img, [flat[:, 1], flat[:, 0]], order=1, mode="nearest")
    return out.reshape(uv.shape[:-1])


def edge_line(img: np.ndarray, a: np.ndarray, b: np.ndarray, outward: np.ndarray, paper: float,
              cfg: SheetConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """Sub-pixel line (point, unit direction) of the paper's edge near the segment a -> b.

    ``img``: :func:`whiteness`; ``outward``: unit normal pointing off the paper; ``paper``:
    the paper's whiteness. Profiles whose inner side is not paper (the foot, a shadow) are
    skipped. None when too little of the edge is seen.
    """
    s = np.linspace(0.1, 0.9, cfg.samples)
    base = a + s[:, None] * (b - a)
    offs = np.linspace(-cfg.profile_px, cfg.profile_px, int(8 * cfg.profile_px) + 1)
    prof = _sample(img, base[:, None, :] + offs[None, :, None] * outward)  # (S, O)
    inner = np.median(prof[:, offs < -cfg.profile_px / 2], axis=1)
    outer = np.median(prof[:, offs > cfg.profile_px / 2], axis=1)
    good = (inner - outer > cfg.min_contrast) & (np.abs(inner - paper) < 0.25 * (paper - outer))
    level = (inner + outer) / 2
    pts = []
    for k in np.flatnonzero(good):
        below = np.flatnonzero(prof[k] < level[k])
        j = below[0] if len(below) else 0
        if j == 0:
            continue
        p0, p1 = prof[k, j - 1], prof[k, j]
        frac = (p0 - level[k]) / (p0 - p1)
        pts.append(base[k] + (offs[j - 1] + frac * (offs[j] - offs[j - 1])) * outward)
    if len(pts) < 8:
        return None
    pts = np.array(pts)
    pts = pts[np.abs((pts - a) @ outward) < 2.0]  # near the hull's edge first
    for _ in range(3):
        if len(pts) < 8:
            return None
        centre = pts.mean(0)
        direction = np.linalg.svd(pts - centre)[2][0]
        normal = np.array([-direction[1], direction[0]])
        pts = pts[np.abs((pts - centre) @ normal) < cfg.trim_px]
    if len(pts) < 8:
        return None
    centre = pts.mean(0)
    return centre, np.linalg.svd(pts - centre)[2][0]


def _meet(l1, l2) -> np.ndarray:
    (p, d), (q, e) = l1, l2
    A = np.stack([d, -e], 1)
    s = np.linalg.solve(A, q - p)
    return p + s[0] * d


def detect_sheet(rgb: np.ndarray, cfg: SheetConfig = SheetConfig()) -> np.ndarray | None:
    """(4, 2) sub-pixel corners of the sheet in an (H, W, 3) uint8 photo, or None when no
    four-sided bright region is found. Their order is the one the sheet's corners (-X, -Y),
    (+X, -Y), (+X, +Y), (-X, +Y) take in a photo from above, up to a cyclic shift
    (:func:`order_by_foot` picks it)."""
    white = whiteness(rgb)
    quad = rough_quad(white, cfg)
    if quad is None:
        return None
    if _signed_area(quad) < 0:
        quad = quad[::-1]
    paper = _paper_level(white, quad)
    for _ in range(2):
        lines = []
        for i in range(4):
            a, b = quad[i], quad[(i + 1) % 4]
            d = (b - a) / np.linalg.norm(b - a)
            line = edge_line(white, a, b, np.array([-d[1], d[0]]), paper, cfg)  # off the paper
            if line is None:
                return None
            lines.append(line)
        try:
            quad = np.array([_meet(lines[i - 1], lines[i]) for i in range(4)])
        except np.linalg.LinAlgError:
            return None
    return quad


def _paper_level(white: np.ndarray, quad: np.ndarray) -> float:
    """The paper's whiteness: the upper quartile inside the rough quadrilateral (the foot on
    it is darker)."""
    import cv2  # noqa: PLC0415

    inside = np.zeros(white.shape, np.uint8)
    cv2.fillConvexPoly(inside, np.round(quad - 0.5).astype(np.int32), 1)
    return float(np.percentile(white[inside > 0], 75))


def _signed_area(q: np.ndarray) -> float:
    """Shoelace area of a polygon in pixel coordinates; positive for the sheet's corners in
    the order (-X, -Y), (+X, -Y), (+X, +Y), (-X, +Y) seen from above (tested)."""
    x, y = q[:, 0], q[:, 1]
    return float(0.5 * np.sum(x * np.roll(y, 1) - np.roll(x, 1) * y))


def order_by_foot(corners: np.ndarray, size_m: tuple[float, float], heel_uv: np.ndarray,
                  toe_uv: np.ndarray) -> np.ndarray:
    """``corners`` (4, 2) cyclically shifted so they are the sheet's (-X, -Y), (+X, -Y),
    (+X, +Y), (-X, +Y) corners: the shift whose homography maps the heel -> toe direction
    (image points) closest to the sheet's +X."""
    import cv2  # noqa: PLC0415

    L, W = size_m
    plane = np.array([[-L / 2, -W / 2], [L / 2, -W / 2], [L / 2, W / 2], [-L / 2, W / 2]])
    best, best_score = corners, -np.inf
    for shift in range(4):
        c = np.roll(corners, -shift, axis=0)
        H = cv2.getPerspectiveTransform(c.astype(np.float32), plane.astype(np.float32))
        ends = cv2.perspectiveTransform(np.array([[heel_uv, toe_uv]], np.float32), H)[0]
        d = ends[1] - ends[0]
        score = d[0] / (np.linalg.norm(d) + 1e-12)
        if score > best_score:
            best, best_score = c, score
    return best
