"""A plain sheet of paper (A4, US Letter) under the foot: its sides in a photo.

The paper is what is bright, unsaturated and plain (no texture), borders the foot standing
on it (which may cut it into pieces) and is about as plain as the plainest such region (a
distant glossy floor is plain too, but duller). Its outline, less where it meets the foot or
the photo's border, falls into straight pieces; collinear pieces are one side, and a side
with paper beyond it (the sole's line, a shadow) is none. Each side is then found to a
fraction of a pixel: colour profiles across it are sampled at many places along it, the
point where the colour leaves the paper's (half-way to the floor's) is kept, and a line is
fitted through those points with the strays trimmed away. Neighbouring lines meet at the
corners.

A 26 cm foot on 29.7 cm of A4 often hides one side; the photo then reports three sides and
the hidden one as missing (:class:`SheetSighting`), and ``reconstruct.sheet_fit`` fits the
cameras to the sides every photo shows. A rectangle looks the same turned by 180 deg, so
which corner is which comes from the foot: the order that puts the toes (high TOC x)
towards the sheet's +X, the way a person stands on the paper (its long side along the foot).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SheetConfig:
    """Tunables of :func:`find_sheet` (pixels of the photo unless stated)."""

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
    same_paper: float = 0.85
    """A bright region bordering the foot is paper when its median :func:`paper_score` is at
    least this fraction of the best one's (a distant, glossy floor is plain too, but duller)."""
    foot_gap: float = 0.015
    """The paper's outline this close to the foot (fraction of the photo's diagonal) is the
    foot's, not an edge of the sheet."""
    min_side: float = 0.03
    """Shortest straight piece of outline that counts as (part of) a side (fraction of the
    photo's diagonal)."""
    straight_px: float = 1.5
    """How far a straight piece of outline may stray from its line."""
    collinear_deg: float = 4.0
    """Pieces turned less than this (and on one line) are one side."""
    beyond: float = 0.01
    """A side with more than this fraction of the paper beyond it is no side of the sheet."""
    side_turn_deg: float = 30.0
    """Sides face at least this far apart (else the weaker one is no side)."""
    trim_px: float = 0.75
    """Edge points farther than this (or three robust sigmas, if more) from the fitted line
    are dropped, and the line refitted."""


