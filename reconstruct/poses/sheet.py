"""A plain sheet of paper (A4, US Letter) under the foot: its sides in a photo.

The paper is what is bright, unsaturated and plain (no texture), borders the foot standing
on it (which may cut it into pieces) and is about as plain as the plainest such region (a
distant glossy floor is plain too, but duller). Its outline, less where it meets the foot or
the photo's border, falls into straight pieces; collinear pieces are one side, and a side
with paper beyond it (the sole's line, a shadow) is none (:mod:`reconstruct.poses.sheet_outline`).
Each side is then found to a
fraction of a pixel: colour profiles across it are sampled at many places along it, the
point where the colour leaves the paper's (half-way to the floor's) is kept, and a line is
fitted through those points with the strays trimmed away. Neighbouring lines meet at the
corners.

A 26 cm foot on 29.7 cm of A4 often hides one side; the photo then reports three sides and
the hidden one as missing (:class:`SheetSighting`), and ``reconstruct.poses.sheet_fit`` fits the
cameras to the sides every photo shows. A rectangle looks the same turned by 180 deg, so
which corner is which comes from the foot: the order that puts the toes (high TOC x)
towards the sheet's +X, the way a person stands on the paper (its long side along the foot).
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from reconstruct.poses.config import SheetConfig
from reconstruct.matching import sample_bilinear
from reconstruct.poses.sheet_outline import (bright, brighter, fit_line, meet, opened, paper_sides, pixel_centres,
                                             sheet_regions)


def whiteness(rgb: np.ndarray) -> np.ndarray:
    """(..., 3) uint8 (or float in [0, 1]) -> (...) float in [0, 1]: bright and unsaturated
    is high (paper)."""
    x = np.asarray(rgb, np.float32) / 255.0 if np.asarray(rgb).dtype == np.uint8 else np.asarray(rgb, np.float32)
    return np.clip(x.mean(-1) - (x.max(-1) - x.min(-1)), 0.0, 1.0)


def paper_score(rgb: np.ndarray, cfg: SheetConfig) -> np.ndarray:
    """(H, W) in [0, 1]: :func:`whiteness` less ``cfg.texture`` times the local colour spread
    (7x7 box), so a bright but textured floor scores low and plain paper high."""
    x = np.asarray(rgb, np.float32) / 255.0
    mean = cv2.blur(x, (7, 7))
    spread = np.sqrt(np.clip(cv2.blur(x * x, (7, 7)) - mean * mean, 0.0, None)).sum(-1)
    return np.clip(whiteness(rgb) - cfg.texture * spread, 0.0, 1.0)


def _sample(img: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear values of ``img`` (H, W) or (H, W, C) at project pixel coordinates ``uv``
    (..., 2): shape (...) or (..., C)."""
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
    dist = np.linalg.norm(colour - paper_rgb[:, None], axis=-1)  # 0 on paper, rising off it
    floor = np.median(dist[:, offs > 1.5 * p], axis=1)
    good = (floor > cfg.min_contrast) & (np.abs(whiteness(paper_rgb) - paper) < 0.25)
    if foot is not None:
        good &= _sample(foot.astype(np.float32), at).max(axis=1) < 0.5
    if good.mean() < cfg.min_seen:
        return None
    level = floor / 2
    pts, at_sample = [], []
    for k in np.flatnonzero(good):
        past = np.flatnonzero(dist[k] > level[k])
        j = past[0] if len(past) else 0
        if j == 0:
            continue
        d0, d1 = dist[k, j - 1], dist[k, j]
        frac = (level[k] - d0) / (d1 - d0)
        pts.append(base[k] + (offs[j - 1] + frac * (offs[j] - offs[j - 1])) * outward)
        at_sample.append(k)
    pts = np.array(pts).reshape(-1, 2)[_in_runs(np.array(at_sample, int), cfg.run_gap, cfg.min_run)]
    if len(pts) < 8:
        return None
    pts = pts[np.abs((pts - a) @ outward) < cfg.profile_px]  # near the hull's edge first
    for _ in range(3):
        if len(pts) < 8:
            return None
        centre, direction = fit_line(pts)
        res = np.abs((pts - centre) @ np.array([-direction[1], direction[0]]))
        pts = pts[res < max(cfg.trim_px, 3.0 * 1.4826 * np.median(res))]
    return pts if len(pts) >= 8 else None


