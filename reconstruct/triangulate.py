"""Batched multi-view triangulation: linear DLT (SVD) plus Gauss-Newton on reprojection error.

Tracks are given as ``uv`` (M, V, 2) pixel coordinates with ``valid`` (M, V) flags over V
cameras; every operation is vectorised over all M tracks at once (no Python loop over points).
"""
from __future__ import annotations

import numpy as np

from foot.camera import Camera


def _stack(cameras: list[Camera]):
    K = np.stack([c.K for c in cameras])  # (V, 3, 3)
    Rt = np.stack([np.concatenate([c.R, c.t[:, None]], 1) for c in cameras])  # (V, 3, 4)
    return K, Rt


def _to_cam(X: np.ndarray, Rt: np.ndarray) -> np.ndarray:
    """(M, 3) world points -> (M, V, 3) camera-frame points for stacked (V, 3, 4) [R | t]."""
    V = len(Rt)
    return (X @ Rt[:, :, :3].reshape(3 * V, 3).T).reshape(len(X), V, 3) + Rt[None, :, :, 3]


def dlt(uv: np.ndarray, valid: np.ndarray, cameras: list[Camera], homogeneous: bool = False) -> np.ndarray:
    """Linear multi-view triangulation (DLT).

    Each view contributes the rows x P3 - P1 and y P3 - P2 in normalised image coordinates
    (K^-1 applied), each row scaled to unit norm; unobserved views contribute zero rows.
    The homogeneous solution is the smallest eigenvector of A^T A (= the SVD's smallest right
    singular vector); the default fixes w = 1 and solves the 3x3 normal equations, which is
    exact on noiseless data, 10x faster, and is polished by :func:`refine` anyway.

    Args:
        uv: (M, V, 2) pixels (anything where ``valid`` is False).
        valid: (M, V) bool; every track needs >= 2 views.
        cameras: V cameras.
    Returns:
        (M, 3) world points, metres.
    """
    K, Rt = _stack(cameras)
    Kinv = np.linalg.inv(K)
    uv = np.where(valid[..., None], uv, 0.0)
    x = (np.einsum("vij,mvj->mvi", Kinv[:, :2, :2], uv, optimize=True)
         + Kinv[None, :, :2, 2])  # (M, V, 2) normalised coordinates
    A = np.concatenate([x[..., 0:1] * Rt[None, :, 2] - Rt[None, :, 0],
                        x[..., 1:2] * Rt[None, :, 2] - Rt[None, :, 1]], axis=1)  # (M, 2V, 4)
    norm = np.sqrt(A[..., 0] ** 2 + A[..., 1] ** 2 + A[..., 2] ** 2 + A[..., 3] ** 2)
    A *= (np.concatenate([valid, valid], axis=1) / np.maximum(norm, 1e-12))[..., None]
    AtA = np.matmul(A.transpose(0, 2, 1), A)
    if homogeneous:
        _, vec = np.linalg.eigh(AtA)
        Xh = vec[:, :, 0]
        return Xh[:, :3] / Xh[:, 3:4]
    return np.linalg.solve(AtA[:, :3, :3], -AtA[:, :3, 3:])[..., 0]


def project_all(X: np.ndarray, cameras: list[Camera]) -> tuple[np.ndarray, np.ndarray]:
    """(M, 3) world points -> pixels (M, V, 2) and depths (M, V) in every camera."""
    K, Rt = _stack(cameras)
    Xc = _to_cam(X, Rt)
    z = Xc[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        x, y = Xc[..., 0] / z, Xc[..., 1] / z
    u = K[None, :, 0, 0] * x + K[None, :, 0, 1] * y + K[None, :, 0, 2]
    v = K[None, :, 1, 1] * y + K[None, :, 1, 2]
    return np.stack([u, v], -1), z


def reprojection_errors(X: np.ndarray, uv: np.ndarray, valid: np.ndarray,
                        cameras: list[Camera]) -> np.ndarray:
    """(M, V) pixel distance between projected ``X`` and ``uv`` (NaN where not valid)."""
    proj, z = project_all(X, cameras)
    with np.errstate(invalid="ignore"):
        err = np.linalg.norm(proj - uv, axis=-1)
    err[z <= 0] = np.inf
    return np.where(valid, err, np.nan)


def refine(X: np.ndarray, uv: np.ndarray, valid: np.ndarray, cameras: list[Camera],
           iters: int = 2) -> np.ndarray:
    """Gauss-Newton steps on the summed squared reprojection error of each track.

    Args/returns as :func:`dlt`; ``X`` (M, 3) is the start. A step is kept only where it
    lowers the error. Cameras have zero skew (K[0, 1] = 0 is assumed in the Jacobian).
    """
    K, Rt = _stack(cameras)
    R = Rt[:, :, :3]
    w = valid.astype(np.float64)
    uvz = np.where(valid[..., None], uv, 0.0)
    f = np.stack([K[:, 0, 0], K[:, 1, 1]], -1)[None]  # (1, V, 2)

    def residual(P):
        proj, z = project_all(P, cameras)
        return (proj - uvz) * w[..., None], z

    r, _ = residual(X)
    c0 = np.square(r).sum((1, 2))
    for _ in range(iters):
        Xc = _to_cam(X, Rt)  # (M, V, 3)
        iz = 1.0 / Xc[..., 2:3]
        # d(u, v)/d(X) = f * (R_k - (Xc_k / z) R_2) / z, zero for unobserved views
        J = np.concatenate([(R[None, :, k] - Xc[..., k:k + 1] * iz * R[None, :, 2])
                            * (iz * f[..., k:k + 1] * w[..., None]) for k in range(2)], 1)
        rr = np.concatenate([r[..., 0], r[..., 1]], 1)[..., None]  # (M, 2V, 1)
        Jt = J.transpose(0, 2, 1)
        JtJ = np.matmul(Jt, J) + 1e-9 * np.eye(3)
        Jtr = np.matmul(Jt, rr)[..., 0]
        Xn = X - np.linalg.solve(JtJ, Jtr[..., None])[..., 0]
        rn, zn = residual(Xn)
        c1 = np.square(rn).sum((1, 2))
        better = np.isfinite(c1) & (c1 < c0) & np.all((zn > 0) | ~valid, 1)
        X = np.where(better[:, None], Xn, X)
        r = np.where(better[:, None, None], rn, r)
        c0 = np.where(better, c1, c0)
    return X


def triangulate(uv: np.ndarray, valid: np.ndarray, cameras: list[Camera],
                refine_iters: int = 2) -> np.ndarray:
    """DLT then ``refine_iters`` Gauss-Newton steps -> (M, 3) world points (metres)."""
    if uv.ndim != 3 or uv.shape[1] != len(cameras) or valid.shape != uv.shape[:2]:
        raise ValueError(f"uv must be (M, {len(cameras)}, 2) with valid (M, V); got {uv.shape}, {valid.shape}")
    if len(uv) and valid.sum(1).min() < 2:
        raise ValueError("every track needs at least 2 observed views")
    if len(uv) == 0:
        return np.zeros((0, 3))
    X = dlt(uv, valid, cameras)
    return refine(X, uv, valid, cameras, refine_iters) if refine_iters > 0 else X
