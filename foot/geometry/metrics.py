"""The FOCUS paper's reconstruction metrics: chamfer (mm) and normal (deg) error.

Both meshes (metres, world frame, floor Z = 0) are cut at ``cut`` metres above the floor
(triangles across the plane are clipped, not dropped), ``n`` points are sampled uniformly
by area on each, and every sample is paired with the exact closest point on the other
mesh's surface. Over the ``2 n`` pairs (fewer with ``exclude``) we report the chamfer
error (distance, mm) and the normal error (angle between the sample's face normal and the
closest triangle's face normal, degrees; oriented, so a flipped surface scores 180), each
as mean, median and RMSE, overall and per direction.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Callable

import numpy as np
from scipy.spatial import cKDTree

from foot.geometry.mesh import check_mesh, cut_below, face_normals, sample_surface
from foot.geometry.toc import closest_point


@dataclass(frozen=True)
class EvalSettings:
    """Settings of :func:`evaluate` (the paper's protocol), saved with every result."""

    cut: float = 0.10
    """Keep the part of both meshes with Z <= cut (metres above the floor)."""
    n: int = 10000
    """Area-uniform samples per mesh."""
    seed: int = 0
    """Seed of the sampling generator (pred and gt draw from independent streams)."""


def evaluate(pred, gt, cut: float = EvalSettings.cut, n: int = EvalSettings.n, seed: int = EvalSettings.seed,
             exclude=None) -> dict:
    """Paper metrics of ``pred`` against ``gt``, each a ``(verts (V, 3), faces (F, 3))`` pair.

    Args:
        exclude: optional region of the ground truth that no camera sees, left out of both
            directions: a callable ``points (N, 3) -> bool (N,)`` (True = excluded), or a
            boolean array over the gt vertices (V_gt,) (a point is excluded when its nearest
            gt vertex is). gt samples in the region and pred samples whose closest gt point
            lies in it are dropped.

    Returns:
        JSON-serialisable dict: ``chamfer_mm`` and ``normal_deg`` (each ``mean``, ``median``,
        ``rmse``) over all pairs, the same under ``pred_to_gt`` and ``gt_to_pred``, the
        pair counts, and ``settings``.
    """
    settings = EvalSettings(cut=float(cut), n=int(n), seed=int(seed))
    if settings.n <= 0:
        raise ValueError(f"n must be positive, got {n}")
    pv, pf = _cut_mesh(pred, settings.cut, "pred")
    gv, gf = _cut_mesh(gt, settings.cut, "gt")
    excluded = _exclusion(exclude, gt)
    rng_pred, rng_gt = (np.random.default_rng(s) for s in
                        np.random.SeedSequence(settings.seed).spawn(2))
    d_pg, a_pg, _, closest_on_gt = _one_way(pv, pf, gv, gf, settings.n, rng_pred)
    d_gp, a_gp, gt_samples, _ = _one_way(gv, gf, pv, pf, settings.n, rng_gt)
    keep_pg = ~excluded(closest_on_gt)  # pred samples whose closest gt point is visible
    keep_gp = ~excluded(gt_samples)     # visible gt samples
    d_pg, a_pg, d_gp, a_gp = d_pg[keep_pg], a_pg[keep_pg], d_gp[keep_gp], a_gp[keep_gp]
    result = _summary(np.concatenate([d_pg, d_gp]), np.concatenate([a_pg, a_gp]))
    result["pred_to_gt"] = _summary(d_pg, a_pg)
    result["gt_to_pred"] = _summary(d_gp, a_gp)
    result["excluded"] = {"pred_to_gt": int((~keep_pg).sum()), "gt_to_pred": int((~keep_gp).sum())}
    result["settings"] = asdict(settings) | {"exclude": exclude is not None}
    return result


def sample_with_normals(verts: np.ndarray, faces: np.ndarray, n: int,
                        rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """``n`` area-uniform samples ``(points (n, 3), unit face normals (n, 3))``."""
    points, face_idx = sample_surface(verts, faces, n, rng)
    return points, face_normals(verts, faces)[face_idx]


def _one_way(sv, sf, tv, tf, n, rng):
    """``n`` samples on mesh s paired with their closest points on mesh t.

    Returns ``(distance (n,) mm, normal angle (n,) deg, samples (n, 3), closest (n, 3))``.
    """
    points, normals = sample_with_normals(sv, sf, n, rng)
    closest, dist, tri = closest_point(tv, tf, points)
    cos = np.sum(normals * face_normals(tv, tf)[tri], axis=1)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    return 1000.0 * dist, angle, points, closest


def _summary(dist_mm: np.ndarray, angle_deg: np.ndarray) -> dict:
    return {"chamfer_mm": _stats(dist_mm), "normal_deg": _stats(angle_deg),
            "pairs": int(len(dist_mm))}


def _stats(x: np.ndarray) -> dict:
    if len(x) == 0:
        return {"mean": float("nan"), "median": float("nan"), "rmse": float("nan")}
    return {"mean": float(np.mean(x)), "median": float(np.median(x)),
            "rmse": float(np.sqrt(np.mean(x ** 2)))}


def _as_pair(mesh, name: str) -> tuple[np.ndarray, np.ndarray]:
    """A ``(verts, faces)`` pair, or anything with ``.vertices`` and ``.faces`` (trimesh)."""
    if hasattr(mesh, "vertices") and hasattr(mesh, "faces"):
        mesh = (mesh.vertices, mesh.faces)
    if not (isinstance(mesh, (tuple, list)) and len(mesh) == 2):
        raise ValueError(f"{name} must be a (verts, faces) pair")
    return check_mesh(mesh[0], mesh[1], name=name)


def _cut_mesh(mesh, cut: float, name: str) -> tuple[np.ndarray, np.ndarray]:
    v, f = _as_pair(mesh, name)
    cv, cf = cut_below(v, f, cut)
    if len(cf) == 0:
        raise ValueError(f"{name}: nothing of the mesh lies below the cut at Z = {cut} m "
                         f"(its Z range is [{v[:, 2].min():.4f}, {v[:, 2].max():.4f}])")
    return cv, cf


def _exclusion(exclude, gt) -> Callable[[np.ndarray], np.ndarray]:
    """``exclude`` as a function ``points (N, 3) -> bool (N,)``."""
    if exclude is None:
        return lambda p: np.zeros(len(p), dtype=bool)
    if callable(exclude):
        def excluded(p):
            out = np.asarray(exclude(p), dtype=bool)
            if out.shape != (len(p),):
                raise ValueError(f"exclude returned shape {out.shape}, expected ({len(p)},)")
            return out
        return excluded
    mask = np.asarray(exclude)
    gv = _as_pair(gt, "gt")[0]
    if mask.dtype != bool or mask.shape != (len(gv),):
        raise ValueError(f"exclude must be a callable or a boolean mask over the {len(gv)} gt "
                         f"vertices, got dtype {mask.dtype} shape {mask.shape}")
    tree = cKDTree(gv)
    return lambda p: mask[tree.query(p)[1]]
