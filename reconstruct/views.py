"""Per-view inputs of reconstruction: a camera plus its label or prediction maps.

A :class:`View` holds, for one calibrated image of H x W pixels:
``mask`` (H, W) bool foot pixels, ``toc`` (H, W, 3) TOC in [0, 1]^3, ``normal`` (H, W, 3)
unit normals in the OpenCV camera frame (facing the camera), and optionally ``toc_std``
(H, W, 3) predicted TOC standard deviations (TOC units) and ``paper`` (H, W) the predicted
probability that a pixel is the sheet of paper under the foot (the predictor's paper head).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from foot.geometry.camera import Camera


class InputError(ValueError):
    """Bad reconstruction input (the message names the view or file and the reason)."""


@dataclass(frozen=True)
class View:
    """One calibrated view (see module doc for shapes and frames)."""

    camera: Camera
    mask: np.ndarray
    toc: np.ndarray
    normal: np.ndarray
    toc_std: np.ndarray | None = None
    left: float | None = None
    """The predicted probability of a left foot, averaged over the mask (None: no ``left`` map)."""
    paper: np.ndarray | None = None
    """(H, W) float32 probability that the pixel is the sheet under the foot (None: no map)."""

    @property
    def name(self) -> str:
        return self.camera.name


def view_from_maps(camera: Camera, maps: dict, mask_threshold: float = 0.5,
                   source: str = "") -> View:
    """Validate EXR maps (see :mod:`foot.io.exr`) of one view and build a :class:`View`.

    Raises :class:`InputError` naming the view for missing maps, sizes that disagree with
    the camera, NaN values or TOCs outside [0, 1] on the foot.
    """
    where = f"view {camera.name!r}" + (f" ({source})" if source else "")
    for key in ("mask", "toc", "normal"):
        if key not in maps:
            raise InputError(f"{where}: map {key!r} missing (have {sorted(maps)})")
    hw = (camera.height, camera.width)
    for key in ("mask", "toc", "normal", "toc_std", "paper"):
        if key in maps and maps[key].shape[:2] != hw:
            raise InputError(f"{where}: {key} is {maps[key].shape[1]}x{maps[key].shape[0]} "
                             f"pixels but the camera says {camera.width}x{camera.height}")
    raw_mask = np.asarray(maps["mask"], dtype=np.float32)
    if not np.all(np.isfinite(raw_mask)):
        raise InputError(f"{where}: mask contains NaN or inf")
    mask = raw_mask >= mask_threshold
    toc = np.asarray(maps["toc"], dtype=np.float32)
    normal = np.asarray(maps["normal"], dtype=np.float32)
    std = maps.get("toc_std")
    for key, arr in (("toc", toc), ("normal", normal), ("toc_std", std)):
        if arr is not None and not np.all(np.isfinite(arr[mask])):
            raise InputError(f"{where}: {key} contains NaN or inf on the foot")
    if mask.any():
        lo, hi = float(toc[mask].min()), float(toc[mask].max())
        if lo < -1e-3 or hi > 1.0 + 1e-3:
            raise InputError(f"{where}: TOC values out of range [0, 1] on the foot "
                             f"(min {lo:.4g}, max {hi:.4g})")
    if std is not None:
        std = np.asarray(std, dtype=np.float32)
        if mask.any() and float(std[mask].min()) < 0:
            raise InputError(f"{where}: negative toc_std")
    left = maps.get("left")
    p_left = float(np.mean(left[mask])) if left is not None and mask.any() else None
    paper = maps.get("paper")
    if paper is not None:
        paper = np.asarray(paper, dtype=np.float32)
        if not np.all(np.isfinite(paper)):
            raise InputError(f"{where}: paper contains NaN or inf")
    return View(camera=camera, mask=mask, toc=toc, normal=normal, toc_std=std, left=p_left, paper=paper)


def usable_views(views: list[View], min_views: int = 2) -> list[View]:
    """Drop all-background views with a warning; raise when fewer than ``min_views`` remain."""
    kept = []
    for v in views:
        if not v.mask.any():
            warnings.warn(f"view {v.name!r}: no foot pixels, skipped", stacklevel=2)
            continue
        kept.append(v)
    if len(kept) < min_views:
        raise InputError(f"need at least {min_views} views with foot pixels, got {len(kept)} "
                         f"(of {len(views)}: {[v.name for v in views]})")
    return kept


def interior(mask: np.ndarray, erode: int) -> np.ndarray:
    """(H, W) bool -> foot pixels whose (2*erode+1)^2 neighbourhood is foot and inside the image."""
    m = np.asarray(mask, dtype=bool).copy()
    if erode <= 0:
        return m
    m[:erode], m[-erode:], m[:, :erode], m[:, -erode:] = False, False, False, False
    return ndimage.binary_erosion(m, structure=np.ones((3, 3), bool), iterations=erode,
                                  border_value=0)


def azimuths(cameras: list[Camera], center: np.ndarray | None = None) -> np.ndarray:
    """(V,) azimuth (radians, about world +Z) of each camera centre around ``center``.

    ``center`` defaults to the point nearest to all optical axes (least squares).
    """
    C = np.stack([c.center for c in cameras])
    if center is None:
        center = axes_center(cameras)
    d = C - center
    return np.arctan2(d[:, 1], d[:, 0])


def axes_center(cameras: list[Camera]) -> np.ndarray:
    """(3,) least-squares point closest to every camera's optical axis (world, metres)."""
    A = np.zeros((3, 3))
    b = np.zeros(3)
    for c in cameras:
        d = c.R[2]  # optical axis in world
        M = np.eye(3) - np.outer(d, d)
        A += M
        b += M @ c.center
    return np.linalg.lstsq(A, b, rcond=None)[0]


def spread_views(cameras: list[Camera], n: int) -> list[int]:
    """Indices of ``n`` cameras spread evenly in azimuth around the foot (sorted, stable).

    Picks, for each of n evenly spaced target angles starting at the first camera's
    azimuth, the nearest unused camera.
    """
    V = len(cameras)
    if n <= 0 or n >= V:
        return list(range(V))
    az = azimuths(cameras)
    chosen: list[int] = []
    for k in range(n):
        target = az[0] + 2 * np.pi * k / n
        diff = np.abs(np.angle(np.exp(1j * (az - target))))
        diff[chosen] = np.inf
        chosen.append(int(np.argmin(diff)))
    return sorted(chosen)
