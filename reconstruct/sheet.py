"""A plain sheet of paper (A4, US Letter) under the foot: its four corners in a photo.

The paper is what is bright, unsaturated and plain (no texture) and borders the foot
standing on it (which may cut it into pieces). The convex hull of those pieces (which
bridges where the foot and leg hide parts of it) gives four rough sides, and each edge is
then found to a fraction of a pixel: the whiteness profile across it is sampled at many
places along it, the point where it crosses half-way between paper and floor is kept, and a
line is fitted through those points with the ones the foot hides trimmed away. Neighbouring
lines meet at the corners; an edge too little of which is seen makes the photo refuse.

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
    texture: float = 4.0
    """Weight of the local colour spread against whiteness (paper is plain, floors are not)."""
    profile_px: float = 6.0
    """Length of the whiteness profile sampled across an edge on the paper's side (twice
    that off the paper)."""
    samples: int = 80
    """Profiles per edge (spread over its middle 80 %)."""
    min_contrast: float = 0.1
    """Paper minus floor whiteness (0..1) a profile needs to count."""
    min_seen: float = 0.15
    """Fraction of an edge that must show paper against floor (a hidden edge is no edge)."""
    trim_px: float = 0.75
    """Edge points farther than this (or three robust sigmas, if more) from the fitted line
    are dropped, and the line refitted."""


def whiteness(rgb: np.ndarray) -> np.ndarray:
    """(H, W, 3) uint8 -> (H, W) float in [0, 1]: bright and unsaturated is high (paper)."""
    x = np.asarray(rgb, np.float32) / 255.0
    return np.clip(x.mean(-1) - (x.max(-1) - x.min(-1)), 0.0, 1.0)


def paper_score(rgb: np.ndarray, cfg: SheetConfig) -> np.ndarray:
    """(H, W) in [0, 1]: :func:`whiteness` less ``cfg.texture`` times the local colour spread
    (7x7 box), so a bright but textured floor scores low and plain paper high."""
    import cv2  # noqa: PLC0415

    x = np.asarray(rgb, np.float32) / 255.0
    mean = cv2.blur(x, (7, 7))
    spread = np.sqrt(np.clip(cv2.blur(x * x, (7, 7)) - mean * mean, 0.0, None)).sum(-1)
    return np.clip(whiteness(rgb) - cfg.texture * spread, 0.0, 1.0)


def sheet_region(score: np.ndarray, cfg: SheetConfig, foot: np.ndarray | None = None) -> np.ndarray | None:
    """(H, W) bool: the paper. Otsu's threshold of ``score``, opened to cut thin joins; of
    the bright regions, those that border the ``foot`` mask most (the foot stands on the
    paper and may cut it into pieces: every region touching the foot at least a tenth as much
    as the most touching one), or the largest without a mask. None when smaller than
    ``cfg.min_area``."""
    import cv2  # noqa: PLC0415

    u8 = np.clip(score * 255, 0, 255).astype(np.uint8)
    _, binary = cv2.threshold(u8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    binary = cv2.morphologyEx(binary, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8))
    n, labels, stats, _ = cv2.connectedComponentsWithStats(binary, connectivity=4)
    if n < 2:
        return None
    area = stats[1:, cv2.CC_STAT_AREA].astype(float)
    if foot is not None and foot.any():
        r = max(3, int(0.03 * np.hypot(*score.shape)))
        ring = cv2.dilate(foot.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0
        touch = np.bincount(labels[ring & ~foot], minlength=n)[1:].astype(float)
        if touch.max() > 0:
            keep = 1 + np.flatnonzero((touch >= touch.max() / 10) & (area >= cfg.min_area * score.size / 20))
            region = np.isin(labels, keep)
            return region if region.sum() >= cfg.min_area * score.size else None
    k = 1 + int(np.argmax(area))
    if area[k - 1] < cfg.min_area * score.size:
        return None
    return labels == k


def rough_quad(region: np.ndarray) -> np.ndarray | None:
    """(4, 2) corners (project pixel convention, centres at +0.5) of the region's convex
    hull as a quadrilateral: the hull (which bridges where the foot bites into an edge) is
    simplified, and its four longest sides, extended, meet at the corners, so a corner the
    foot hides is still found. None when the hull has fewer than four sides."""
    import cv2  # noqa: PLC0415

    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    hull = cv2.convexHull(np.concatenate(contours))
    poly = cv2.approxPolyDP(hull, 0.015 * cv2.arcLength(hull, True), True).reshape(-1, 2).astype(np.float64)
    if len(poly) < 4:
        return None
    side = np.linalg.norm(np.roll(poly, -1, axis=0) - poly, axis=1)
    keep = np.sort(np.argsort(side)[-4:])
    lines = [(poly[i], np.roll(poly, -1, axis=0)[i] - poly[i]) for i in keep]
    try:
        quad = np.array([_meet(lines[i - 1], lines[i]) for i in range(4)])
    except np.linalg.LinAlgError:
        return None
    return quad + 0.5


def _sample(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear values of ``img`` (H, W) at project pixel coordinates ``uv`` (..., 2)."""
    from .matching import sample_bilinear  # noqa: PLC0415

    flat = uv.reshape(-1, 2)
    return sample_bilinear(img[..., None], flat[:, 0], flat[:, 1])[:, 0].reshape(uv.shape[:-1])


