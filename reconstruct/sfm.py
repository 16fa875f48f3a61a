"""FOCUS-SfM: TOC matches -> triangulated, filtered, oriented points -> screened Poisson mesh.

All geometry is in the world frame (metres, Z up, floor Z = 0).
"""
from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass, field

import numpy as np

from .config import SfmConfig
from .filters import aggregate_normals, floor_filter, reprojection_filter, statistical_outliers
from .matching import Tracks, match_views
from .poisson import crop_to_points, onto_floor, screened_poisson
from .sole import underside_points
from .sole_model import model_sole_points
from .timing import StageTimer
from .triangulate import reprojection_errors, triangulate
from .views import InputError, View


@dataclass(frozen=True)
class PointCloud:
    """Oriented SfM points: ``points`` (N, 3) metres, ``normals`` (N, 3) unit, world frame;
    ``tracks`` the surviving correspondences; ``counts`` points left after each stage."""

    points: np.ndarray
    normals: np.ndarray
    tracks: Tracks
    counts: dict = field(default_factory=dict)


def oriented_points(views: list[View], cfg: SfmConfig, rng: np.random.Generator,
                    timer: StageTimer | None = None) -> PointCloud:
    """Match, triangulate, filter and orient (see module doc). Raises InputError without matches."""
    timer = timer or StageTimer()
    cams = [v.camera for v in views]
    with timer("sfm.match"):
        tracks = match_views(views, cfg.match, rng)
    counts = {"samples": len(tracks)}
    tracks = tracks.subset(tracks.valid.sum(1) >= cfg.min_views)
    counts["matched"] = len(tracks)
    if len(tracks) == 0:
        raise InputError(f"no TOC matches between any two of the views {[v.name for v in views]}")
    with timer("sfm.triangulate"):
        w = inverse_variances(tracks, views) if cfg.weighted_triangulation else None
        X = triangulate(tracks.uv, tracks.valid, cams, cfg.refine_iters, w)
    with timer("sfm.filter"):
        keep = reprojection_filter(reprojection_errors(X, tracks.uv, tracks.valid, cams),
                                   cfg.max_reproj_px, cfg.reproj_stat)
        counts["reprojection"] = int(keep.sum())
        keep &= floor_filter(X, cfg.floor_tol)
        counts["floor"] = int(keep.sum())
        X, tracks = X[keep], tracks.subset(keep)
        keep = statistical_outliers(X, cfg.outlier_k, cfg.outlier_std)
        X, tracks = X[keep], tracks.subset(keep)
        counts["outliers"] = len(X)
    if len(X) == 0:
        raise InputError("every triangulated point was filtered out")
    with timer("sfm.normals"):
        R = np.stack([c.R for c in cams])
        N = aggregate_normals(tracks.normal, tracks.valid, R,
                              ref=None if cfg.aggregate_normals else tracks.ref)
    return PointCloud(X, N, tracks, counts)


def inverse_variances(tracks: Tracks, views: list[View]) -> np.ndarray | None:
    """(M, V) weights 1 / s^2 of every observation, s the declared TOC std (channel mean) at
    its pixel; None when no view declares one (oracle labels: all equal)."""
    if all(v.toc_std is None for v in views):
        return None
    out = np.ones(tracks.valid.shape)
    for k, v in enumerate(views):
        idx = np.flatnonzero(tracks.valid[:, k])
        if v.toc_std is None or len(idx) == 0:
            continue
        h, w = v.mask.shape
        col = np.clip(np.floor(tracks.uv[idx, k, 0]).astype(np.int64), 0, w - 1)
        row = np.clip(np.floor(tracks.uv[idx, k, 1]).astype(np.int64), 0, h - 1)
        out[idx, k] = 1.0 / np.maximum(v.toc_std[row, col].mean(-1), 1e-4) ** 2
    return out


def sole_completion(views: list[View], pc: PointCloud, cfg: SfmConfig,
                    timer: StageTimer | None = None, surface=None,
                    rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Oriented points of the unseen sole: ``(points (S, 3), normals (S, 3))``, world frame.

    ``cfg.sole``: 'find' deforms the fitted model's :class:`reconstruct.sole_model.ModelSurface`
    ``surface`` to the seam (:mod:`reconstruct.sole_model`; without one it falls back to
    'flat', as it does when no SfM point names a model vertex), 'flat' takes the visual
    hull's underside (:mod:`reconstruct.sole`), 'none' none.
    """
    if cfg.sole == "none":
        return np.zeros((0, 3)), np.zeros((0, 3))
    with timer("sfm.sole") if timer else nullcontext():
        if cfg.sole == "find" and surface is not None:
            sole = model_sole_points(views, pc.points, pc.tracks.toc, surface, cfg,
                                     rng or np.random.default_rng(0))
            if sole is not None:
                return sole
        return underside_points(views, pc.points, cfg)


def mesh_from_points(points: np.ndarray, normals: np.ndarray, cfg: SfmConfig,
                     extra: tuple[tuple[np.ndarray, np.ndarray], ...] = (),
                     timer: StageTimer | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Screened Poisson over the points plus the ``extra`` oriented point sets (sole, model
    fill), moved onto the floor where it dips below, cropped to the points' box grown by
    ``crop_margin`` and to ``height_range``."""
    timer = timer or StageTimer()
    P = np.concatenate([points, *(e[0] for e in extra)])
    N = np.concatenate([normals, *(e[1] for e in extra)])
    with timer("sfm.poisson"):
        verts, faces = screened_poisson(P, N, cfg.poisson_depth, cfg.poisson_point_weight,
                                        cfg.poisson_threads, cfg.poisson_samples_per_node,
                                        cfg.poisson_full_depth, cfg.poisson_iters)
    with timer("sfm.crop"):
        return crop_to_points(onto_floor(verts), faces, P, cfg.crop_margin, cfg.height_range)
