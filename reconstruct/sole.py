"""Sole completion for FOCUS-SfM: the underside no camera sees, from the silhouettes.

The foot stands on the floor (Z = 0) and every camera looks down at it, so the sole is never
triangulated. Its shape is still bounded: a point under the foot that projects outside the
foot mask in some view is empty space (the visual hull). Over a grid of floor columns we find
the lowest height at which a column enters the visual hull of the masks; that height field is
the underside (the contact patch at Z = 0, the arch and the toes' undersides lifted wherever
a view saw under them). Its points, oriented down, join the SfM points before Poisson where no
SfM point is near. All geometry: world frame, metres, Z up, floor Z = 0.
"""
from __future__ import annotations

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from .config import SfmConfig
from .views import View


def hull_inside(points: np.ndarray, views: list[View], votes: int = 1,
                dilate_px: int = 1) -> np.ndarray:
    """(N, 3) world points -> (N,) bool: inside the visual hull of the views' foot masks.

    A point is carved (outside) when it projects in front of the camera, inside the image and
    off the mask (dilated by ``dilate_px`` pixels) in at least ``votes`` views; a view the
    point projects outside of tells nothing.
    """
    return _inside(points, [v.camera for v in views], _dilated(views, dilate_px), votes)


def underside_heights(views: list[View], lo_xy: np.ndarray, hi_xy: np.ndarray, spacing: float,
                      height: float, step: float, votes: int = 1,
                      dilate_px: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Lowest visual-hull height of each floor column of a grid over [lo_xy, hi_xy].

    Returns ``(xy (Gy, Gx, 2) column centres, h (Gy, Gx) metres)``; h is NaN where the column
    stays outside the hull (:func:`hull_inside`) up to ``height``. Columns are tested from the
    floor up in steps of ``step``; a column settles at its first inside level.
    """
    cams, masks = [v.camera for v in views], _dilated(views, dilate_px)
    gx = np.arange(lo_xy[0], hi_xy[0] + spacing / 2, spacing)
    gy = np.arange(lo_xy[1], hi_xy[1] + spacing / 2, spacing)
    xy = np.stack(np.meshgrid(gx, gy), -1)
    h = np.full(xy.shape[:2], np.nan)
    todo = np.ones(h.shape, bool)
    for z in np.arange(0.0, height + step / 2, step):
        rows, cols = np.nonzero(todo)
        if len(rows) == 0:
            break
        pts = np.concatenate([xy[rows, cols], np.full((len(rows), 1), z)], 1)
        inside = _inside(pts, cams, masks, votes)
        h[rows[inside], cols[inside]] = z
        todo[rows[inside], cols[inside]] = False
    return xy, h


def column_heights(views: list[View], xy: np.ndarray, height: float, step: float, votes: int = 1,
                   dilate_px: int = 1) -> np.ndarray:
    """(N,) lowest visual-hull height (metres) above each floor point ``xy`` (N, 2), searched
    from the floor up in steps of ``step``; NaN where the column stays outside the hull
    (:func:`hull_inside`) up to ``height``. The per-point form of :func:`underside_heights`."""
    cams, masks = [v.camera for v in views], _dilated(views, dilate_px)
    h = np.full(len(xy), np.nan)
    todo = np.arange(len(xy))
    for z in np.arange(0.0, height + step / 2, step):
        if len(todo) == 0:
            break
        inside = _inside(np.concatenate([xy[todo], np.full((len(todo), 1), z)], 1), cams, masks, votes)
        h[todo[inside]] = z
        todo = todo[~inside]
    return h


def _dilated(views: list[View], px: int) -> list[np.ndarray]:
    if px <= 0:
        return [v.mask for v in views]
    return [ndimage.binary_dilation(v.mask, iterations=px) for v in views]


def _inside(points: np.ndarray, cams, masks: list[np.ndarray], votes: int) -> np.ndarray:
    """Points still inside after every view; a point leaves the test once ``votes`` views
    have carved it, so most of the empty space costs a view or two."""
    outside = np.zeros(len(points), np.int32)
    active = np.arange(len(points))
    for cam, mask in zip(cams, masks):
        uv, z = cam.project(points[active])
        col, row = np.floor(uv[:, 0]).astype(np.int64), np.floor(uv[:, 1]).astype(np.int64)
        seen = (z > 0) & (col >= 0) & (row >= 0) & (col < mask.shape[1]) & (row < mask.shape[0])
        carved = np.zeros(len(active), bool)
        carved[seen] = ~mask[row[seen], col[seen]]
        outside[active[carved]] += 1
        active = active[outside[active] < votes]
        if len(active) == 0:
            break
    return outside < votes


def underside_points(views: list[View], points: np.ndarray, cfg: SfmConfig) -> tuple[np.ndarray, np.ndarray]:
    """Oriented sole points: the visual hull's underside below the SfM ``points`` (N, 3).

    The grid spans the points' floor-plane bounding box grown by 5 spacings; columns
    whose underside lies within ``cfg.sole_keep`` of an SfM point are left to the SfM points
    (the walls the cameras saw). Normals are the height field's downward normals.

    Returns:
        points (S, 3), unit normals (S, 3), world frame.
    """
    if len(points) < 3:
        return np.zeros((0, 3)), np.zeros((0, 3))
    pad = 5 * cfg.sole_spacing
    xy, h = underside_heights(views, points[:, :2].min(0) - pad, points[:, :2].max(0) + pad,
                              cfg.sole_spacing, cfg.sole_height, cfg.sole_step, cfg.sole_votes)
    ok = np.isfinite(h) & (h < cfg.sole_height)
    hz = np.where(np.isfinite(h), h, cfg.sole_height)
    hy, hx = np.gradient(ndimage.uniform_filter(hz, 3), cfg.sole_spacing)
    normals = np.stack([hx, hy, -np.ones_like(hz)], -1)
    normals /= np.linalg.norm(normals, axis=-1, keepdims=True)
    pts = np.concatenate([xy[ok], hz[ok][:, None]], 1)
    d, _ = cKDTree(points).query(pts, distance_upper_bound=cfg.sole_keep)
    keep = ~np.isfinite(d)
    return pts[keep], normals[ok][keep]