def whiteness(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 (or float in [0, 1]) -> (...) float in [0, 1]: bright and unsaturated
    is high (paper)."""
    x = np.asarray(rgb, np.float32) / 255.0 if np.asarray(rgb).dtype == np.uint8 else np.asarray(rgb, np.float32)
    return np.clip(x.mean(-1) - (x.max(-1) - x.min(-1)), 0.0, 1.0)


def paper_score(rgb: np.ndarray, cfg: SheetConfig) -> np.ndarray:
    """(H, W) in [0, 1]: :func:`whiteness` less ``cfg.texture`` times the local colour spread
    (7x7 box), so a bright but textured floor scores low and plain paper high."""
    import cv2  # noqa: PLC0415

    x = np.asarray(rgb, np.float32) / 255.0
    mean = cv2.blur(x, (7, 7))
    spread = np.sqrt(np.clip(cv2.blur(x * x, (7, 7)) - mean * mean, 0.0, None)).sum(-1)
    return np.clip(whiteness(rgb) - cfg.texture * spread, 0.0, 1.0)


def bright(score: np.ndarray) -> np.ndarray:
    """(H, W) bool: ``score`` above Otsu's threshold, opened (5x5) to cut thin joins."""
    import cv2  # noqa: PLC0415

    u8 = np.clip(score * 255, 0, 255).astype(np.uint8)
    _, binary = cv2.threshold(u8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return cv2.morphologyEx(binary, cv2.MORPH_OPEN, np.ones((5, 5), np.uint8)) > 0


def sheet_regions(score: np.ndarray, cfg: SheetConfig, foot: np.ndarray | None = None) -> list[np.ndarray]:
    """(H, W) bool candidates for the paper, likeliest first: of the :func:`bright` regions
    of ``score``, those that border the ``foot`` mask (the foot
    stands on the paper and may cut it into pieces: every region touching the foot at least
    a tenth as much as the most touching one), grouped with those about as plain
    (``cfg.same_paper``), plainest group first (a hazy far floor can be plainer than the
    paper: :func:`find_sheet` takes the first group that has the sides of a sheet); without
    a mask, the largest region. Groups smaller than ``cfg.min_area`` are left out."""
    import cv2  # noqa: PLC0415

    n, labels, stats, _ = cv2.connectedComponentsWithStats(bright(score).astype(np.uint8), connectivity=4)
    if n < 2:
        return []
    area = stats[1:, cv2.CC_STAT_AREA].astype(float)
    big_enough = cfg.min_area * score.size
    touch = np.zeros(n - 1)
    if foot is not None and foot.any():
        r = max(3, int(0.03 * np.hypot(*score.shape)))
        ring = cv2.dilate(foot.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0
        touch = np.bincount(labels[ring & ~foot], minlength=n)[1:].astype(float)
    if touch.max() == 0:
        k = int(np.argmax(area))
        return [labels == k + 1] if area[k] >= big_enough else []
    near = 1 + np.flatnonzero((touch >= touch.max() / 10) & (area >= big_enough / 20))
    level = np.array([np.median(score[labels == k]) for k in near])
    groups = []
    for k in np.argsort(-level):
        group = tuple(near[(level <= level[k]) & (level >= cfg.same_paper * level[k])])
        if group not in groups:
            groups.append(group)
    regions = [np.isin(labels, g) for g in groups]
    return [r for r in regions if r.sum() >= big_enough]


def paper_sides(region: np.ndarray, cfg: SheetConfig, foot: np.ndarray | None = None) -> list | None:
    """The sheet's four sides, roughly: (centre, unit direction, outward unit normal) per
    side, or None for the one side the foot hides; None when fewer than three are seen.

    The region's outline, less where it meets the foot (or the photo's border), falls into
    straight runs (Douglas-Peucker); collinear runs (a side the foot cuts in two) are one
    side, and the longest runs facing four different ways (with no paper beyond them) are
    the sides, in the order their outward normals turn; with three, the hidden one lies
    between the two that do not meet at a corner of the paper. Pixels: the project
    convention (centres at +0.5).
    """
    diagonal = float(np.hypot(*region.shape))
    runs = _free_runs(region, foot, cfg.foot_gap * diagonal)
    segs = [seg for run in runs for seg in _straight_pieces(run, cfg, diagonal)]
    sides = []
    rows, cols = np.nonzero(region)
    paper = np.stack([cols, rows], 1) + 0.5
    for pts in sorted(_merge_collinear(segs, cfg), key=len, reverse=True):
        centre, d = fit_line(pts)
        n = np.array([-d[1], d[0]])
        n = -n if np.median((paper - centre) @ n) > 0 else n  # away from the paper
        if np.mean((paper - centre) @ n > 3.0) > cfg.beyond:
            continue  # paper on both sides: the foot's outline or a shadow, not the sheet's edge
        if all(np.degrees(np.arccos(np.clip(n @ m, -1, 1))) > cfg.side_turn_deg for _, _, m in sides):
            sides.append((centre, d, n))
        if len(sides) == 4:
            break
    if len(sides) < 3:
        return None
    sides.sort(key=lambda side: np.arctan2(side[2][1], side[2][0]))
    if len(sides) == 3:  # the hidden side lies between the two sides that meet away from the paper
        gap = []
        for i in range(3):
            try:
                corner = _meet(sides[i][:2], sides[(i + 1) % 3][:2])
            except np.linalg.LinAlgError:
                corner = np.array([np.inf, np.inf])
            gap.append(np.min(np.linalg.norm(paper - corner, axis=1)))
        k = int(np.argmax(gap))
        sides.insert(k + 1, None)
    return sides


def _free_runs(region: np.ndarray, foot: np.ndarray | None, gap_px: float) -> list[np.ndarray]:
    """Consecutive points (N, 2), project pixels, of the region's outline that are paper
    against floor: not within ``gap_px`` of the foot nor on the photo's border."""
    import cv2  # noqa: PLC0415

    h, w = region.shape
    blocked = np.zeros((h, w), bool)
    if foot is not None:
        r = int(np.ceil(gap_px))
        blocked = cv2.dilate(foot.astype(np.uint8), np.ones((2 * r + 1, 2 * r + 1), np.uint8)) > 0
    contours, _ = cv2.findContours(region.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    runs = []
    for c in contours:
        c = c.reshape(-1, 2)
        free = ~blocked[c[:, 1], c[:, 0]] & (c[:, 0] > 1) & (c[:, 1] > 1) & (c[:, 0] < w - 2) & (c[:, 1] < h - 2)
        if free.all():
            runs.append(c)
            continue
        start = int(np.argmin(free))  # a blocked point: runs are cut there
        c, free = np.roll(c, -start, axis=0), np.roll(free, -start)
        edges = np.flatnonzero(np.diff(free.astype(int)))
        for a, b in zip(edges[::2] + 1, edges[1::2] + 1):
            runs.append(c[a:b])
        if len(edges) % 2:
            runs.append(c[edges[-1] + 1:])
    return [r.astype(np.float64) + 0.5 for r in runs]


def _straight_pieces(run: np.ndarray, cfg: SheetConfig, diagonal: float) -> list[np.ndarray]:
    """The straight pieces, at least ``cfg.min_side`` of the photo's ``diagonal`` long, of
    one run of outline points (Douglas-Peucker to ``cfg.straight_px``)."""
    import cv2  # noqa: PLC0415

    if len(run) < 2:
        return []
    poly = cv2.approxPolyDP(run.astype(np.float32).reshape(-1, 1, 2), cfg.straight_px, False).reshape(-1, 2)
    at, start = [], 0
    for v in poly:  # the vertices' places along the run (it may pass a pixel twice)
        start += int(np.argmin(np.sum((run[start:] - v) ** 2, axis=1)))
        at.append(start)
    return [run[a:b + 1] for a, b in zip(at[:-1], at[1:])
            if np.linalg.norm(run[b] - run[a]) >= cfg.min_side * diagonal]


def _merge_collinear(pieces: list[np.ndarray], cfg: SheetConfig) -> list[np.ndarray]:
    """Pieces on one line (within ``cfg.collinear_deg`` and twice ``cfg.straight_px``: one
    side the foot cuts in two) joined into one point set each."""
    groups: list[np.ndarray] = []
    for pts in sorted(pieces, key=len, reverse=True):
        c, d = fit_line(pts)
        for g, grp in enumerate(groups):
            gc, gd = fit_line(grp)
            normal = np.array([-gd[1], gd[0]])
            close = abs((c - gc) @ normal) < 2 * cfg.straight_px
            if close and np.degrees(np.arccos(min(1.0, abs(d @ gd)))) < cfg.collinear_deg:
                groups[g] = np.concatenate([grp, pts])
                break
        else:
            groups.append(pts)
    return groups


def _sample(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear values of ``img`` (H, W) or (H, W, C) at project pixel coordinates ``uv``
    (..., 2): shape (...) or (..., C)."""
    from .matching import sample_bilinear  # noqa: PLC0415

    flat = uv.reshape(-1, 2)
    if img.ndim == 2:
        return sample_bilinear(img[..., None], flat[:, 0], flat[:, 1])[:, 0].reshape(uv.shape[:-1])
    return sample_bilinear(img, flat[:, 0], flat[:, 1]).reshape(*uv.shape[:-1], img.shape[-1])


def edge_points(rgb: np.ndarray, a: np.ndarray, b: np.ndarray, outward: np.ndarray, paper: float,
                cfg: SheetConfig, foot: np.ndarray | None = None) -> np.ndarray | None:
    """(N, 2) sub-pixel points (project pixel convention) of the paper's edge near the
    segment a -> b, the ones off the fitted line trimmed away (:func:`fit_line`).

    ``rgb``: (H, W, 3) float photo in [0, 1]; ``outward``: unit normal pointing off the
    paper; ``paper``: the paper's :func:`whiteness`; ``foot``: (H, W) bool mask of the foot.
    Each profile measures how far every sample's colour is from the paper's at its inner
    end (so shading on the paper does not move the edge), and the edge is where that first
    passes half the floor's. Profiles whose inner side is not paper (a shadow), with too
    little contrast, or that cross the foot (its outline is no paper edge) are skipped.
    None when too little of the edge is seen.
    """
    s = np.linspace(0.1, 0.9, cfg.samples)
    base = a + s[:, None] * (b - a)
    # the rough edge lies a few pixels inside the paper (the texture window and the opening
    # shrink the region), so the profile reaches twice as far out as in
    p = cfg.profile_px
    offs = np.linspace(-p, 2 * p, int(12 * p) + 1)
    at = base[:, None, :] + offs[None, :, None] * outward
    colour = _sample(rgb, at)  # (S, O, 3)
    paper_rgb = np.median(colour[:, offs < -p / 2], axis=1)  # (S, 3)
    prof = -np.linalg.norm(colour - paper_rgb[:, None], axis=-1)  # 0 on paper, below off it
    inner = np.zeros(len(base))
    outer = np.median(prof[:, offs > 1.5 * p], axis=1)
    good = (inner - outer > cfg.min_contrast) & (np.abs(whiteness(paper_rgb) - paper) < 0.25)
    if foot is not None:
        good &= _sample(foot.astype(np.float32), at).max(axis=1) < 0.5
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
        centre, direction = fit_line(pts)
        res = np.abs((pts - centre) @ np.array([-direction[1], direction[0]]))
        pts = pts[res < max(cfg.trim_px, 3.0 * 1.4826 * np.median(res))]
    return pts if len(pts) >= 8 else None


def fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total least-squares line through (N, 2) points: (centre, unit direction)."""
    centre = points.mean(0)
    return centre, np.linalg.svd(points - centre)[2][0]


def _meet(l1, l2) -> np.ndarray:
    (p, d), (q, e) = l1, l2
    A = np.stack([d, -e], 1)
    s = np.linalg.solve(A, q - p)
    return p + s[0] * d


@dataclass(frozen=True)
class SheetSighting:
    """What one photo shows of the sheet: ``quad`` (4, 2) its corners (pixels; sub-pixel
    where both edges meeting there are seen, else from the paper's outline), and ``edges``
    the sub-pixel points of side i (corner i -> corner i + 1), or None for a side the foot
    hides. Sides and corners run the way the sheet's (-X, -Y), (+X, -Y), (+X, +Y), (-X, +Y)
    do in a photo from above, up to a cyclic shift (which the foot on it decides:
    :func:`order_by_foot`, ``reconstruct.sheet_fit``)."""

    quad: np.ndarray
    edges: tuple

    @property
    def seen(self) -> int:
        """How many of the four sides are seen."""
        return sum(e is not None for e in self.edges)

    @property
    def corners(self) -> np.ndarray | None:
        """(4, 2) sub-pixel corners when all four sides are seen, else None."""
        return self.quad if self.seen == 4 else None

    def scaled(self, factor: float) -> "SheetSighting":
        """The same sighting in pixels ``factor`` times as large (another image size)."""
        return SheetSighting(self.quad * factor, tuple(None if e is None else e * factor for e in self.edges))


def find_sheet(rgb: np.ndarray, cfg: SheetConfig = SheetConfig(),
               foot: np.ndarray | None = None) -> SheetSighting | None:
    """The sheet in an (H, W, 3) uint8 photo (``foot``: (H, W) bool mask of the foot, which
    picks the paper it stands on and hides parts of it): the first candidate region
    (:func:`sheet_regions`) with three or more sides seen, or None."""
    white = whiteness(rgb)
    colour = np.asarray(rgb, np.float32) / 255.0
    score = paper_score(rgb, cfg)
    if foot is not None:  # a predicted mask that spills onto the paper: paper-plain pixels are no foot
        foot = foot & ~bright(score)
    for region in sheet_regions(score, cfg, foot):
        sighting = _sighting(white, colour, region, cfg, foot)
        if sighting is not None and sighting.seen >= 3:
            return sighting
    return None


def _sighting(white: np.ndarray, colour: np.ndarray, region: np.ndarray, cfg: SheetConfig,
              foot: np.ndarray | None) -> SheetSighting | None:
    """The sheet's sides in one candidate region, refined on the photo's colours."""
    sides = paper_sides(region, cfg, foot)
    if sides is None:
        return None
    lines = [None if side is None else side[:2] for side in sides]
    quad = _rough_corners(lines, region)
    if _signed_area(quad) < 0:
        lines = lines[::-1]
        quad = _rough_corners(lines, region)
    paper = _paper_level(white, quad)
    edges: list = [None] * 4
    for _ in range(2):
        for i in range(4):
            if lines[i] is None:
                continue
            a, b = quad[i], quad[(i + 1) % 4]
            d = (b - a) / np.linalg.norm(b - a)
            edges[i] = edge_points(colour, a, b, np.array([-d[1], d[0]]), paper, cfg, foot)  # off the paper
            lines[i] = None if edges[i] is None else fit_line(edges[i])
        quad = np.array([quad[i] if lines[i - 1] is None or lines[i] is None else _meet(lines[i - 1], lines[i])
                         for i in range(4)])
    return SheetSighting(quad, tuple(edges))


def _rough_corners(lines: list, region: np.ndarray) -> np.ndarray:
    """(4, 2) corners: corner i where sides i - 1 and i meet; next to a hidden side, where
    the paper along the side that is seen ends (within 4 px of it)."""
    rows, cols = np.nonzero(region)
    paper = np.stack([cols, rows], 1) + 0.5
    quad = np.zeros((4, 2))
    for i in range(4):
        before, after = lines[i - 1], lines[i]
        if before is not None and after is not None:
            quad[i] = _meet(before, after)
            continue
        (c, d), known = (before, _meet(lines[i - 2], before)) if after is None else (after, _meet(after, lines[(i + 1) % 4]))
        near = paper[np.abs((paper - known) @ np.array([-d[1], d[0]])) < 4.0]
        along = (near - known) @ d
        far = along.max() if along.mean() > 0 else along.min()
        quad[i] = known + far * d
    return quad


def detect_sheet(rgb: np.ndarray, cfg: SheetConfig = SheetConfig(),
                 foot: np.ndarray | None = None) -> np.ndarray | None:
    """(4, 2) sub-pixel corners of the sheet (:func:`find_sheet`), or None unless all four
    sides are seen. Their order is the one the sheet's corners (-X, -Y), (+X, -Y),
    (+X, +Y), (-X, +Y) take in a photo from above, up to a cyclic shift
    (:func:`order_by_foot` picks it)."""
    sighting = find_sheet(rgb, cfg, foot)
    return None if sighting is None else sighting.corners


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
    return np.roll(corners, -_foot_shift(corners, size_m, heel_uv, toe_uv), axis=0)


def _foot_shift(corners: np.ndarray, size_m: tuple[float, float], heel_uv: np.ndarray,
                toe_uv: np.ndarray) -> int:
    import cv2  # noqa: PLC0415

    L, W = size_m
    plane = np.array([[-L / 2, -W / 2], [L / 2, -W / 2], [L / 2, W / 2], [-L / 2, W / 2]])
    best, best_score = 0, -np.inf
    for shift in range(4):
        c = np.roll(corners, -shift, axis=0)
        H = cv2.getPerspectiveTransform(c.astype(np.float32), plane.astype(np.float32))
        ends = cv2.perspectiveTransform(np.array([[heel_uv, toe_uv]], np.float32), H)[0]
        d = ends[1] - ends[0]
        score = d[0] / (np.linalg.norm(d) + 1e-12)
        if score > best_score:
            best, best_score = shift, score
    return best
