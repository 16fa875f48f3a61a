"""Converters between the project's conventions and other datasets' (docs/conventions.md).

Project normals are unit vectors in the OpenCV camera frame (+X right, +Y down, +Z forward),
pointing towards the camera, so visible surfaces have z < 0. SynFoot stores camera-frame
normals on the axes (left, up, back): x_sf = -x_cv, y_sf = -y_cv, z_sf = -z_cv, so a visible
surface there has z > 0. The map is its own inverse; both names exist for readable call sites.
"""
from __future__ import annotations

import numpy as np

#: SynFoot (left, up, back) axes from OpenCV (right, down, forward) axes.
SYNFOOT_FROM_CV = np.diag([-1.0, -1.0, -1.0])


def _check_normals(n) -> np.ndarray:
    n = np.asarray(n)
    if n.ndim == 0 or n.shape[-1] != 3:
        raise ValueError(f"normals must have shape (..., 3), got {n.shape}")
    return n


def normals_synfoot_from_cv(n_cv) -> np.ndarray:
    """(..., 3) OpenCV camera-frame normals -> SynFoot (left, up, back) normals, same dtype."""
    n = _check_normals(n_cv)
    return (n @ SYNFOOT_FROM_CV.T).astype(n.dtype, copy=False)


def normals_cv_from_synfoot(n_sf) -> np.ndarray:
    """(..., 3) SynFoot (left, up, back) normals -> OpenCV camera-frame normals, same dtype."""
    n = _check_normals(n_sf)
    return (n @ SYNFOOT_FROM_CV).astype(n.dtype, copy=False)
