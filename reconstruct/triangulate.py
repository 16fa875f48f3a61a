"""Batched multi-view triangulation: linear DLT plus Gauss-Newton on reprojection error.

Tracks are given as ``uv`` (M, V, 2) pixel coordinates with ``valid`` (M, V) flags over V
cameras. Per-track sums are accumulated view by view over the tracks each view observes
(a loop over the V views, vectorised over points): the work is proportional to the number
of observations, with no Python loop over points.
"""
from __future__ import annotations

import numpy as np

from foot.geometry.camera import Camera


def _per_view(valid: np.ndarray):
    """For each view v: the indices (n_v,) of the tracks observed in it."""
    return [np.nonzero(valid[:, v])[0] for v in range(valid.shape[1])]


def _sym_sum(ids: list, parts: list, M: int, n: int) -> np.ndarray:
    """Per-track sums of symmetric n x n outer products: ``parts`` are (k, n) row blocks whose
    rows belong to tracks ``ids`` (k,); returns (M, n, n) = sum over rows of a a^T."""
    ids = np.concatenate(ids)
    A = np.concatenate(parts)
    out = np.empty((M, n, n))
    for i in range(n):
        for j in range(i, n):
            out[:, i, j] = out[:, j, i] = np.bincount(ids, A[:, i] * A[:, j], minlength=M)
    return out


def dlt(uv: np.ndarray, valid: np.ndarray, cameras: list[Camera], homogeneous: bool = False) -> np.ndarray:
    """Linear multi-view triangulation (DLT).

    Each view contributes the rows x P3 - P1 and y P3 - P2 in normalised image coordinates
    (K^-1 applied), each row scaled to unit norm. The homogeneous solution is the smallest
    eigenvector of A^T A (= the SVD's smallest right singular vector of A); the default fixes
    w = 1 and solves the 3x3 normal equations, which is exact on noiseless data, faster, and
    is polished by :func:`refine` anyway. A^T A is accumulated over the observations with
    ``np.bincount``, so the work is proportional to the number of observations.

    Args:
        uv: (M, V, 2) pixels (anything where ``valid`` is False).
        valid: (M, V) bool; every track needs >= 2 views.
        cameras: V cameras.
    Returns:
        (M, 3) world points, metres.
    """
    ids, rows = [], []
    for v, (cam, idx) in enumerate(zip(cameras, _per_view(valid))):
        Kinv = np.linalg.inv(cam.K)
        P = np.concatenate([cam.R, cam.t[:, None]], 1)
        x = uv[idx, v] @ Kinv[:2, :2].T + Kinv[:2, 2]  # (n, 2) normalised coordinates
        for k in range(2):
            row = x[:, k:k + 1] * P[2] - P[k]  # (n, 4)
            rows.append(row / np.sqrt(np.square(row).sum(1, keepdims=True)))
            ids.append(idx)
    AtA = _sym_sum(ids, rows, len(uv), 4)
    if homogeneous:
        _, vec = np.linalg.eigh(AtA)
        Xh = vec[:, :, 0]
        return Xh[:, :3] / Xh[:, 3:4]
    return np.linalg.solve(AtA[:, :3, :3], -AtA[:, :3, 3:])[..., 0]




def reprojection_errors(X: np.ndarray, uv: np.ndarray, valid: np.ndarray,
                        cameras: list[Camera]) -> np.ndarray:
    """(M, V) pixel distance between projected ``X`` and ``uv`` (NaN where not valid; inf
    where the point is behind the camera)."""
    out = np.full(valid.shape, np.nan)
    for v, (cam, idx) in enumerate(zip(cameras, _per_view(valid))):
        proj, z = cam.project(X[idx])
        err = np.sqrt(np.square(proj - uv[idx, v]).sum(1))
        err[~(z > 0)] = np.inf
        out[idx, v] = err
    return out


