"""Pinhole cameras in the OpenCV / COLMAP convention.

Frames and units (see ``docs/conventions.md``):

* world: metres, Z up, floor at Z = 0;
* camera: ``x_cam = R @ x_world + t`` (world-to-camera), +X right, +Y down, +Z forward;
* pixels: continuous coordinates with the top-left image corner at (0, 0), so the centre
  of pixel (row i, col j) is (j + 0.5, i + 0.5).

Blender's camera frame (+Y up, looking down -Z, stored camera-to-world) is converted only
by :func:`opencv_from_blender` and :func:`blender_from_opencv`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# Flip between OpenCV (+Y down, +Z forward) and Blender/OpenGL (+Y up, -Z forward) camera axes.
_CV_FROM_GL = np.diag([1.0, -1.0, -1.0])


def _as_matrix(a, shape: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.asarray(a, dtype=np.float64)
    if arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def intrinsics(f: float, width: int, height: int, cx: float | None = None,
               cy: float | None = None, fy: float | None = None) -> np.ndarray:
    """K (3, 3) in pixels; the principal point defaults to the image centre (W/2, H/2)."""
    cx = width / 2.0 if cx is None else cx
    cy = height / 2.0 if cy is None else cy
    fy = f if fy is None else fy
    return np.array([[f, 0.0, cx], [0.0, fy, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True)
class Camera:
    """A calibrated pinhole view.

    Attributes:
        K: (3, 3) intrinsics in pixels.
        R: (3, 3) world-to-camera rotation (OpenCV).
        t: (3,) world-to-camera translation in metres.
        width, height: image size in pixels.
        name: view name (file stem of its image).
    """

    K: np.ndarray
    R: np.ndarray
    t: np.ndarray
    width: int
    height: int
    name: str = field(default="")

    def __post_init__(self):
        object.__setattr__(self, "K", _as_matrix(self.K, (3, 3), "K"))
        object.__setattr__(self, "R", _as_matrix(self.R, (3, 3), "R"))
        object.__setattr__(self, "t", _as_matrix(self.t, (3,), "t"))
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ValueError(f"image size must be positive, got {self.width}x{self.height}")
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        if not np.allclose(self.R @ self.R.T, np.eye(3), atol=1e-6) or np.linalg.det(self.R) < 0:
            raise ValueError("R must be a proper rotation matrix")

    # ---- geometry -------------------------------------------------------------------
    @property
    def center(self) -> np.ndarray:
        """(3,) camera centre in world coordinates."""
        return -self.R.T @ self.t

    @property
    def P(self) -> np.ndarray:
        """(3, 4) projection matrix K [R | t]."""
        return self.K @ np.concatenate([self.R, self.t[:, None]], axis=1)

    def world_to_camera(self, X: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (N, 3) camera-frame points."""
        return np.asarray(X, dtype=np.float64) @ self.R.T + self.t

    def project(self, X: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) world points -> ((N, 2) pixel coordinates, (N,) depth along +Z)."""
        Xc = self.world_to_camera(X)
        z = Xc[:, 2]
        uvw = Xc @ self.K.T
        with np.errstate(divide="ignore", invalid="ignore"):
            uv = uvw[:, :2] / uvw[:, 2:3]
        return uv, z

    def unproject(self, uv: np.ndarray, depth: np.ndarray) -> np.ndarray:
        """(N, 2) pixels and (N,) planar depth -> (N, 3) world points."""
        uv = np.asarray(uv, dtype=np.float64)
        rays = self.pixel_rays_camera(uv)
        Xc = rays * np.asarray(depth, dtype=np.float64)[:, None]
        return (Xc - self.t) @ self.R

    def pixel_rays_camera(self, uv: np.ndarray) -> np.ndarray:
        """(N, 2) pixels -> (N, 3) camera-frame ray directions with z = 1."""
        uv1 = np.concatenate([uv, np.ones((len(uv), 1))], axis=1)
        return uv1 @ np.linalg.inv(self.K).T

    def pixel_centers(self) -> np.ndarray:
        """(H*W, 2) pixel-centre coordinates in row-major order (row i, col j) -> (j+.5, i+.5)."""
        jj, ii = np.meshgrid(np.arange(self.width), np.arange(self.height))
        return np.stack([jj.ravel() + 0.5, ii.ravel() + 0.5], axis=1)

    def rays(self) -> tuple[np.ndarray, np.ndarray]:
        """World rays through every pixel centre: origins (H*W, 3), unit directions (H*W, 3)."""
        d_cam = self.pixel_rays_camera(self.pixel_centers())
        d = d_cam @ self.R
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        return np.broadcast_to(self.center, d.shape).copy(), d

    # ---- construction and serialisation -------------------------------------------------
    @staticmethod
    def look_at(eye, target, K: np.ndarray, width: int, height: int, up=(0.0, 0.0, 1.0),
                roll: float = 0.0, name: str = "") -> "Camera":
        """Camera at ``eye`` looking at ``target``; image-up follows world ``up``; ``roll`` in
        radians turns the image clockwise about the optical axis."""
        R = look_at_rotation(eye, target, up, roll)
        eye = np.asarray(eye, dtype=np.float64)
        return Camera(K=K, R=R, t=-R @ eye, width=width, height=height, name=name)

    def to_dict(self) -> dict:
        """The ``cameras.json`` view record (without the image path)."""
        return {"name": self.name, "width": self.width, "height": self.height,
                "K": self.K.tolist(), "R": self.R.tolist(), "t": self.t.tolist()}

    @staticmethod
    def from_dict(d: dict) -> "Camera":
        missing = [k for k in ("K", "R", "t", "width", "height") if k not in d]
        if missing:
            raise ValueError(f"camera record {d.get('name', '?')!r} lacks {missing}")
        return Camera(K=d["K"], R=d["R"], t=d["t"], width=d["width"], height=d["height"],
                      name=str(d.get("name", "")))

    def scaled(self, factor: float) -> "Camera":
        """The same view at an image size scaled by ``factor`` (pixel-centre exact)."""
        S = np.diag([factor, factor, 1.0])
        return Camera(K=S @ self.K, R=self.R, t=self.t, width=round(self.width * factor),
                      height=round(self.height * factor), name=self.name)


def look_at_rotation(eye, target, up=(0.0, 0.0, 1.0), roll: float = 0.0) -> np.ndarray:
    """World-to-camera rotation (OpenCV) of a camera at ``eye`` looking at ``target``."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = target - eye
    if np.linalg.norm(z) < 1e-12:
        raise ValueError("eye and target coincide")
    z /= np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-9:  # looking straight along `up`: pick any image-right
        x = np.cross(z, [0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    c, s = np.cos(roll), np.sin(roll)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ R


def opencv_from_blender(matrix_world) -> tuple[np.ndarray, np.ndarray]:
    """Blender camera-to-world (4, 4) (+Y up, -Z forward, no scale) -> OpenCV (R, t)."""
    M = _as_matrix(matrix_world, (4, 4), "matrix_world")
    R_c2w_gl = M[:3, :3]
    R = _CV_FROM_GL @ R_c2w_gl.T
    t = -R @ M[:3, 3]
    return R, t


def blender_from_opencv(R, t) -> np.ndarray:
    """OpenCV world-to-camera (R, t) -> Blender camera-to-world (4, 4)."""
    R = _as_matrix(R, (3, 3), "R")
    t = _as_matrix(t, (3,), "t")
    M = np.eye(4)
    M[:3, :3] = R.T @ _CV_FROM_GL
    M[:3, 3] = -R.T @ t
    return M


def normals_cv_from_blender_world(n_world: np.ndarray, R: np.ndarray) -> np.ndarray:
    """World-space normals (..., 3) (Blender's Normal pass) -> OpenCV camera-frame normals."""
    return np.asarray(n_world) @ np.asarray(R).T


def blender_lens_mm(K: np.ndarray, width: int, sensor_width_mm: float = 36.0) -> float:
    """Focal length in mm for Blender with ``sensor_fit='HORIZONTAL'`` (fx == fy assumed)."""
    return float(K[0, 0]) * sensor_width_mm / width


def blender_shift(K: np.ndarray, width: int, height: int) -> tuple[float, float]:
    """Blender ``shift_x, shift_y`` for the principal point of K, with ``sensor_fit='HORIZONTAL'``.

    Shifts are fractions of the image width (the fitted side): ``cx = W/2 - shift_x * W`` and
    ``cy = H/2 + shift_y * W`` (a positive shift_x moves the frame right, so the scene and cx
    move left). Checked against a Cycles render (tests/test_camera.py, Blender tier).
    """
    K = np.asarray(K, dtype=np.float64)
    return float((width / 2.0 - K[0, 2]) / width), float((K[1, 2] - height / 2.0) / width)