def _in_runs(samples: np.ndarray, gap: int, min_run: int) -> np.ndarray:
    """(N,) bool: which of the sorted profile indices ``samples`` to keep. A run breaks where
    more than ``gap`` profiles in a row gave no point; when the runs of at least ``min_run``
    points hold two thirds of them, the shorter runs are strays and left out. A few points
    beyond a long gap (a shadow's or the heel's outline where the foot hides the side) would
    tilt a short side's line (photos_unseen s7021, photo 0008: three such points turned the
    camera 19 deg); a side broken all along (paper against white mortar) keeps its pieces."""
    if len(samples) == 0:
        return np.zeros(0, bool)
    run = np.concatenate([[0], np.cumsum(np.diff(samples) > gap + 1)])
    long = np.bincount(run)[run] >= min_run
    return long if long.sum() >= 2 * len(samples) / 3 else np.ones(len(samples), bool)


@dataclass(frozen=True)
class SheetSighting:
    """What one photo shows of the sheet: ``quad`` (4, 2) its corners (pixels; sub-pixel
    where both edges meeting there are seen, else from the paper's outline), and ``edges``
    the sub-pixel points of side i (corner i -> corner i + 1), or None for a side the foot
    hides. Sides and corners run the way the sheet's (-X, -Y), (+X, -Y), (+X, +Y), (-X, +Y)
    do in a photo from above, up to a cyclic shift (which the foot on it decides:
    :func:`order_by_foot`, ``reconstruct.poses.sheet_fit``)."""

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
               foot: np.ndarray | None = None, paper: np.ndarray | None = None) -> SheetSighting | None:
    """The sheet in an (H, W, 3) uint8 photo (``foot``: (H, W) bool mask of the foot, which
    picks the paper it stands on and hides parts of it): of the candidate regions
    (:func:`sheet_regions`) with three or more sides seen, the one whose sides are longest
    (:func:`_sides_seen_px`), first among the pixels the predictor calls paper (``paper``:
    (H, W) bool, its paper head; a pale floor as bright and plain as the paper is no paper
    to it), then among the :func:`bright` pixels and then, where a bright floor joins the
    paper there, among the :func:`brighter` ones, each first less the foot (a pale foot is as
    bright as the paper and joins it to a bare leg); or None. A sheet from the predicted
    paper with a side hidden gives way to the one from the bright pixels when that one
    shows more of the same sheet (:func:`_holds`). Each side is placed on the photo's
    colours (:func:`edge_points`) whichever pixels outlined it."""
    white = whiteness(rgb)
    colour = np.asarray(rgb, np.float32) / 255.0
    score = paper_score(rgb, cfg)
    lit = bright(score)

    def among(level: np.ndarray) -> SheetSighting | None:
        # a predicted mask that spills onto the paper: paper-plain pixels are no foot
        on_foot = None if foot is None else foot & ~level
        found = [s for s in (_sighting(white, colour, region, cfg, on_foot)
                             for region in sheet_regions(score, level, cfg, on_foot))
                 if s is not None and s.seen >= 3]
        return max(found, key=_sides_seen_px) if found else None

    def around_foot(level: np.ndarray) -> SheetSighting | None:
        # a pale foot is as bright and plain as the paper and joins it to the bare leg above:
        # look first among the bright pixels less the foot, then among them all
        if foot is None:
            return among(level)
        return among(level & ~cv2.dilate(foot.astype(np.uint8), np.ones((5, 5), np.uint8)).astype(bool)) \
            or among(level)

    paper = None if paper is None else opened(paper)
    by_paper = None if paper is None else among(paper)
    if by_paper is not None and by_paper.seen == 4:
        return by_paper
    by_light = around_foot(lit) or around_foot(brighter(score, lit))
    if by_paper is None or by_light is not None and _holds(by_light, by_paper, paper, foot, cfg):
        return by_light
    return by_paper


