"""TOC correspondence search across views (FOCUS-SfM matching, paper section 3.4).

For every view, P interior foot pixels are sampled; their TOC values are looked up in every
other view with a KD-tree in TOC space; each nearest-neighbour pixel is refined to sub-pixel
precision on the bilinear interpolant of its 3x3 neighbourhood (either the paper's grid
search at 1/upsample px or, by default, the exact continuous minimiser of the same
interpolant), and accepted when the TOC distance is below ``max_toc_dist``. Pixel centres are at (j + 0.5, i + 0.5).
"""
from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, replace

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from .config import MatchConfig
from .views import View, axes_center, interior


@dataclass(frozen=True)
class Tracks:
    """Multi-view correspondences, one track per sampled pixel.

    Attributes:
        uv: (M, V, 2) pixel coordinates per view (NaN where unobserved).
        valid: (M, V) bool, observed in view v.
        normal: (M, V, 3) unit normals in each view's camera frame (NaN where unobserved).
        toc: (M, 3) TOC of the sampled pixel.
        toc_std: (M, 3) predicted TOC std of the sampled pixel (zeros for oracle inputs).
        ref: (M,) index of the view the sample was drawn in.
    """

    uv: np.ndarray
    valid: np.ndarray
    normal: np.ndarray
    toc: np.ndarray
    toc_std: np.ndarray
    ref: np.ndarray

    def __len__(self) -> int:
        return len(self.ref)

    def subset(self, keep: np.ndarray) -> "Tracks":
        """Tracks selected by a boolean (M,) mask or an index array."""
        return Tracks(self.uv[keep], self.valid[keep], self.normal[keep], self.toc[keep],
                      self.toc_std[keep], self.ref[keep])


