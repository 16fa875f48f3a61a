"""Lens distortion of COLMAP's camera models, and undistortion onto the pinhole camera.

A COLMAP camera (SIMPLE_RADIAL, RADIAL, OPENCV) maps normalised pinhole coordinates
``x = K^-1 [u, v, 1]`` to distorted ones ``x_d`` (COLMAP's own formulas)::

    r2 = x^2 + y^2,  radial = k1 r2 + k2 r2^2
    x_d = x (1 + radial) + 2 p1 x y + p2 (r2 + 2 x^2)
    y_d = y (1 + radial) + p1 (r2 + 2 y^2) + 2 p2 x y

and then to pixels with the same K. The project works with pinhole cameras only: a scene
with distortion is undistorted where it is read (:class:`foot.scene.folder.Scene`), onto the same
K and image size, so every later stage sees pinhole pixels. Pixel convention as everywhere:
the centre of pixel (row i, col j) is (j + 0.5, i + 0.5).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import map_coordinates

from foot.geometry.camera import Camera


@dataclass(frozen=True)
class Distortion:
    """Radial (k1, k2) and tangential (p1, p2) coefficients; all zero = a pinhole camera."""
    k1: float = 0.0
    k2: float = 0.0
    p1: float = 0.0
    p2: float = 0.0

    @property
    def is_identity(self) -> bool:
        return self.k1 == self.k2 == self.p1 == self.p2 == 0.0

    def apply(self, xy: np.ndarray) -> np.ndarray:
        """(N, 2) normalised pinhole coordinates -> (N, 2) distorted normalised coordinates."""
        x, y = xy[:, 0], xy[:, 1]
        r2 = x * x + y * y
        radial = 1.0 + self.k1 * r2 + self.k2 * r2 * r2
        xd = x * radial + 2 * self.p1 * x * y + self.p2 * (r2 + 2 * x * x)
        yd = y * radial + self.p1 * (r2 + 2 * y * y) + 2 * self.p2 * x * y
        return np.stack([xd, yd], axis=1)

    def remove(self, xy_d: np.ndarray, iters: int = 30) -> np.ndarray:
        """Inverse of :meth:`apply` by fixed-point iteration (exact to ~1e-12 for phone lenses)."""
        xy = np.array(xy_d, dtype=np.float64)
        for _ in range(iters):
            xy = xy + (xy_d - self.apply(xy))
        return xy


def distorted_pixels(cam: Camera, dist: Distortion, uv: np.ndarray) -> np.ndarray:
    """(N, 2) pinhole pixels of ``cam`` -> (N, 2) pixels of the distorted capture."""
    K = cam.K
    xy = np.stack([(uv[:, 0] - K[0, 2]) / K[0, 0], (uv[:, 1] - K[1, 2]) / K[1, 1]], axis=1)
    d = dist.apply(xy)
    return np.stack([d[:, 0] * K[0, 0] + K[0, 2], d[:, 1] * K[1, 1] + K[1, 2]], axis=1)


def pinhole_pixels(cam: Camera, dist: Distortion, uv_d: np.ndarray) -> np.ndarray:
    """(N, 2) pixels of the distorted capture -> (N, 2) pinhole pixels (inverse of the above)."""
    K = cam.K
    xy_d = np.stack([(uv_d[:, 0] - K[0, 2]) / K[0, 0], (uv_d[:, 1] - K[1, 2]) / K[1, 1]], axis=1)
    xy = dist.remove(xy_d)
    return np.stack([xy[:, 0] * K[0, 0] + K[0, 2], xy[:, 1] * K[1, 1] + K[1, 2]], axis=1)


def resample(image: np.ndarray, uv: np.ndarray, nearest: bool) -> np.ndarray:
    """``image`` (H, W[, C]) sampled at pixel coordinates ``uv`` (h, w, 2) (0 outside);
    nearest for label maps (exact values, no blending at silhouettes), bilinear for images."""
    img = np.asarray(image)
    planes = img.reshape(img.shape[:2] + (-1,))
    coords = np.stack([uv[..., 1] - 0.5, uv[..., 0] - 0.5])  # (row, col) of pixel centres
    out = np.stack([map_coordinates(planes[..., c].astype(np.float64), coords, order=0 if nearest else 1,
                                    mode="constant", cval=0.0) for c in range(planes.shape[-1])], axis=-1)
    out = out.reshape(uv.shape[:2] + img.shape[2:])
    if np.issubdtype(img.dtype, np.integer):
        return np.clip(np.round(out), np.iinfo(img.dtype).min, np.iinfo(img.dtype).max).astype(img.dtype)
    return out.astype(img.dtype)


def undistort(image: np.ndarray, cam: Camera, dist: Distortion, nearest: bool = False) -> np.ndarray:
    """The capture ``image`` (H, W[, C]) of a distorted camera as ``cam``'s pinhole image
    (same K, same size)."""
    if dist.is_identity:
        return image
    uv = cam.pixel_centers().reshape(-1, 2)
    src = distorted_pixels(cam, dist, uv).reshape(cam.height, cam.width, 2)
    return resample(image, src, nearest)


def distort(image: np.ndarray, cam: Camera, dist: Distortion, nearest: bool = False) -> np.ndarray:
    """A pinhole image of ``cam`` as the distorted camera would have captured it (tests,
    synthetic scenes): the inverse of :func:`undistort`."""
    if dist.is_identity:
        return image
    uv_d = cam.pixel_centers().reshape(-1, 2)
    src = pinhole_pixels(cam, dist, uv_d).reshape(cam.height, cam.width, 2)
    return resample(image, src, nearest)
