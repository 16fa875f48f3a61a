"""Fit FIND to a surface (a scan) by surface distance, as for baking a real scan.

Iterative closest points: each round pairs fixed model samples with their nearest scan
samples (point-to-plane on the scan's normal) and scan samples with their closest point on
the current model surface (point-to-plane on the model's normal), then runs a few
Levenberg-Marquardt iterations (:mod:`foot.model.solver`) over (z_s, z_p, r, s, t) with the latent
priors. The first rounds move only (r, s, t).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from foot.geometry.mesh import face_normals, sample_surface, vertex_normals
from foot.model.numpy_model import FootModel
from foot.model.batched import BatchedFoot
from foot.model.solver import FitResult, Layout, levenberg_marquardt, prior_matrix, world_jacobian
from foot.geometry.toc import SurfaceQuery


@dataclass(frozen=True)
class FitConfig:
    """Hyperparameters of the surface fit (saved with every bake)."""

    n_points: int = 3000
    """Points sampled on the scan surface (and as many fixed samples on the model)."""
    rounds: int = 10
    """ICP rounds (correspondences refreshed each round)."""
    rigid_rounds: int = 2
    """First rounds that fit only rotation, scale and translation."""
    lm_iters: int = 4
    """Levenberg-Marquardt iterations per round."""
    shape_weight: float = 1e-9
    """Weight of the whitened shape latent's squared norm (squared metres per unit^2)."""
    pose_weight: float = 1e-9
    """Weight of the whitened pose latent's squared norm."""
    max_dist: float = 0.02
    """Pairs farther apart than this (metres) are ignored."""
    level: int = 2
    """Subdivision level of the model surface the scan samples are matched to."""
    seed: int = 0
    """Seed of the surface sampling."""


def initial_alignment(model: FootModel, verts: np.ndarray, side: str) -> tuple[float, np.ndarray]:
    """Scale and translation that match bounding boxes (heel, midline, floor)."""
    mv, _ = model.posed(side=side, level=0)
    s = float(np.ptp(verts[:, 0]) / np.ptp(mv[:, 0]))
    t = np.array([verts[:, 0].min() - s * mv[:, 0].min(),
                  np.median(verts[:, 1]) - s * np.median(mv[:, 1]),
                  verts[:, 2].min() - s * mv[:, 2].min()])
    return s, t


class SurfaceProblem:
    """Two-way point-to-plane residuals of FIND against scan samples (see module doc)."""

    def __init__(self, model: FootModel, side: str, pts: np.ndarray, nrm: np.ndarray,
                 cfg: FitConfig, rng: np.random.Generator):
        self.cfg = cfg
        self.foot = BatchedFoot(model)
        self.layout = Layout(len(model.shape.mean))
        self.sign = model.mirror_sign(side)
        self.P, self.N = pts, nrm
        self.tree = cKDTree(pts)
        self.dense_v, self.faces = model.surface(cfg.level)[0], model.surface_faces(cfg.level, side)
        self.dense = self.foot.fixed(self.dense_v)
        self.pick = rng.choice(len(self.dense_v), size=min(cfg.n_points, len(self.dense_v)), replace=False)
        self.prior_A, self.prior_b = prior_matrix(model, cfg.shape_weight, cfg.pose_weight)

    def surface_mesh(self, theta: np.ndarray) -> np.ndarray:
        """(V', 3) world vertices of the dense model surface at theta."""
        return self.dense.world(*self.layout.unpack(theta), self.sign)

    def match(self, theta: np.ndarray) -> None:
        """Refresh both sets of pairs at theta (scan samples pair with the nearest vertex of
        the dense model surface, on its vertex normal)."""
        mesh = self.surface_mesh(theta)
        d_sm, i_sm = cKDTree(mesh).query(self.P)
        keep_s = d_sm < self.cfg.max_dist
        d_ms, i_ms = self.tree.query(mesh[self.pick])
        keep_m = d_ms < self.cfg.max_dist
        # rows: model samples (target scan point, scan normal), then scan samples (model normal)
        self.target = np.concatenate([self.P[i_ms[keep_m]], self.P[keep_s]])
        self.normal = np.concatenate([self.N[i_ms[keep_m]], vertex_normals(mesh, self.faces)[i_sm[keep_s]]])
        n_m, n_s = max(int(keep_m.sum()), 1), max(int(keep_s.sum()), 1)
        self.w = np.concatenate([np.full(keep_m.sum(), 1 / np.sqrt(n_m)), np.full(keep_s.sum(), 1 / np.sqrt(n_s))])
        self.pts = self.dense.subset(np.concatenate([self.pick[keep_m], i_sm[keep_s]]))

    def update(self, theta: np.ndarray) -> None:
        """Weights are fixed within a round."""

    def residuals(self, theta: np.ndarray) -> np.ndarray:
        """(M + R,) weighted point-to-plane distances (metres) and the prior rows."""
        X = self.pts.world(*self.layout.unpack(theta), self.sign)
        r = ((X - self.target) * self.normal).sum(1) * self.w
        return np.concatenate([r, self.prior_A @ theta - self.prior_b])

    def jacobian(self, theta: np.ndarray, latents: bool = True) -> np.ndarray:
        """(M + R, P) Jacobian of :meth:`residuals` in the solver's parameterisation."""
        left = (self.normal * self.w[:, None])[:, None, :]  # d residual / d X, (M, 1, 3)
        _, J = world_jacobian(self.pts, self.layout, theta, self.sign, latents, left)
        return np.concatenate([J[:, 0], self.prior_A])

    def distances(self, theta: np.ndarray) -> np.ndarray:
        """(Ns,) distance of every scan sample to the model surface at theta."""
        return SurfaceQuery(self.surface_mesh(theta), self.faces).closest(self.P)[3]


def fit_to_surface(model: FootModel, verts: np.ndarray, faces: np.ndarray, side: str,
                   cfg: FitConfig = FitConfig()) -> FitResult:
    """Fit FIND to a mesh (verts (V, 3) metres, world frame) of a ``side`` foot.

    ``losses`` of the result holds the scan samples' distance to the fitted surface
    (``median_mm``, ``p95_mm``, ``rms_mm``) and the objective (``cost``).
    """
    rng = np.random.default_rng(cfg.seed)
    verts, faces = np.asarray(verts, float), np.asarray(faces)
    pts, face_idx = sample_surface(verts, faces, cfg.n_points, rng)
    prob = SurfaceProblem(model, side, pts, face_normals(verts, faces)[face_idx], cfg, rng)
    lay = prob.layout
    s0, t0 = initial_alignment(model, verts, side)
    theta = lay.pack(model.shape.mean, model.pose.mean, np.zeros(3), s0, t0)
    rigid, every = lay.mask("r", "s", "t"), np.ones(lay.size, dtype=bool)
    cost = np.inf
    for k in range(cfg.rounds):
        prob.match(theta)
        theta, cost = levenberg_marquardt(prob, theta, rigid if k < cfg.rigid_rounds else every, cfg.lm_iters)
    d = prob.distances(theta) * 1000
    losses = {"cost": float(cost), "median_mm": float(np.median(d)), "p95_mm": float(np.percentile(d, 95)),
              "rms_mm": float(np.sqrt(np.mean(d ** 2)))}
    return FitResult.from_theta(lay, theta, side, losses, len(pts))