def _normal_equations(X, uv, cameras, per_view, weights=None):
    """Gauss-Newton normal equations of the (weighted) reprojection error: JtWJ (M, 3, 3),
    JtWr (M, 3), cost (M,) (inf where a point is behind one of its cameras). Zero skew
    assumed; ``weights`` (M, V) or None (all 1)."""
    M = len(X)
    ids, rows, rhs, cost_ids, costs = [], [], [], [], []
    for v, (cam, idx) in enumerate(zip(cameras, per_view)):
        Xc = X[idx] @ cam.R.T + cam.t
        iz = 1.0 / Xc[:, 2:3]
        proj = (Xc[:, :2] * iz) @ cam.K[:2, :2].T + cam.K[:2, 2]
        r = proj - uv[idx, v]
        w = np.ones((len(idx), 1)) if weights is None else weights[idx, v][:, None]
        costs.append(np.where(Xc[:, 2] > 0, w[:, 0] * np.square(r).sum(1), np.inf))
        cost_ids.append(idx)
        for k in range(2):
            Jk = (cam.R[k] - Xc[:, k:k + 1] * iz * cam.R[2]) * (cam.K[k, k] * iz)  # (n, 3)
            rows.append(Jk * np.sqrt(w))
            rhs.append(Jk * r[:, k:k + 1] * w)
            ids.append(idx)
    JtJ = _sym_sum(ids, rows, M, 3)
    flat_ids, g = np.concatenate(ids), np.concatenate(rhs)
    Jtr = np.stack([np.bincount(flat_ids, g[:, i], minlength=M) for i in range(3)], 1)
    cost = np.bincount(np.concatenate(cost_ids), np.concatenate(costs), minlength=M)
    return JtJ, Jtr, np.nan_to_num(cost, nan=np.inf)


def refine(X: np.ndarray, uv: np.ndarray, valid: np.ndarray, cameras: list[Camera],
           iters: int = 2, weights: np.ndarray | None = None) -> np.ndarray:
    """Gauss-Newton steps on the summed squared reprojection error of each track, each
    observation weighted by ``weights`` (M, V) (None: equal; e.g. inverse variances).

    Args/returns as :func:`dlt`; ``X`` (M, 3) is the start. A step is kept only where it
    lowers the error and keeps the point in front of its cameras.
    """
    per_view = _per_view(valid)
    JtJ, Jtr, c0 = _normal_equations(X, uv, cameras, per_view, weights)
    for _ in range(iters):
        Xn = X.copy()
        ok = np.isfinite(JtJ).all((1, 2)) & np.isfinite(Jtr).all(1)  # a point at a camera's centre: no step
        damp = 1e-9 * (np.trace(JtJ[ok], axis1=1, axis2=2) / 3 + 1.0)  # relative: JtJ may be ~1e20 there
        Xn[ok] = X[ok] - np.linalg.solve(JtJ[ok] + damp[:, None, None] * np.eye(3), Jtr[ok][..., None])[..., 0]
        JtJ1, Jtr1, c1 = _normal_equations(Xn, uv, cameras, per_view, weights)
        better = c1 < c0
        X = np.where(better[:, None], Xn, X)
        c0 = np.where(better, c1, c0)
        JtJ = np.where(better[:, None, None], JtJ1, JtJ)
        Jtr = np.where(better[:, None], Jtr1, Jtr)
    return X


def triangulate(uv: np.ndarray, valid: np.ndarray, cameras: list[Camera],
                refine_iters: int = 2, weights: np.ndarray | None = None) -> np.ndarray:
    """DLT then ``refine_iters`` Gauss-Newton steps (observations weighted by ``weights``
    (M, V), None = equal) -> (M, 3) world points (metres)."""
    if uv.ndim != 3 or uv.shape[1] != len(cameras) or valid.shape != uv.shape[:2]:
        raise ValueError(f"uv must be (M, {len(cameras)}, 2) with valid (M, V); got {uv.shape}, {valid.shape}")
    if len(uv) and valid.sum(1).min() < 2:
        raise ValueError("every track needs at least 2 observed views")
    if len(uv) == 0:
        return np.zeros((0, 3))
    X = dlt(uv, valid, cameras)
    return refine(X, uv, valid, cameras, refine_iters, weights) if refine_iters > 0 else X
