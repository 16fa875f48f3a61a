"""The footprint of a foot mesh and the Cavanagh-Rodgers arch index (used by reconstruct.measure).

Cavanagh & Rodgers (1987, J. Biomech. 20(5)): the footprint without the toes is divided into
equal thirds along the foot's long axis (heel third C, midfoot third B, forefoot third A);
the arch index is AI = B / (A + B + C), the midfoot's share of the area. Typical values:
below 0.21 a high arch, 0.21-0.26 normal, above 0.26 a flat foot.

From a mesh: the footprint is the floor projection of the down-facing surface within
``height`` of the lowest point (the contact an ink print records), computed exactly (the
triangles clipped at that height, projected onto the floor). The toes are the footprint's
parts separated from the main print (connected components of a 1 mm raster of it); the main
print runs from its rearmost to its foremost point along the axis and is cut into thirds
there, the thirds' areas again exact (triangles clipped at the planes). Where the toes join
the print, it ends at its narrowest column over 78-92 % of its length when that is narrower
than half its widest (the sulcus behind the toes). The axis is the measurement frame's (the
footprint's principal axis) rather than Cavanagh and Rodgers' heel-to-second-toe line.

Frames: world, metres, floor Z = 0; ``u`` along the axis from the heel, ``w`` across it.
"""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw
from scipy import ndimage

from foot.geometry.mesh import clip_plane, cut_below, face_areas, face_cross


def footprint(v: np.ndarray, f: np.ndarray, height: float) -> tuple[np.ndarray, np.ndarray]:
    """The flattened footprint mesh: down-facing surface within ``height`` (metres) of the
    lowest point, clipped there, with Z set to 0: ``(verts (V', 3), faces (F', 3))``."""
    cv, cf = cut_below(v, f, float(v[:, 2].min()) + height)
    if len(cf) == 0:
        return np.zeros((0, 3)), np.zeros((0, 3), np.int64)
    down = face_cross(cv, cf)[:, 2] < 0
    flat = cv * [1.0, 1.0, 0.0]
    return flat, cf[down & (face_areas(flat, cf) > 0)]


def raster(fv: np.ndarray, ff: np.ndarray, origin: np.ndarray, axis: np.ndarray,
           cell: float = 0.001) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The flat footprint faces drawn on a ``cell``-metre grid in the (u, w) frame at
    ``origin`` (2,), unit ``axis`` (2,): ``(grid (Nu, Nw) bool, uw (V', 2) metres, lo (2,) the
    grid's corner)``; grid cell (i, j) covers u in lo[0] + [i, i + 1) cell."""
    d = fv[:, :2] - origin
    uw = np.stack([d @ axis, d @ np.array([-axis[1], axis[0]])], 1)
    lo = uw[np.unique(ff)].min(0) - 2 * cell
    size = np.ceil((uw[np.unique(ff)].max(0) - lo) / cell).astype(int) + 3
    img = Image.new("1", (int(size[0]), int(size[1])))
    draw = ImageDraw.Draw(img)
    for tri in (uw[ff] - lo) / cell:
        draw.polygon([tuple(p) for p in tri], fill=1)
    return np.asarray(img, bool).T.copy(), uw, lo


def main_print(fv: np.ndarray, ff: np.ndarray, origin: np.ndarray, axis: np.ndarray,
               cell: float = 0.001) -> tuple[np.ndarray, np.ndarray]:
    """The main print: ``(faces (F',) bool, its raster (Nu, Nw) bool)``: the largest connected
    part of the footprint's :func:`raster`; the toes' separate prints are left out."""
    grid, uw, lo = raster(fv, ff, origin, axis, cell)
    labels, n = ndimage.label(grid)
    ij = np.floor((uw[ff].mean(1) - lo) / cell).astype(np.int64)
    if n <= 1:
        return np.ones(len(ff), bool), grid
    main = 1 + int(np.argmax(ndimage.sum(grid, labels, index=np.arange(1, n + 1))))
    return labels[ij[:, 0], ij[:, 1]] == main, labels == main


def arch_index(v: np.ndarray, f: np.ndarray, origin: np.ndarray, axis: np.ndarray,
               height: float) -> tuple[float | None, tuple[float, float]]:
    """Cavanagh-Rodgers arch index of the mesh ``v`` (V, 3), ``f`` (F, 3) (module doc).

    Args:
        origin, axis: (2,) the foot frame on the floor (heel's back, unit heel-to-toe axis).
        height: footprint height above the lowest point (metres).

    Returns:
        ``(AI or None without a footprint, (u0, u1) metres: the main print's extent along the
        axis without the toes)``.
    """
    fv, ff = footprint(v, f, height)
    if len(ff) == 0:
        return None, (0.0, 0.0)
    keep, grid = main_print(fv, ff, origin, axis)
    ff = ff[keep]
    u = (fv[:, :2] - origin) @ axis
    used = np.unique(ff)
    u0, u1 = float(u[used].min()), float(u[used].max())
    u1 = _sulcus(grid, u0, u1)
    thirds = [_area_between(fv, ff, origin, axis, u0 + k * (u1 - u0) / 3, u0 + (k + 1) * (u1 - u0) / 3)
              for k in range(3)]
    total = sum(thirds)
    return (float(thirds[1] / total) if total > 0 else None), (u0, u1)


def _area_between(fv, ff, origin, axis, a: float, b: float) -> float:
    """Exact area (m^2) of the flat footprint faces between u = a and u = b."""
    o3, a3 = np.array([*origin, 0.0]), np.array([*axis, 0.0])
    cv, cf = clip_plane(fv, ff, o3 + a * a3, a3)
    cv, cf = clip_plane(cv, cf, o3 + b * a3, -a3)
    return float(face_areas(cv, cf).sum()) if len(cf) else 0.0


def _sulcus(grid: np.ndarray, u0: float, u1: float) -> float:
    """Where a print with the toes attached ends: the narrowest raster column (``grid``
    (Nu, Nw), the main print) over 78-92 % of [u0, u1] when it is narrower than half the
    widest, else ``u1``."""
    width = grid.sum(1)
    rows = np.flatnonzero(width)
    width = width[rows[0]:rows[-1] + 1]
    n = len(width)
    k0, k1 = int(0.78 * n), max(int(0.92 * n), int(0.78 * n) + 1)
    k = k0 + int(np.argmin(width[k0:k1]))
    return u0 + (u1 - u0) * k / n if width[k] < 0.5 * width.max() else u1
