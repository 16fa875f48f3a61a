"""Point-cloud filters of FOCUS-SfM. Each returns a (N,) bool keep-mask; none mutates input."""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def reprojection_filter(errors: np.ndarray, max_px: float, stat: str = "max") -> np.ndarray:
    """Keep tracks whose largest (``stat="max"``) or mean (``"mean"``, the paper's filter)
    reprojection error over their views (errors (N, V) px, NaN = unobserved) is <= max_px."""
    observed = ~np.isnan(errors)
    if stat == "max":
        value = np.max(np.where(observed, errors, -np.inf), axis=1)
    elif stat == "mean":
        value = np.sum(np.where(observed, errors, 0.0), axis=1) / np.maximum(observed.sum(1), 1)
        value[~observed.any(1)] = np.inf
    else:
        raise ValueError(f"stat must be 'max' or 'mean', got {stat!r}")
    return np.isfinite(value) & (value <= max_px)


def floor_filter(points: np.ndarray, tol: float) -> np.ndarray:
    """Keep points (N, 3) not below the floor plane Z = 0 by more than ``tol`` metres."""
    return points[:, 2] >= -tol


def statistical_outliers(points: np.ndarray, k: int, std_ratio: float) -> np.ndarray:
    """Statistical outlier removal: keep points whose mean distance to their ``k`` nearest
    neighbours is <= mean + std_ratio * std of that quantity over the cloud."""
    n = len(points)
    if n <= k:
        return np.ones(n, bool)
    d, _ = cKDTree(points).query(points, k=k + 1, workers=1)
    mean_d = d[:, 1:].mean(1)
    return mean_d <= mean_d.mean() + std_ratio * mean_d.std()


def aggregate_normals(normals_cam: np.ndarray, valid: np.ndarray, rotations: np.ndarray,
                      ref: np.ndarray | None = None) -> np.ndarray:
    """World-frame unit normal per track from its views' camera-frame normals.

    Each view's unit normal is rotated to the world frame (n_world = R^T n_cam) and the unit
    vectors are averaged, then renormalised: no spherical-angle averaging, so nothing wraps at
    +-pi. With ``ref`` (N,) given, only the sampled view's normal is used (no aggregation).

    Args:
        normals_cam: (N, V, 3) camera-frame normals (ignored where not valid).
        valid: (N, V) bool.
        rotations: (V, 3, 3) world-to-camera rotations.
        ref: optional (N,) view index per track.
    Returns:
        (N, 3) unit normals in the world frame.
    """
    n_world = np.einsum("vji,nvj->nvi", rotations, np.nan_to_num(normals_cam), optimize=True)
    if ref is not None:
        out = n_world[np.arange(len(ref)), ref]
    else:
        out = (n_world * valid[..., None]).sum(1)
    return out / np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
