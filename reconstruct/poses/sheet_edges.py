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


def fit_poses(f: float, poses: list, edges: list[list], corners: np.ndarray, w: int, h: int, focal: bool = True,
              max_evals: int = 200):
    """Robust least squares over every view's (rvec, tvec) and, when ``focal``, the log
    focal length: (focal, [(rvec, tvec)]). At most ``max_evals`` evaluations of the
    residuals: the fits that reach it start from a wrong turn or focal length (photos_unseen
    s7030: 3,100-3,700 Jacobians each, scipy's default cap, two thirds of the time) and the
    residual checks after the fit leave them out anyway."""
    lead = 1 if focal else 0
    x0 = np.concatenate([[np.log(f)] if focal else []] + [np.concatenate(p) for p in poses])

    def unpack(x):
        fx = float(np.exp(x[0])) if focal else f
        return fx, [(x[lead + 6 * v:lead + 3 + 6 * v], x[lead + 3 + 6 * v:lead + 6 + 6 * v]) for v in range(len(edges))]

    stack = _stacked(edges)
    counts = np.bincount(stack[1], minlength=len(edges))  # edge points per view

    def residuals(x):
        fx, ps = unpack(x)
        return _distances(fx, ps, stack, corners, w, h)

    sparsity = lil_matrix((sum(counts), len(x0)), dtype=int)
    sparsity[:, :lead] = 1
    row = 0
    for v, n in enumerate(counts):
        sparsity[row:row + n, lead + 6 * v:lead + 6 + 6 * v] = 1
        row += n
    fit = least_squares(residuals, x0, jac_sparsity=sparsity, loss="soft_l1", f_scale=0.5, x_scale="jac",
                        max_nfev=max_evals)
    return unpack(fit.x)


def side_residuals(f: float, pose, edges: list, corners: np.ndarray, w: int, h: int) -> list:
    """Per side: signed pixel distances of its edge points from the projected side (None
    for a side not seen)."""
    r, out, at = _distances(f, [pose], _stacked([edges]), corners, w, h), [], 0
    for e in edges:
        out.append(None if e is None else r[at:at + len(e)])
        at += 0 if e is None else len(e)
    return out


def _stacked(edges: list[list]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every view's edge points end to end, view by view and side by side: points (N, 2),
    and the view (N,) and side (N,) each belongs to."""
    pts, view, side = [np.zeros((0, 2))], [np.zeros(0, int)], [np.zeros(0, int)]
    for v, sides in enumerate(edges):
        for i, e in enumerate(sides):
            if e is not None:
                pts.append(np.asarray(e, float))
                view.append(np.full(len(e), v))
                side.append(np.full(len(e), i))
    return np.concatenate(pts), np.concatenate(view), np.concatenate(side)


def _distances(f: float, poses: list, stack: tuple, corners: np.ndarray, w: int, h: int) -> np.ndarray:
    """(N,) signed pixel distances of the :func:`_stacked` points from their sides as each
    view's pose (rvec, tvec) projects them, all views at once."""
    R = np.stack([rotation(r) for r, _ in poses])
    X = np.einsum("kj,vij->vki", corners, R) + np.stack([np.asarray(t, float) for _, t in poses])[:, None]
    uv = f * X[..., :2] / np.maximum(X[..., 2:], 1e-6) + np.array([w / 2.0, h / 2.0])
    pts, view, side = stack
    a, b = uv[view, side], uv[view, (side + 1) % 4]
    d = (b - a) / np.maximum(np.linalg.norm(b - a, axis=1, keepdims=True), 1e-9)
    return (pts[:, 0] - a[:, 0]) * -d[:, 1] + (pts[:, 1] - a[:, 1]) * d[:, 0]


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
