"""Fit the foot model to a surface (a scan) by surface distance, as for baking a real scan.

Iterative closest points: correspondences between the model's vertices and points sampled
on the scan are refreshed between Levenberg-Marquardt solves of a point-to-plane objective over all
parameters (z_s, z_p, r, s, t). Regularisers keep z_s and z_p near zero.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch
from scipy.spatial import cKDTree

from .geometry import face_normals, sample_surface
from .model import FootModel, side_sign
from .model_torch import TorchFoot


@dataclass(frozen=True)
class FitConfig:
    """Hyperparameters of the surface fit."""

    n_points: int = 8000
    """Points sampled on the scan surface."""
    rounds: int = 12
    """ICP rounds (correspondences refreshed each round)."""
    lm_iters: int = 3
    """Levenberg-Marquardt iterations per round."""
    shape_reg: float = 1e-8
    """Weight of ||z_s||^2 (squared metres per unit^2)."""
    pose_reg: float = 1e-8
    """Weight of ||z_p||^2."""
    max_dist: float = 0.02
    """Correspondences farther than this (metres) are ignored."""
    seed: int = 0
    """Seed of the surface sampling."""


@dataclass
class FitResult:
    """Fitted parameters (numpy) and the final RMS surface distance (metres)."""

    z_s: np.ndarray
    z_p: np.ndarray
    r: np.ndarray
    s: float
    t: np.ndarray
    side: str
    rms: float

    def to_dict(self) -> dict:
        return {"z_s": self.z_s.tolist(), "z_p": self.z_p.tolist(), "r": self.r.tolist(),
                "s": self.s, "t": self.t.tolist(), "side": self.side, "rms": self.rms}


def _vertex_normals(v: torch.Tensor, faces: torch.Tensor) -> torch.Tensor:
    tri = v[faces]
    fn = torch.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0], dim=1)
    vn = torch.zeros_like(v).index_add_(0, faces.reshape(-1), fn.repeat_interleave(3, 0))
    return vn / vn.norm(dim=1, keepdim=True).clamp_min(1e-20)


def initial_alignment(model: FootModel, verts: np.ndarray, side: str) -> tuple[float, np.ndarray]:
    """Scale and translation that match bounding boxes (heel, midline, floor)."""
    mv, _ = model.posed(side=side)
    s = float(np.ptp(verts[:, 0]) / np.ptp(mv[:, 0]))
    t = np.array([verts[:, 0].min() - s * mv[:, 0].min(),
                  np.median(verts[:, 1]) - s * np.median(mv[:, 1]),
                  verts[:, 2].min() - s * mv[:, 2].min()])
    return s, t


class _Problem:
    """Point-to-plane ICP residuals of the model against scan samples, as a function of theta.

    theta = [z_s (K), z_p (5), r (3), log s (1), t (3)].
    """

    def __init__(self, model: FootModel, side: str, pts: np.ndarray, nrm: np.ndarray, cfg: FitConfig):
        self.foot = TorchFoot(model, torch.float64)
        self.sign = side_sign(side)
        self.faces = self.foot.faces_for(self.sign)
        self.K = model.n_shape
        self.P, self.N = torch.as_tensor(pts), torch.as_tensor(nrm)
        self.tree = cKDTree(pts)
        self.cfg = cfg

    def vertices(self, theta: torch.Tensor) -> torch.Tensor:
        K = self.K
        z_s, z_p, r = theta[None, :K], theta[None, K:K + 5], theta[None, K + 5:K + 8]
        return self.foot.vertices(z_s, z_p, r, theta[K + 8:K + 9].exp(), theta[None, K + 9:], self.sign)[0]

    def match(self, theta: torch.Tensor) -> None:
        """Refresh correspondences (model vertex <-> nearest scan sample, both ways)."""
        v = self.vertices(theta).detach().numpy()
        d_ms, self.i_ms = self.tree.query(v)
        d_sm, self.i_sm = cKDTree(v).query(self.P.numpy())
        self.keep_ms, self.keep_sm = d_ms < self.cfg.max_dist, d_sm < self.cfg.max_dist
        self.normals = _vertex_normals(self.vertices(theta).detach(), self.faces)

    def residuals(self, theta: torch.Tensor) -> torch.Tensor:
        mv = self.vertices(theta)
        ims, ism = self.i_ms[self.keep_ms], self.i_sm[self.keep_sm]
        r1 = ((mv[self.keep_ms] - self.P[ims]) * self.N[ims]).sum(1) / np.sqrt(len(ims))
        r2 = ((self.P[self.keep_sm] - mv[ism]) * self.normals[ism]).sum(1) / np.sqrt(len(ism))
        reg = torch.cat([np.sqrt(self.cfg.shape_reg) * theta[:self.K],
                         np.sqrt(self.cfg.pose_reg) * theta[self.K:self.K + 5]])
        return torch.cat([r1, r2, reg])


def levenberg_marquardt(fun, theta: torch.Tensor, iters: int, lam: float = 1e-3) -> tuple[torch.Tensor, float]:
    """Minimise ||fun(theta)||^2 by Levenberg-Marquardt with forward-mode Jacobians."""
    r = fun(theta)
    cost = float(r @ r)
    for _ in range(iters):
        J = torch.func.jacfwd(fun)(theta)
        JtJ, g = J.T @ J, J.T @ r
        damp = torch.diag(torch.diag(JtJ).clamp_min(1e-12))
        while lam < 1e8:
            step = torch.linalg.solve(JtJ + lam * damp, -g)
            r_new = fun(theta + step)
            new_cost = float(r_new @ r_new)
            if new_cost < cost:
                theta, r, cost, lam = theta + step, r_new, new_cost, max(lam / 3, 1e-9)
                break
            lam *= 4
    return theta, cost


def fit_to_surface(model: FootModel, verts: np.ndarray, faces: np.ndarray, side: str,
                   cfg: FitConfig = FitConfig()) -> FitResult:
    """Fit the model to a mesh (verts (V, 3) metres, world frame) of a ``side`` foot."""
    rng = np.random.default_rng(cfg.seed)
    verts, faces = np.asarray(verts, float), np.asarray(faces)
    pts, face_idx = sample_surface(verts, faces, cfg.n_points, rng)
    nrm = face_normals(verts, faces)[face_idx]
    prob = _Problem(model, side, pts, nrm, cfg)
    s0, t0 = initial_alignment(model, verts, side)
    theta = torch.zeros(model.n_shape + 12, dtype=torch.float64)
    theta[model.n_shape + 8] = np.log(s0)
    theta[model.n_shape + 9:] = torch.as_tensor(t0)
    cost = np.inf
    for _ in range(cfg.rounds):
        prob.match(theta)
        theta, cost = levenberg_marquardt(prob.residuals, theta, cfg.lm_iters)
    th = theta.numpy()
    K = model.n_shape
    return FitResult(z_s=th[:K], z_p=th[K:K + 5], r=th[K + 5:K + 8], s=float(np.exp(th[K + 8])),
                     t=th[K + 9:], side=side, rms=float(np.sqrt(cost / 2)))

