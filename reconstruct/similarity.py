"""Similarity registration (Umeyama) of template points to world points, for FOCUS-O's start."""
from __future__ import annotations

import numpy as np

from foot.model.skeleton import rotation_to_axis_angle


def umeyama(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity dst ~ s R src + t for (N, 3) point sets -> (s, R (3, 3), t (3,))."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    U, S, Vt = np.linalg.svd(b.T @ a / len(src))
    D = np.diag([1.0, 1.0, np.sign(np.linalg.det(U @ Vt))])
    R = U @ D @ Vt
    s = float(np.trace(np.diag(S) @ D) / (a ** 2).sum(1).mean())
    return s, R, mu_d - s * R @ mu_s


def umeyama_yaw(src: np.ndarray, dst: np.ndarray) -> tuple[float, np.ndarray, np.ndarray]:
    """Least-squares similarity dst ~ s Rz src + t whose rotation turns about Z only (both
    point sets (N, 3) stand on the same floor, Z up) -> (s, Rz (3, 3), t (3,)). Unlike
    :func:`umeyama` it cannot turn a shape upside down, so a foot and its mirror image stay apart."""
    mu_s, mu_d = src.mean(0), dst.mean(0)
    a, b = src - mu_s, dst - mu_d
    c = (a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]).sum()
    d = (a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]).sum()
    yaw = np.arctan2(d, c)
    R = np.array([[np.cos(yaw), -np.sin(yaw), 0.0], [np.sin(yaw), np.cos(yaw), 0.0], [0.0, 0.0, 1.0]])
    s = float((b * (a @ R.T)).sum() / (a ** 2).sum())
    return s, R, mu_d - s * R @ mu_s


def robust_similarity(src: np.ndarray, dst: np.ndarray, rounds: int = 3, yaw_only: bool = False):
    """:func:`umeyama` (or :func:`umeyama_yaw` with ``yaw_only``) with trimming of pairs
    beyond 3 median residuals -> (s, R, t, rms)."""
    fit = umeyama_yaw if yaw_only else umeyama
    keep = np.ones(len(src), bool)
    for _ in range(rounds):
        s, R, t = fit(src[keep], dst[keep])
        res = np.linalg.norm(src @ R.T * s + t - dst, axis=1)
        keep = res <= 3 * np.median(res) + 1e-9
    return s, R, t, float(np.sqrt(np.mean(res[keep] ** 2)))


def initial_registration(model_pts: np.ndarray, world_pts: np.ndarray, side: str, native_side: str):
    """Similarity from the model's rest points (N, 3; world frame, ``native_side`` foot) to
    triangulated world points (N, 3).

    ``side`` 'right', 'left' or 'auto' (the side with the lower trimmed residual; the other
    side's points are mirrored in y first). Returns (side, r (3,), s, t (3,), rms m).
    """
    best = None
    for sd in (("right", "left") if side == "auto" else (side,)):
        src = model_pts * (np.array([1.0, -1.0, 1.0]) if sd != native_side else 1.0)
        s, R, t, rms = robust_similarity(src, world_pts)
        if best is None or rms < best[-1]:
            best = (sd, rotation_to_axis_angle(R), s, t, rms)
    return best
