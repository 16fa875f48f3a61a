"""The outline of a plain sheet of paper in a photo, roughly: which bright region is the
paper (:func:`sheet_regions`) and its three or four sides (:func:`paper_sides`), from the
straight pieces of the region's outline away from the foot. ``reconstruct.poses.sheet`` then
places each side to a fraction of a pixel. Pixels: the project convention (centres at +0.5).
"""
from __future__ import annotations

import cv2
import numpy as np

from reconstruct.poses.config import SheetConfig


def bright(score: np.ndarray) -> np.ndarray:
    """(H, W) bool: ``score`` above Otsu's threshold, opened (5x5) to cut thin joins."""
    u8 = np.clip(score * 255, 0, 255).astype(np.uint8)
    _, binary = cv2.threshold(u8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return opened(binary > 0)


def opened(mask: np.ndarray) -> np.ndarray:
    """(H, W) bool ``mask`` opened with a 5x5 square (thin joins and specks cut away)."""
    return cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_OPEN, np.ones((5, 5), np.uint8)) > 0


def brighter(score: np.ndarray, lit: np.ndarray) -> np.ndarray:
    """(H, W) bool: the brighter part of ``lit`` (Otsu's threshold of ``score`` over the lit
    pixels alone), opened (5x5). On a bright floor (pale tiles, light bricks) the paper and
    the floor's bright patches are lit alike and touch; the paper is the brighter of the two."""
    values = np.clip(score[lit] * 255, 0, 255).astype(np.uint8)
    if values.size == 0:
        return lit
    level, _ = cv2.threshold(values.reshape(-1, 1), 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    return opened(lit & (score * 255 > level))


def sheet_regions(score: np.ndarray, lit: np.ndarray, cfg: SheetConfig,
                  foot: np.ndarray | None = None) -> list[np.ndarray]:
    """(H, W) bool candidates for the paper, likeliest first: of the regions of ``lit``
    (:func:`bright` of ``score``), those that border the ``foot`` mask (the foot
    stands on the paper and may cut it into pieces: every region touching the foot at least
    a tenth as much as the most touching one), grouped with those about as plain
    (``cfg.same_paper``), plainest group first (a hazy far floor can be plainer than the
    paper: :func:`find_sheet` takes the first group that has the sides of a sheet), then each
    region of a group of several alone (a bare leg as plain as the paper joins its group);
    without a mask, the largest region. Candidates smaller than ``cfg.min_area`` are left out."""
    n, labels, stats, _ = cv2.connectedComponentsWithStats(lit.astype(np.uint8), connectivity=4)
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
    singles = [(k,) for g in groups if len(g) > 1 for k in g if (k,) not in groups]
    regions = [np.isin(labels, g) for g in groups + list(dict.fromkeys(singles))]
    return [r for r in regions if r.sum() >= big_enough]


def pixel_centres(mask: np.ndarray) -> np.ndarray:
    """(N, 2) project pixel coordinates (x, y; centres at +0.5) of a (H, W) bool mask's pixels."""
    rows, cols = np.nonzero(mask)
    return np.stack([cols, rows], 1) + 0.5


def paper_sides(region: np.ndarray, cfg: SheetConfig, foot: np.ndarray | None = None,
                paper: np.ndarray | None = None) -> list | None:
    """The sheet's four sides, roughly: (centre, unit direction, outward unit normal) per
    side, or None for the one side the foot hides; None when fewer than three are seen.

    The region's outline, less where it meets the foot (or the photo's border), falls into
    straight runs (Douglas-Peucker); collinear runs (a side the foot cuts in two) are one
    side, and the longest runs facing four different ways (with no paper beyond them) are
    the sides, in the order their outward normals turn; with three, the hidden one lies
    between the two that do not meet at a corner of the paper. Pixels: the project
    convention (centres at +0.5); ``paper``: the region's pixel centres (N, 2), when known.
    """
    paper = pixel_centres(region) if paper is None else paper
    diagonal = float(np.hypot(*region.shape))
    runs = _free_runs(region, foot, cfg.foot_gap * diagonal)
    segs = [seg for run in runs for seg in _straight_pieces(run, cfg, diagonal)]
    sides = []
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
                corner = meet(sides[i][:2], sides[(i + 1) % 3][:2])
            except np.linalg.LinAlgError:
                corner = np.array([np.inf, np.inf])
            gap.append(np.min(np.linalg.norm(paper - corner, axis=1)))
        k = int(np.argmax(gap))
        sides.insert(k + 1, None)
    return sides


def _free_runs(region: np.ndarray, foot: np.ndarray | None, gap_px: float) -> list[np.ndarray]:
    """Consecutive points (N, 2), project pixels, of the region's outline that are paper
    against floor: not within ``gap_px`` of the foot nor on the photo's border."""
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


def fit_line(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total least-squares line through (N, 2) points: (centre, unit direction)."""
    centre = points.mean(0)
    return centre, np.linalg.svd(points - centre)[2][0]


def meet(l1, l2) -> np.ndarray:
    """Where two lines (point, direction) cross (raises numpy's LinAlgError when parallel)."""
    (p, d), (q, e) = l1, l2
    A = np.stack([d, -e], 1)
    s = np.linalg.solve(A, q - p)
    return p + s[0] * d
