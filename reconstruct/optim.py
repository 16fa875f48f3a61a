"""FOCUS-O: fit the parametric foot model to TOC correspondences (paper section 3.5).

Each sampled foot pixel (view v, pixel centre uv, TOC c with std sigma_c) is decoded to a
template surface point x1 (:class:`foot.geometry.toc.TocDecoder`), deformed by FIND
x2 = F(x1; z_s, z_p, r, s, t) (:class:`foot.model.batched.BatchedFoot`) and projected into its
view. The residual pi_v(x2) - uv is whitened by Sigma_px = J Sigma_c J^T + s0^2 I, with
J = d pixel / d TOC = D pi_v(x2) . A . diag(hi - lo), A = s Rot(r) mirror place_R the linear
part of F (the TOC box scale maps a TOC offset to a template offset, the placement and the
similarity map it to the world; FIND's own displacement gradient is left out). Weights are
refreshed at every iteration (iteratively reweighted least squares, with a Huber kernel).
FIND's latent priors (:func:`foot.model.solver.prior_matrix`) regularise z_s and z_p.

Stage 1 fits (r, s, t) from a similarity (Umeyama) initialisation on triangulated matches;
stage 2 fits all parameters. The default solver is Levenberg-Marquardt with exact Jacobians
(:mod:`foot.model.solver`); ``solver='adam'`` runs the paper's schedule on the same objective
(plain Adam on the gradient 2 J^T r of the same Jacobian). All float64 numpy, but FIND's field
(float32).
theta = [z_s (L), z_p (L), r (3), log s (1), t (3)].
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from foot.geometry.mesh import face_normals
from foot.model.batched import BatchedFoot
from foot.model.numpy_model import MESH_LEVEL, FootModel
from foot.model.skeleton import rodrigues
from foot.model.solver import (FitResult, Layout, levenberg_marquardt, prior_matrix, rotation_jacobian,
                               world_jacobian)
from foot.geometry.toc import TocDecoder

from .config import OptimConfig
from .matching import sample_pixels
from .similarity import initial_registration
from .views import View, interior


@dataclass(frozen=True)
class Correspondences:
    """Pixel <-> template correspondences: ``view`` (N,) int, ``uv`` (N, 2) px, ``face`` (N,),
    ``bary`` (N, 3) on the template, ``toc_std`` (N, 3) TOC units."""

    view: np.ndarray
    uv: np.ndarray
    face: np.ndarray
    bary: np.ndarray
    toc_std: np.ndarray


def sample_correspondences(views: list[View], decoder: TocDecoder, n: int, std_floor: float,
                           rng: np.random.Generator, erode: int = 1) -> Correspondences:
    """``n`` interior foot pixels per view, decoded to the template."""
    vi, uv, toc, std = [], [], [], []
    for i, v in enumerate(views):
        rows, cols = sample_pixels(interior(v.mask, erode), n, rng)
        vi.append(np.full(len(rows), i))
        uv.append(np.stack([cols + 0.5, rows + 0.5], 1))
        toc.append(v.toc[rows, cols])
        std.append(v.toc_std[rows, cols] if v.toc_std is not None else np.zeros((len(rows), 3)))
    toc = np.concatenate(toc).astype(np.float64)
    face, bary, _ = decoder.decode(toc)
    return Correspondences(np.concatenate(vi), np.concatenate(uv), face, bary,
                           np.maximum(np.concatenate(std), std_floor))


class Problem:
    """The FOCUS-O objective over theta for fixed correspondences and cameras."""

    def __init__(self, model: FootModel, views: list[View], corr: Correspondences,
                 side: str, cfg: OptimConfig):
        self.foot = BatchedFoot(model)
        self.layout = Layout(len(model.shape.mean))
        self.sign = model.mirror_sign(side)
        self.cfg = cfg
        cams = [v.camera for v in views]
        vi = np.asarray(corr.view)
        self.Kc = np.stack([c.K for c in cams]).astype(float)[vi]
        self.Rc = np.stack([c.R for c in cams]).astype(float)[vi]
        self.tc = np.stack([c.t for c in cams]).astype(float)[vi]
        self.uv = np.asarray(corr.uv, float)
        self.pts = self.foot.fixed(self.foot.template_points(corr.face, corr.bary))
        self.var_toc = np.asarray(corr.toc_std, float) ** 2
        self.box = model.toc_hi - model.toc_lo
        self.place_R = np.asarray(model.place_R, float)
        self.n = len(corr.uv)
        self.prior_A, self.prior_b = prior_matrix(model, cfg.shape_reg, cfg.pose_reg)
        self.floor, self.floor_rest = None, None
        if cfg.floor_weight > 0:
            contact = contact_points(model, cfg.floor_band_m)
            self.floor, self.floor_rest = self.foot.fixed(contact), model.deform(contact)[:, 2]
        self.L = None  # (N, 3) whitening (a, b, c) and Huber weights, refreshed by update()
        self.h = np.ones(self.n)
        self._last = None  # (theta, points) of the last call

    def points(self, theta: np.ndarray) -> np.ndarray:
        """(N, 3) deformed world points of the correspondences. The last result is kept: an LM
        iteration asks for the same theta three times (weights, residuals, the accepted step),
        and FIND's field is the fit's cost."""
        if self._last is None or not np.array_equal(self._last[0], theta):
            self._last = (theta.copy(), self.pts.world(*self.layout.unpack(theta), self.sign))
        return self._last[1]

    def project(self, X: np.ndarray):
        """World points (N, 3) -> pixels (N, 2) in each correspondence's view, and Xc (N, 3)."""
        Xc = np.einsum("nij,nj->ni", self.Rc, X) + self.tc
        uvw = np.einsum("nij,nj->ni", self.Kc, Xc)
        return uvw[:, :2] / uvw[:, 2:3], Xc

    def raw_residuals(self, theta: np.ndarray) -> np.ndarray:
        """(N, 2) reprojection residuals in pixels."""
        return self.project(self.points(theta))[0] - self.uv

    def update(self, theta: np.ndarray) -> None:
        """Refresh Sigma_px whitening (uncertainty weighting) and Huber weights at theta."""
        S = self._pixel_covariance(theta) if self.cfg.uncertainty else np.broadcast_to(np.eye(2), (self.n, 2, 2))
        a = np.sqrt(S[:, 0, 0])
        b = S[:, 0, 1] / a
        c = np.sqrt(np.maximum(S[:, 1, 1] - b * b, 1e-18))
        self.L = np.stack([a, b, c], 1)
        e = np.linalg.norm(self._whiten(self.raw_residuals(theta)), axis=1)
        d = self.cfg.robust_px
        self.h = np.where(e <= d, 1.0, np.sqrt(d / np.maximum(e, 1e-12)))

    def _pixel_covariance(self, theta: np.ndarray) -> np.ndarray:
        """(N, 2, 2) Sigma_px = J Sigma_toc J^T + s0^2 I, J = d pixel / d TOC (see module doc)."""
        _, _, r, s, _ = self.layout.unpack(theta)
        A = s * rodrigues(r) * [1.0, self.sign, 1.0] @ self.place_R  # d world / d template
        _, Xc = self.project(self.points(theta))
        J = self._dpix_dworld(Xc) @ A * self.box  # (N, 2, 3) d pixel / d TOC
        S = np.einsum("nij,nj,nkj->nik", J, self.var_toc, J)
        return S + (self.cfg.px_std_floor ** 2) * np.eye(2)

    def _whiten(self, r: np.ndarray) -> np.ndarray:
        """(N, 2, ...) pixel residuals, or their derivatives, whitened by Sigma_px (its
        Cholesky factor (a, 0; b, c))."""
        a, b, c = (x.reshape((-1,) + (1,) * (r.ndim - 2)) for x in self.L.T)
        e0 = r[:, 0] / a
        return np.stack([e0, (r[:, 1] - b * e0) / c], 1)

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """Whitened, Huber-weighted residuals / sqrt(N) and the prior rows (2N + R,): the
        objective is their sum of squares."""
        e = self._whiten(self.raw_residuals(theta)) * self.h[:, None]
        return np.concatenate([e.reshape(-1) / np.sqrt(self.n), self.prior_A @ theta - self.prior_b,
                               self._floor_rows(theta)])

    def _floor_weight(self) -> float:
        """sqrt(weight / K) / std: what turns a contact point's height into its row."""
        return float(np.sqrt(self.cfg.floor_weight / len(self.floor.points)) / self.cfg.floor_std_m)

    def _floor_rows(self, theta: np.ndarray) -> np.ndarray:
        """(K,) the contact points' heights over their heights on the mean foot standing on the
        floor, weighted (empty without the floor term)."""
        if self.floor is None:
            return np.zeros(0)
        z = self.floor.world(*self.layout.unpack(theta), self.sign)[:, 2]
        return (z - self.floor_rest) * self._floor_weight()

    def jacobian(self, theta: np.ndarray, latents: bool = True) -> np.ndarray:
        """(2N + R, P) Jacobian of :meth:`residuals` in the solver's parameterisation (weights
        held fixed)."""
        _, Xc = self.project(self.points(theta))
        left = self._whiten(self._dpix_dworld(Xc)) * (self.h / np.sqrt(self.n))[:, None, None]  # (N, 2, 3)
        _, J = world_jacobian(self.pts, self.layout, theta, self.sign, latents, left)
        rows = [J.reshape(2 * self.n, -1), self.prior_A]
        if self.floor is not None:
            up = np.broadcast_to([[[0.0, 0.0, self._floor_weight()]]], (len(self.floor.points), 1, 3))
            rows.append(world_jacobian(self.floor, self.layout, theta, self.sign, latents, up)[1][:, 0])
        return np.concatenate(rows, 0)

    def _dpix_dworld(self, Xc: np.ndarray) -> np.ndarray:
        """(N, 2, 3) d pixel / d world point at camera-frame points Xc (N, 3); zero skew."""
        iz = 1.0 / Xc[:, 2]
        f = np.stack([self.Kc[:, 0, 0], self.Kc[:, 1, 1]], 1)
        zero = np.zeros_like(iz)
        D = np.stack([np.stack([iz, zero, -Xc[:, 0] * iz * iz], 1),
                      np.stack([zero, iz, -Xc[:, 1] * iz * iz], 1)], 1)
        return f[:, :, None] * D @ self.Rc

    def loss(self, theta: np.ndarray) -> float:
        """Objective value at theta (weights refreshed at theta)."""
        self.update(theta)
        r = self.residuals(theta)
        return float(r @ r)

    def gradient(self, theta: np.ndarray, free: np.ndarray) -> np.ndarray:
        """(P,) gradient 2 J^T r of the objective at theta (weights held fixed) in theta's own
        coordinates (the rotation block in axis-angle r, not the solver's left increment);
        zero outside the ``free`` (P,) entries, whose columns alone are computed when the
        latents are held."""
        latents = bool(free[:2 * self.layout.L].any())
        g = 2 * self.jacobian(theta, latents).T @ self.residuals(theta)
        a = 2 * self.layout.L
        g[a:a + 3] = rotation_jacobian(theta[a:a + 3]).T @ g[a:a + 3]
        return np.where(free, g, 0.0)