def _holds(wider: SheetSighting, piece: SheetSighting, paper: np.ndarray, foot: np.ndarray | None,
           cfg: SheetConfig) -> bool:
    """Whether ``wider`` (found among the bright pixels) shows more of the same sheet than
    ``piece`` (found among the predicted ``paper`` pixels, (H, W) bool; ``foot`` likewise):
    longer sides seen, an outline that holds ``cfg.paper_inside`` of the paper pixels within
    the piece's, and paper and foot filling ``cfg.paper_fill`` of it. The predicted paper
    stops short of what the foot or the leg cuts off (the end-to-end A4 scene with
    photo_v15: a piece beside the foot, three-sided with a false side, where the bright
    pixels outline the whole sheet)."""
    if _sides_seen_px(wider) <= _sides_seen_px(piece):
        return False
    ours, theirs = _outline(wider.quad, paper.shape), _outline(piece.quad, paper.shape) & paper
    filled = paper if foot is None else paper | foot
    return bool((ours & theirs).sum() >= cfg.paper_inside * theirs.sum()
                and (ours & filled).sum() >= cfg.paper_fill * ours.sum())


def _outline(quad: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) bool: the pixels inside a (4, 2) quadrilateral (project pixel coordinates)."""
    inside = np.zeros(shape, np.uint8)
    cv2.fillPoly(inside, [np.round(quad - 0.5).astype(np.int32)], 1)
    return inside > 0


def _sides_seen_px(sighting: SheetSighting) -> float:
    """Total length (pixels) of the sides a sighting shows: of the candidate regions the
    whole sheet outlines more than one piece of it does (a piece between the foot and the
    leg standing on it shows three short sides, one of them the leg's outline)."""
    q = sighting.quad
    return float(sum(np.linalg.norm(q[(i + 1) % 4] - q[i]) for i, e in enumerate(sighting.edges) if e is not None))


def _sighting(white: np.ndarray, colour: np.ndarray, region: np.ndarray, cfg: SheetConfig,
              foot: np.ndarray | None) -> SheetSighting | None:
    """The sheet's sides in one candidate region, refined on the photo's colours."""
    paper = pixel_centres(region)
    sides = paper_sides(region, cfg, foot, paper)
    if sides is None:
        return None
    lines = [None if side is None else side[:2] for side in sides]
    quad = _rough_corners(lines, paper)
    if _signed_area(quad) < 0:
        lines = lines[::-1]
        quad = _rough_corners(lines, paper)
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
        quad = np.array([quad[i] if lines[i - 1] is None or lines[i] is None else meet(lines[i - 1], lines[i])
                         for i in range(4)])
    return SheetSighting(quad, tuple(edges))


def _rough_corners(lines: list, paper: np.ndarray) -> np.ndarray:
    """(4, 2) corners: corner i where sides i - 1 and i meet; next to a hidden side, where
    the paper (its pixel centres, (N, 2)) along the side that is seen ends (within 4 px of it)."""
    quad = np.zeros((4, 2))
    for i in range(4):
        before, after = lines[i - 1], lines[i]
        if before is not None and after is not None:
            quad[i] = meet(before, after)
            continue
        (c, d), known = (before, meet(lines[i - 2], before)) if after is None else (after, meet(after, lines[(i + 1) % 4]))
        near = paper[np.abs((paper - known) @ np.array([-d[1], d[0]])) < 4.0]
        along = (near - known) @ d
        far = along.max() if along.mean() > 0 else along.min()
        quad[i] = known + far * d
    return quad


def detect_sheet(rgb: np.ndarray, cfg: SheetConfig = SheetConfig(),
                 foot: np.ndarray | None = None, paper: np.ndarray | None = None) -> np.ndarray | None:
    """(4, 2) sub-pixel corners of the sheet (:func:`find_sheet`, ``foot`` and ``paper``
    (H, W) bool masks as there), or None unless all four sides are seen. Their order is the
    one the sheet's corners (-X, -Y), (+X, -Y), (+X, +Y), (-X, +Y) take in a photo from
    above, up to a cyclic shift (:func:`order_by_foot` picks it)."""
    sighting = find_sheet(rgb, cfg, foot, paper)
    return None if sighting is None else sighting.corners


def _paper_level(white: np.ndarray, quad: np.ndarray) -> float:
    """The paper's whiteness: the upper quartile inside the rough quadrilateral (the foot on
    it is darker)."""
    return float(np.percentile(white[_outline(quad, white.shape)], 75))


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