def edge_line(img: np.ndarray, a: np.ndarray, b: np.ndarray, outward: np.ndarray, paper: float,
              cfg: SheetConfig) -> tuple[np.ndarray, np.ndarray] | None:
    """Sub-pixel line (point, unit direction) of the paper's edge near the segment a -> b.

    ``img``: :func:`whiteness`; ``outward``: unit normal pointing off the paper; ``paper``:
    the paper's whiteness. Profiles whose inner side is not paper (the foot, a shadow) are
    skipped. None when too little of the edge is seen.
    """
    s = np.linspace(0.1, 0.9, cfg.samples)
    base = a + s[:, None] * (b - a)
    # the rough edge lies a few pixels inside the paper (the texture window and the opening
    # shrink the region), so the profile reaches twice as far out as in
    p = cfg.profile_px
    offs = np.linspace(-p, 2 * p, int(12 * p) + 1)
    prof = _sample(img, base[:, None, :] + offs[None, :, None] * outward)  # (S, O)
    inner = np.median(prof[:, offs < -p / 2], axis=1)
    outer = np.median(prof[:, offs > 1.5 * p], axis=1)
    good = (inner - outer > cfg.min_contrast) & (np.abs(inner - paper) < 0.5 * (paper - outer))
    if good.mean() < cfg.min_seen:
        return None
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
    pts = pts[np.abs((pts - a) @ outward) < cfg.profile_px]  # near the hull's edge first
    for _ in range(3):
        if len(pts) < 8:
            return None
        centre = pts.mean(0)
        direction = np.linalg.svd(pts - centre)[2][0]
        normal = np.array([-direction[1], direction[0]])
        res = np.abs((pts - centre) @ normal)
        pts = pts[res < max(cfg.trim_px, 3.0 * 1.4826 * np.median(res))]
    if len(pts) < 8:
        return None
    centre = pts.mean(0)
    return centre, np.linalg.svd(pts - centre)[2][0]


def _meet(l1, l2) -> np.ndarray:
    (p, d), (q, e) = l1, l2
    A = np.stack([d, -e], 1)
    s = np.linalg.solve(A, q - p)
    return p + s[0] * d


def detect_sheet(rgb: np.ndarray, cfg: SheetConfig = SheetConfig(),
                 foot: np.ndarray | None = None) -> np.ndarray | None:
    """(4, 2) sub-pixel corners of the sheet in an (H, W, 3) uint8 photo, or None when no
    four-sided bright region is found; ``foot``: (H, W) bool mask of the foot (picks the
    paper it stands on). Their order is the one the sheet's corners (-X, -Y), (+X, -Y),
    (+X, +Y), (-X, +Y) take in a photo from above, up to a cyclic shift
    (:func:`order_by_foot` picks it)."""
    white = whiteness(rgb)
    region = sheet_region(paper_score(rgb, cfg), cfg, foot)
    quad = None if region is None else rough_quad(region)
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