def adam(prob: Problem, theta: np.ndarray, free: np.ndarray, steps: int, lr: float,
         betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> np.ndarray:
    """The paper's solver: Adam (Kingma & Ba, no weight decay) over the ``free`` (P,) entries
    of theta on the same objective, weights refreshed every step."""
    theta = np.array(theta, float)
    m, v = np.zeros_like(theta), np.zeros_like(theta)
    for k in range(1, steps + 1):
        prob.update(theta)
        g = prob.gradient(theta, free)
        m = betas[0] * m + (1 - betas[0]) * g
        v = betas[1] * v + (1 - betas[1]) * g * g
        step = lr * (m / (1 - betas[0] ** k)) / (np.sqrt(v / (1 - betas[1] ** k)) + eps)
        theta = np.where(free, theta - step, theta)
    return theta


def fit_model(model: FootModel, views: list[View], init_toc: np.ndarray, init_world: np.ndarray,
              cfg: OptimConfig, rng: np.random.Generator,
              decoder: TocDecoder | None = None) -> FitResult:
    """FOCUS-O (see module doc).

    Args:
        model: the foot model.
        views: calibrated views with TOC (and optionally toc_std) maps.
        init_toc, init_world: (M, 3) TOCs of triangulated matches and their (M, 3) world
            points, for the similarity initialisation.
    """
    decoder = decoder or TocDecoder(model)
    if len(init_toc) < 3:
        raise ValueError(f"FOCUS-O needs >= 3 triangulated matches to initialise, got {len(init_toc)}")
    _, _, tmpl = decoder.decode(init_toc)
    rest = model.deform(tmpl)  # native-side world points of the mean foot
    side, r0, s0, t0, rms0 = initial_registration(rest, init_world, cfg.side, model.native_side)
    n = min(cfg.n_samples, cfg.max_total // len(views)) if cfg.max_total > 0 else cfg.n_samples
    corr = sample_correspondences(views, decoder, n, cfg.toc_std_floor, rng)
    prob = Problem(model, views, corr, side, cfg)
    lay = prob.layout
    theta = lay.pack(model.shape.mean, model.pose.mean, r0, s0, t0)
    losses = {"init": prob.loss(theta), "init_rms_m": rms0}
    stages = (("registration", lay.mask("r", "s", "t"), cfg.iters_reg, cfg.adam_steps[0]),
              ("all", np.ones(lay.size, dtype=bool), cfg.iters_all, cfg.adam_steps[1]))
    for name, free, iters, steps in stages:
        if cfg.solver == "lm":
            theta, _ = levenberg_marquardt(prob, theta, free, iters, rtol=cfg.lm_rtol)
        elif cfg.solver == "adam":
            theta = adam(prob, theta, free, steps, cfg.adam_lr)
        else:
            raise ValueError(f"unknown solver {cfg.solver!r}: use 'lm' or 'adam'")
        losses[name] = prob.loss(theta)
    return FitResult.from_theta(lay, theta, side, losses, prob.n)


def contact_points(model: FootModel, band: float) -> np.ndarray:
    """(K, 3) template vertices that touch the floor on the mean foot (heel and ball): those
    whose height, native side, is within ``band`` metres of its lowest (Z = 0 at the rest
    placement)."""
    z = model.deform(model.verts)[:, 2]
    return np.asarray(model.verts[z <= z.min() + band], float)


def region_faces(model: FootModel, band: float = 0.004, cos: float = 0.7) -> dict:
    """Face indices of the fitted mesh's unobservable parts, picked on the mean foot
    (the same faces in every fit of :data:`foot.model.numpy_model.MESH_LEVEL`): ``sole`` (centroid below ``band`` metres, facing down)
    and ``ankle_cap`` (within ``band`` of the top, facing up), e.g. to exclude them from an
    evaluation."""
    v, f = model.posed(level=MESH_LEVEL, side=model.native_side)
    c, n = v[f].mean(1), face_normals(v, f)
    top = v[:, 2].max()
    return {"sole": np.nonzero((c[:, 2] < band) & (n[:, 2] < -cos))[0].tolist(),
            "ankle_cap": np.nonzero((c[:, 2] > top - band) & (n[:, 2] > cos))[0].tolist()}
