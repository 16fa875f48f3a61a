"""The sheet's sides as a fit of camera poses: per side the signed pixel distances of its edge
points from the side projected by a pose, the robust joint fit of several views' poses and
their shared focal length, and how well a fit pins a camera's centre down.

Frames: the sheet's (metres, sheet at Z = 0); a pose is (rvec, tvec), sheet -> camera
(OpenCV); focal length ``f`` in pixels, principal point at the image centre (``w``, ``h``
pixels), no distortion; ``corners`` (4, 3) the sheet's corners in the order its sides run
(side i from corner i to i + 1).
"""
from __future__ import annotations

import cv2
import numpy as np
from scipy.optimize import least_squares
from scipy.sparse import lil_matrix


def centre_sigma(f: float, pose, edges: list, corners: np.ndarray, w: int, h: int) -> float:
    """One-sigma uncertainty (metres, root of the covariance's trace) of a view's camera
    centre, focal length held: residual variance times (J^T J)^-1, carried to the centre."""
    x0 = np.concatenate(pose)

    def res(x):
        return seen(side_residuals(f, (x[:3], x[3:]), edges, corners, w, h))

    def centre(x):
        return -rotation(x[:3]).T @ x[3:]

    r0, c0, step = res(x0), centre(x0), 1e-6
    J, Jc = np.zeros((len(r0), 6)), np.zeros((3, 6))
    for k in range(6):
        x = x0.copy()
        x[k] += step
        J[:, k], Jc[:, k] = (res(x) - r0) / step, (centre(x) - c0) / step
    cov = (r0 @ r0 / max(len(r0) - 6, 1)) * np.linalg.pinv(J.T @ J)
    return float(np.sqrt(np.trace(Jc @ cov @ Jc.T)))


def fit_poses(f: float, poses: list, edges: list[list], corners: np.ndarray, w: int, h: int, focal: bool = True):
    """Robust least squares over every view's (rvec, tvec) and, when ``focal``, the log
    focal length: (focal, [(rvec, tvec)])."""
    lead = 1 if focal else 0
    x0 = np.concatenate([[np.log(f)] if focal else []] + [np.concatenate(p) for p in poses])
    counts = [sum(len(e) for e in view if e is not None) for view in edges]

    def unpack(x):
        fx = float(np.exp(x[0])) if focal else f
        return fx, [(x[lead + 6 * v:lead + 3 + 6 * v], x[lead + 3 + 6 * v:lead + 6 + 6 * v]) for v in range(len(edges))]

    def residuals(x):
        fx, ps = unpack(x)
        return np.concatenate([seen(side_residuals(fx, p, view, corners, w, h)) for p, view in zip(ps, edges)])

    sparsity = lil_matrix((sum(counts), len(x0)), dtype=int)
    sparsity[:, :lead] = 1
    row = 0
    for v, n in enumerate(counts):
        sparsity[row:row + n, lead + 6 * v:lead + 6 + 6 * v] = 1
        row += n
    fit = least_squares(residuals, x0, jac_sparsity=sparsity, loss="soft_l1", f_scale=0.5, x_scale="jac")
    return unpack(fit.x)


def side_residuals(f: float, pose, edges: list, corners: np.ndarray, w: int, h: int) -> list:
    """Per side: signed pixel distances of its edge points from the projected side (None
    for a side not seen)."""
    rvec, tvec = pose
    X = corners @ rotation(rvec).T + tvec
    z = np.maximum(X[:, 2], 1e-6)
    uv = f * X[:, :2] / z[:, None] + np.array([w / 2.0, h / 2.0])
    out = []
    for i, e in enumerate(edges):
        if e is None:
            out.append(None)
            continue
        a, b = uv[i], uv[(i + 1) % 4]
        d = (b - a) / max(np.linalg.norm(b - a), 1e-9)
        out.append((e - a) @ np.array([-d[1], d[0]]))
    return out


def seen(res: list) -> np.ndarray:
    """The residuals of the sides seen (:func:`side_residuals`), end to end."""
    return np.concatenate([e for e in res if e is not None])


def rms(res: list) -> float:
    """RMS (pixels) of the sides seen."""
    r = seen(res)
    return float(np.sqrt(np.mean(r ** 2)))


def rotation(rvec: np.ndarray) -> np.ndarray:
    """(3, 3) rotation of an axis-angle vector (3,)."""
    return cv2.Rodrigues(np.asarray(rvec, np.float64).reshape(3, 1))[0]
