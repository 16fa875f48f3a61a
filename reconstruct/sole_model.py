"""Sole completion from the foot model: FIND's fitted underside, bent to meet the seen surface.

No camera sees the sole, and the visual hull's underside (:mod:`reconstruct.sole`) is flat
under an arch that no view sees beneath. The FIND fit (FOCUS-O) has an arch, but on a foot
FIND does not fit exactly its surface lies millimetres off the SfM points. So the fitted mesh
is deformed by a smooth displacement field that is pinned where the cameras saw the foot and
interpolated (harmonically, a Laplacian solve on the mesh) across the part they did not:

1. seam offsets: every SfM point names its template point by its TOC; the model vertex
   nearest to that template point moves by the point's offset from it (the mean over the
   points that name it): that vertex is *seen*;
2. the unseen vertices' displacements solve the uniform-Laplacian equation with the seen
   ones as boundary values, so the underside follows the model's shape, shifted and tilted to
   meet the SfM surface along the seam; the seam misfit's size is interpolated the same way;
3. the silhouettes (:func:`reconstruct.sole.column_heights`): an unseen down-facing vertex
   below the visual hull's underside rises to it (the foot lies inside the hull); where the
   interpolated misfit exceeds ``sole_trust`` (the model does not fit this foot there) the
   hull's underside sets the height wherever it is above ``sole_contact`` (a view saw under
   the foot) and the floor where the model ends within ``sole_contact`` of it; the field is
   solved again with those vertices pinned;
4. the deformed mesh's unseen underside is sampled (oriented points, normals outward), minus
   samples near an SfM point or outside the visual hull, and joins the points before Poisson.

All geometry: world frame, metres, Z up, floor Z = 0.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import spsolve
from scipy.spatial import cKDTree

from foot.geometry.mesh import face_areas, face_normals, sample_surface, vertex_normals

from .config import SfmConfig
from .sole import column_heights, hull_inside
from .views import View


@dataclass(frozen=True)
class ModelSurface:
    """The fitted model's mesh with its template coordinates: ``verts`` (V, 3) world frame,
    metres; ``faces`` (F, 3) outward; ``toc`` (V, 3) each vertex's TOC; ``box`` (3,) the TOC
    box's size (metres, template frame: a TOC difference times ``box`` is a template offset)."""

    verts: np.ndarray
    faces: np.ndarray
    toc: np.ndarray
    box: np.ndarray

    @staticmethod
    def of_fit(model, fit_verts: np.ndarray, fit_faces: np.ndarray) -> "ModelSurface":
        """The surface of a fit's mesh at :data:`foot.model.numpy_model.MESH_LEVEL` (``FitResult.mesh``)."""
        return ModelSurface(np.asarray(fit_verts, float), np.asarray(fit_faces), model.surface_toc(),
                            np.asarray(model.toc_hi - model.toc_lo, float))