def sample_pixels(mask: np.ndarray, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    """Up to ``n`` distinct pixels drawn uniformly from a (H, W) bool mask -> (rows, cols)."""
    rows, cols = np.nonzero(mask)
    if len(rows) > n:
        pick = np.sort(rng.choice(len(rows), size=n, replace=False))
        rows, cols = rows[pick], cols[pick]
    return rows, cols


def _weights_1d(s: np.ndarray) -> np.ndarray:
    """Linear-interpolation weights (N, 3) of nodes at -1, 0, 1 for offsets s (N,) in [-1, 1]."""
    s = np.asarray(s, dtype=np.float64)
    neg = s <= 0
    return np.stack([np.where(neg, -s, 0.0), np.where(neg, 1 + s, 1 - s), np.where(neg, 0.0, s)], -1)


def bilerp_patch(patch: np.ndarray, dx: np.ndarray, dy: np.ndarray) -> np.ndarray:
    """Bilinear interpolant of 3x3 patches at sub-pixel offsets from the centre pixel.

    Args:
        patch: (N, 3, 3, C) values, [row, col] at offsets -1, 0, 1 px.
        dx, dy: (N,) offsets in [-1, 1] px (x along columns, y along rows).
    Returns:
        (N, C) interpolated values.
    """
    wx, wy = _weights_1d(dx), _weights_1d(dy)
    return ((wy[:, :, None, None] * wx[:, None, :, None]) * patch).sum((1, 2))


def _grid_weights(upsample: int) -> tuple[np.ndarray, np.ndarray]:
    """(G, 9) weights of the x``upsample`` grid over the 3x3 patch and its (G, 2) offsets (dx, dy)."""
    s = np.linspace(-1.0, 1.0, 2 * upsample + 1)
    w1 = _weights_1d(s)
    W = np.einsum("ya,xb->yxab", w1, w1).reshape(-1, 9)
    dy, dx = np.meshgrid(s, s, indexing="ij")
    return W, np.stack([dx.ravel(), dy.ravel()], axis=1)


def refine_grid(patches: np.ndarray, query: np.ndarray, upsample: int = 8,
                chunk: int = 8192) -> np.ndarray:
    """The paper's sub-pixel search: the 3x3 patch bilinearly upsampled x``upsample`` (a grid of
    step 1/upsample px), the grid node nearest to ``query`` in TOC space.

    Args:
        patches: (N, 3, 3, 3) TOC values around each nearest-neighbour pixel.
        query: (N, 3) TOC values to find.
    Returns:
        (N, 2) offsets (dx, dy) in px from the centre pixel.
    """
    W, offs = _grid_weights(upsample)
    W32 = W.astype(np.float32)
    best = np.zeros((len(query), 2))
    for a in range(0, len(query), chunk):
        diff = (patches[a:a + chunk].reshape(-1, 9, 3) - query[a:a + chunk, None, :]).astype(np.float32)
        d2 = np.square(np.matmul(W32, diff)).sum(-1)  # (n, G)
        best[a:a + chunk] = offs[np.argmin(d2, axis=1)]
    return best


def refine_exact(patches: np.ndarray, query: np.ndarray, iters: int = 3) -> np.ndarray:
    """(N, 3, 3, C) patches, (N, C) queries -> (N, 2) offsets; see :func:`refine_exact_cf`."""
    P = np.ascontiguousarray(patches.transpose(3, 1, 2, 0), dtype=np.float64)
    return refine_exact_cf(P, np.ascontiguousarray(query.T, dtype=np.float64), iters)[0]


def refine_exact_cf(P: np.ndarray, q: np.ndarray, iters: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """Exact minimiser of ||bilerp(patch, d) - query|| over d in [-1, 1]^2 (the limit of the
    grid search as the upsampling factor grows).

    The bilinear cell is picked by the signs of the linearised solution at the centre
    pixel (central differences); in the cell of signs (sx, sy), with a = |dx|, b = |dy| in
    [0, 1], f(a, b) = p00 + a e1 + b e2 + a b e3 is solved by Gauss-Newton, clamped to the cell.

    Args:
        P: (C, 3, 3, N) channel-first patches around each centre pixel; q: (C, N) queries.
    Returns:
        (N, 2) offsets (dx, dy) in px, (N,) distance ||bilerp(patch, offset) - query||.
    """

    def dot(x, y):
        return sum(x[k] * y[k] for k in range(len(x)))

    p00 = P[:, 1, 1]
    r0 = p00 - q
    gx, gy = 0.5 * (P[:, 1, 2] - P[:, 1, 0]), 0.5 * (P[:, 2, 1] - P[:, 0, 1])
    h11, h12, h22 = dot(gx, gx), dot(gx, gy), dot(gy, gy)
    g1, g2 = dot(gx, r0), dot(gy, r0)
    det = h11 * h22 - h12 * h12 + 1e-30
    sx = np.where(-(h22 * g1 - h12 * g2) / det >= 0, 1, -1)
    sy = np.where(-(h11 * g2 - h12 * g1) / det >= 0, 1, -1)
    n = np.arange(P.shape[-1])
    p10, p01, p11 = P[:, 1, 1 + sx, n], P[:, 1 + sy, 1, n], P[:, 1 + sy, 1 + sx, n]
    e1, e2, e3 = p10 - p00, p01 - p00, p11 - p10 - p01 + p00
    a = np.full(len(n), 0.5)
    b = np.full(len(n), 0.5)
    for _ in range(iters):
        res = r0 + a * e1 + b * e2 + (a * b) * e3
        ja, jb = e1 + b * e3, e2 + a * e3
        h11, h12, h22 = dot(ja, ja), dot(ja, jb), dot(jb, jb)
        g1, g2 = dot(ja, res), dot(jb, res)
        det = h11 * h22 - h12 * h12 + 1e-30
        a, b = (np.clip(a - (h22 * g1 - h12 * g2) / det, 0.0, 1.0),
                np.clip(b - (h11 * g2 - h12 * g1) / det, 0.0, 1.0))
    res = r0 + a * e1 + b * e2 + (a * b) * e3
    return np.stack([a * sx, b * sy], 1), np.sqrt(dot(res, res))


def _patches(img: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(N, 3, 3, C) neighbourhoods of (H, W, C) ``img`` around pixels (rows, cols), edge-clamped."""
    H, W = img.shape[:2]
    o = np.arange(-1, 2)
    rr = np.clip(rows[:, None, None] + o[None, :, None], 0, H - 1)
    cc = np.clip(cols[:, None, None] + o[None, None, :], 0, W - 1)
    return img[rr, cc]


def _patches_cf(img_cf: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
    """(C, 3, 3, N) float64 neighbourhoods of channel-first (C, H, W) ``img_cf``, edge-clamped."""
    _, H, W = img_cf.shape
    o = np.arange(-1, 2)
    rr = np.clip(rows[None, None, :] + o[:, None, None], 0, H - 1)
    cc = np.clip(cols[None, None, :] + o[None, :, None], 0, W - 1)
    return img_cf[:, rr, cc].astype(np.float64)


def sample_bilinear(img: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Bilinear samples (N, C) of (H, W, C) ``img`` at continuous pixel coordinates (x, y)
    (pixel centres at +0.5), edge-clamped."""
    H, W = img.shape[:2]
    fx, fy = x - 0.5, y - 0.5
    x0, y0 = np.floor(fx).astype(np.int64), np.floor(fy).astype(np.int64)
    ax, ay = (fx - x0)[:, None], (fy - y0)[:, None]
    x0c, x1c = np.clip(x0, 0, W - 1), np.clip(x0 + 1, 0, W - 1)
    y0c, y1c = np.clip(y0, 0, H - 1), np.clip(y0 + 1, 0, H - 1)
    return ((1 - ay) * ((1 - ax) * img[y0c, x0c] + ax * img[y0c, x1c])
            + ay * ((1 - ax) * img[y1c, x0c] + ax * img[y1c, x1c]))


@dataclass(frozen=True)
class _Index:
    tree: cKDTree
    rows: np.ndarray
    cols: np.ndarray
    toc_cf: np.ndarray  # (3, H, W) channel-first TOC


def smooth_toc(view: View, target: float, max_px: float) -> tuple[View, float]:
    """Denoise a predicted TOC map by its declared uncertainty, for matching.

    With per-pixel std s (the view's ``toc_std``, channel mean), the map is smoothed by a
    normalised Gaussian inside the mask with weights 1 / s^2; sigma is chosen so that
    independent noise of the view's median std m would fall to ``target`` (a 2-D Gaussian of
    sigma px averages 4 pi sigma^2 pixels: m / (2 sqrt(pi) sigma) = target), at most
    ``max_px``. TOC is a smooth function of the pixel away from the silhouette, so the
    blur costs little accuracy where it removes much noise.

    Returns:
        (the view with its TOC replaced, the sigma used in pixels; 0 = left as it was).
    """
    if view.toc_std is None or target <= 0 or not view.mask.any():
        return view, 0.0
    std = np.maximum(view.toc_std.mean(-1), 1e-6)
    sigma = min(float(np.median(std[view.mask])) / (2.0 * np.sqrt(np.pi) * target), max_px)
    if sigma < 0.3:  # less than a third of a pixel: nothing to gain
        return view, 0.0
    w = view.mask / std ** 2
    den = np.maximum(ndimage.gaussian_filter(w, sigma), 1e-30)
    toc = np.stack([ndimage.gaussian_filter(w * view.toc[..., k], sigma) / den
                    for k in range(3)], -1)
    toc = np.where(view.mask[..., None], toc, 0.0).astype(np.float32)
    return replace(view, toc=toc), sigma


def _index(view: View, cfg: MatchConfig) -> _Index:
    inner = interior(view.mask, cfg.erode)
    rows, cols = np.nonzero(inner)
    return _Index(cKDTree(view.toc[rows, cols].astype(np.float64)), rows, cols,
                  np.ascontiguousarray(view.toc.transpose(2, 0, 1)))


def match_in_view(query: np.ndarray, view: View, index: _Index, cfg: MatchConfig):
    """Find TOC values ``query`` (N, 3) in ``view``.

    Returns:
        uv (N, 2) pixel coordinates, ok (N,) accepted, normal (N, 3) camera-frame unit normals
        at the (refined) location.
    """
    N = len(query)
    uv = np.full((N, 2), np.nan)
    nrm = np.full((N, 3), np.nan)
    ok = np.zeros(N, bool)
    if len(index.rows) == 0:
        return uv, ok, nrm
    tol = cfg.max_toc_dist if view.toc_std is None else cfg.noisy_toc_dist
    bound = tol * (cfg.prefilter if cfg.subpixel != "none" else 1.0)
    dist, idx = index.tree.query(query, k=1, distance_upper_bound=bound)
    cand = np.nonzero(np.isfinite(dist))[0]
    r, c = index.rows[idx[cand]], index.cols[idx[cand]]
    if cfg.subpixel == "exact":
        off, d = refine_exact_cf(_patches_cf(index.toc_cf, r, c), np.ascontiguousarray(query[cand].T))
        n_c = sample_bilinear(view.normal, c + 0.5 + off[:, 0], r + 0.5 + off[:, 1])
    elif cfg.subpixel == "grid":
        toc_p = _patches(view.toc, r, c).astype(np.float64)
        off = refine_grid(toc_p, query[cand], cfg.upsample)
        d = np.linalg.norm(bilerp_patch(toc_p, off[:, 0], off[:, 1]) - query[cand], axis=1)
        n_c = sample_bilinear(view.normal, c + 0.5 + off[:, 0], r + 0.5 + off[:, 1])
    else:
        off, d = np.zeros((len(cand), 2)), dist[cand]
        n_c = view.normal[r, c].astype(np.float64)
    good = d < tol
    sel = cand[good]
    uv[sel] = np.stack([c[good] + 0.5 + off[good, 0], r[good] + 0.5 + off[good, 1]], axis=1)
    n_c = n_c[good]
    nrm[sel] = n_c / np.maximum(np.linalg.norm(n_c, axis=1, keepdims=True), 1e-12)
    ok[sel] = True
    return uv, ok, nrm


def match_views(views: list[View], cfg: MatchConfig, rng: np.random.Generator) -> Tracks:
    """Sample P pixels in every view and match them in the other views -> :class:`Tracks`.

    A sample is only looked up in views that can see its surface: its normal (world frame)
    must face the view's camera, as seen from the point nearest to all optical axes, with
    cosine above ``cfg.visibility_cos`` (-1 looks everywhere). Predicted TOC maps are first
    denoised by their declared std (:func:`smooth_toc`).
    """
    views = [smooth_toc(v, cfg.smooth_target, cfg.smooth_max_px)[0] for v in views]
    V = len(views)
    per_view = min(cfg.n_samples, cfg.max_total // V) if cfg.max_total > 0 else cfg.n_samples
    samples = []
    for view in views:
        inner = interior(view.mask, cfg.erode)
        if view.toc_std is not None and cfg.max_std > 0:
            inner &= view.toc_std.mean(-1) <= cfg.max_std
        samples.append(sample_pixels(inner, per_view, rng))
    ref = np.concatenate([np.full(len(r), i) for i, (r, _) in enumerate(samples)])
    M = len(ref)
    toc = np.concatenate([v.toc[r, c] for v, (r, c) in zip(views, samples)]).astype(np.float64)
    std = np.concatenate([(v.toc_std[r, c] if v.toc_std is not None else np.zeros((len(r), 3)))
                          for v, (r, c) in zip(views, samples)]).astype(np.float64)
    uv = np.full((M, V, 2), np.nan)
    nrm = np.full((M, V, 3), np.nan)
    valid = np.zeros((M, V), bool)
    for i, (view, (r, c)) in enumerate(zip(views, samples)):
        own = ref == i
        uv[own, i] = np.stack([c + 0.5, r + 0.5], axis=1)
        n0 = view.normal[r, c].astype(np.float64)
        nrm[own, i] = n0 / np.maximum(np.linalg.norm(n0, axis=1, keepdims=True), 1e-12)
        valid[own, i] = True
    look_everywhere = cfg.visibility_cos <= -1.0  # also: cameras not known yet (pose recovery)
    if not look_everywhere:
        n_world = np.einsum("mji,mj->mi", np.stack([v.camera.R for v in views])[ref], nrm[np.arange(M), ref])
        center = axes_center([v.camera for v in views])

    def one(j):
        facing = True
        if not look_everywhere:
            toward = views[j].camera.center - center
            facing = n_world @ (toward / np.linalg.norm(toward)) > cfg.visibility_cos
        others = np.nonzero((ref != j) & facing)[0]
        return j, others, match_in_view(toc[others], views[j], _index(views[j], cfg), cfg)

    with ThreadPoolExecutor(max(1, cfg.threads)) as pool:  # numpy and cKDTree release the GIL
        for j, others, (uv_j, ok_j, n_j) in pool.map(one, range(V)):
            uv[others, j], valid[others, j], nrm[others, j] = uv_j, ok_j, n_j
    return Tracks(uv, valid, nrm, toc, std, ref)