def seam_offsets(surf: ModelSurface, points: np.ndarray, toc: np.ndarray,
                 max_toc_m: float = 0.003, max_offset: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
    """Where the SfM ``points`` (N, 3) lie against the model, by their TOCs ``toc`` (N, 3).

    Each point's TOC names its template point; its nearest model vertex in template space
    (within ``max_toc_m`` metres) is the model's version of that point, so ``point - vertex``
    is the model's misfit there, with no nearest-neighbour guess in the world. Returns
    ``(seen (V,) bool, offset (V, 3))``: a vertex is seen when a point names it (offset
    under ``max_offset`` metres); its offset is the mean of its points' (zero elsewhere).
    """
    d, idx = cKDTree(surf.toc * surf.box).query(np.asarray(toc, float) * surf.box)
    delta = points - surf.verts[idx]
    ok = (d <= max_toc_m) & (np.linalg.norm(delta, axis=1) <= max_offset)
    idx, delta = idx[ok], delta[ok]
    n = len(surf.verts)
    count = np.bincount(idx, minlength=n)
    offset = np.stack([np.bincount(idx, weights=delta[:, k], minlength=n) for k in range(3)], 1).astype(float)
    seen = count > 0
    offset[seen] /= count[seen][:, None]
    return seen, offset


def uniform_laplacian(n: int, faces: np.ndarray) -> sparse.csr_matrix:
    """(n, n) graph Laplacian D - A of the mesh's edges (each edge counted once)."""
    e = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    e = np.unique(np.sort(e, axis=1), axis=0)
    a = sparse.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    a = (a + a.T).tocsr()
    a.data[:] = 1.0
    return (sparse.diags(np.asarray(a.sum(1)).ravel()) - a).tocsr()


def harmonic_fill(lap: sparse.csr_matrix, fixed: np.ndarray, values: np.ndarray) -> np.ndarray:
    """(V, K) field equal to ``values`` (V, K) on the ``fixed`` (V,) vertices and harmonic
    (``lap @ x = 0``) on the others; a free part with no fixed vertex stays near zero."""
    out = np.where(fixed[:, None], values, 0.0)
    free = np.flatnonzero(~fixed)
    if len(free) == 0 or not fixed.any():
        return out
    A = lap[free][:, free] + sparse.identity(len(free)) * 1e-9
    b = -lap[free][:, np.flatnonzero(fixed)] @ values[fixed]
    out[free] = np.asarray(spsolve(A.tocsc(), b)).reshape(len(free), values.shape[1])
    return out


def deform_to_seam(surf: ModelSurface, points: np.ndarray, toc: np.ndarray, views: list[View],
                   cfg: SfmConfig) -> tuple[np.ndarray, np.ndarray]:
    """Steps 1-3 of the module doc: the model mesh deformed to meet the SfM ``points``
    (N, 3, with TOCs ``toc`` (N, 3)) and the floor. Returns ``(verts (V, 3), seen (V,) bool)``,
    or None when no point names a model vertex (nothing to pin the model to)."""
    verts = surf.verts
    seen, offset = seam_offsets(surf, points, toc, max_offset=cfg.sole_seam_dist)
    if not seen.any():
        return None
    lap = uniform_laplacian(len(verts), surf.faces)
    field = harmonic_fill(lap, seen, np.concatenate([offset, np.linalg.norm(offset, axis=1)[:, None]], 1))
    d, misfit = field[:, :3], field[:, 3]
    pins = _hull_pins(verts + d, surf.faces, ~seen, misfit > cfg.sole_trust, views, cfg)
    if pins is None:
        return verts + d, seen
    idx, z = pins
    target, fixed = offset.copy(), seen.copy()
    target[idx] = np.concatenate([d[idx, :2], (z - verts[idx, 2])[:, None]], 1)
    fixed[idx] = True
    return verts + harmonic_fill(lap, fixed, target)[:, :3], seen


def _hull_pins(v: np.ndarray, f: np.ndarray, unseen: np.ndarray, untrusted: np.ndarray,
               views: list[View], cfg: SfmConfig):
    """Step 3: heights (metres) to pin unseen down-facing vertices of the deformed model
    ``v`` (V, 3) at: ``(vertex indices (P,), Z (P,))`` or None. Below the visual hull's
    underside h a vertex rises to it (the foot lies inside the hull); where the model is
    ``untrusted`` (V,) (the seam misfit around it above ``sole_trust``) a vertex goes to h
    where the silhouettes lift it above ``sole_contact``, and onto the floor where it ends
    within ``sole_contact`` of it over a column the hull keeps at Z = 0."""
    down = vertex_normals(v, f)[:, 2] < -0.5
    low = np.flatnonzero(unseen & down & (v[:, 2] < cfg.sole_model_height))
    if len(low) == 0:
        return None
    h = column_heights(views, v[low, :2], cfg.sole_model_height, cfg.sole_step, cfg.sole_votes)
    z, bad = v[low, 2], untrusted[low]
    pin = np.isfinite(h) & ((z < h) | (bad & ((h > cfg.sole_contact) | (z < cfg.sole_contact))))
    return (low[pin], h[pin]) if pin.any() else None


def model_sole_points(views: list[View], points: np.ndarray, toc: np.ndarray, surf: ModelSurface,
                      cfg: SfmConfig, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray] | None:
    """Oriented points of the unseen underside from the fitted model surface (module doc).

    Args:
        views: the calibrated views (their masks give the visual hull).
        points, toc: (N, 3) SfM points (world frame, metres) and their TOCs.
        surf: the fitted model's surface.

    Returns:
        points (S, 3) and unit outward normals (S, 3): samples every ``sole_spacing`` of
        the deformed model's faces whose corners are all unseen and whose centroid lies below
        ``sole_model_height``, without those within ``sole_keep`` of an SfM point or outside
        the visual hull; None when no SfM point names a model vertex (the caller then takes
        the silhouettes' sole).
    """
    if len(points) < 3:
        return np.zeros((0, 3)), np.zeros((0, 3))
    deformed = deform_to_seam(surf, points, toc, views, cfg)
    if deformed is None:
        return None
    dv, seen = deformed
    f = surf.faces
    pick = ~seen[f].any(1) & (dv[f][:, :, 2].mean(1) < cfg.sole_model_height)
    if not pick.any():
        return np.zeros((0, 3)), np.zeros((0, 3))
    sub = f[pick]
    n = max(int(face_areas(dv, sub).sum() / cfg.sole_spacing ** 2), 1)
    pts, fidx = sample_surface(dv, sub, n, rng)
    nrm = face_normals(dv, sub)[fidx]
    pts[:, 2] = np.maximum(pts[:, 2], 0.0)
    far = ~np.isfinite(cKDTree(points).query(pts, distance_upper_bound=cfg.sole_keep)[0])
    keep = far & hull_inside(pts, views, cfg.sole_votes)
    return pts[keep], nrm[keep]
