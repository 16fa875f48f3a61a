"""FOCUS-O: fit the parametric foot model to TOC correspondences (paper section 3.5).

Each sampled foot pixel (view v, pixel centre uv, TOC c with std sigma_c) is decoded to a
template surface point x1 (:class:`foot.toc.TocDecoder`), deformed by the model
x2 = F(x1; z_s, z_p, r, s, t) (:class:`foot.model_torch.TorchFoot`) and projected into its
view. The residual pi_v(x2) - uv is whitened by Sigma_px = J Sigma_c J^T + s0^2 I, with
J = d pixel / d TOC = D pi_v(x2) . A . diag(hi - lo), A the local linear part of F at x1
(s Rot(r) mirror sum_b w_b R_b: the TOC box scale maps a TOC offset to a template offset,
the blended bone rotations and the global similarity map it to the world). Weights are
refreshed at every iteration (iteratively reweighted least squares, with a Huber kernel).

Stage 1 fits (r, s, t) from a similarity (Umeyama) initialisation on triangulated matches;
stage 2 fits all parameters. The default solver is Levenberg-Marquardt with forward-mode
Jacobians; ``solver='adam'`` runs the paper's schedule on the same objective.
theta = [z_s (K), z_p (5), r (3), log s (1), t (3)].
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from foot.model import FootModel
from foot.model_torch import TorchFoot, axis_angle_to_matrix
from foot.toc import TocDecoder

from .config import OptimConfig
from .matching import sample_pixels
from .pointmodel import PointModel
from .similarity import initial_registration, rotation_to_axis_angle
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
        dt = torch.float64
        self.foot = TorchFoot(model, dt)
        self.sign = 1.0 if side == "right" else -1.0
        self.K = model.n_shape
        self.cfg = cfg
        cams = [v.camera for v in views]
        vi = torch.as_tensor(corr.view)
        self.Kc = torch.as_tensor(np.stack([c.K for c in cams]), dtype=dt)[vi]
        self.Rc = torch.as_tensor(np.stack([c.R for c in cams]), dtype=dt)[vi]
        self.tc = torch.as_tensor(np.stack([c.t for c in cams]), dtype=dt)[vi]
        self.uv = torch.as_tensor(corr.uv, dtype=dt)
        self.face = torch.as_tensor(corr.face, dtype=torch.long)
        self.bary = torch.as_tensor(corr.bary, dtype=dt)
        self.var_toc = torch.as_tensor(corr.toc_std, dtype=dt) ** 2
        self.box = torch.as_tensor(model.toc_hi - model.toc_lo, dtype=dt)
        self.n = len(corr.uv)
        self.pm = PointModel(self.foot, self.face, self.bary)
        margin = cfg.pose_margin
        self.lo = torch.cat([torch.full((self.K,), -cfg.shape_bound, dtype=dt),
                             torch.as_tensor(model.pose_limits[:, 0] - margin, dtype=dt)])
        self.hi = torch.cat([torch.full((self.K,), cfg.shape_bound, dtype=dt),
                             torch.as_tensor(model.pose_limits[:, 1] + margin, dtype=dt)])
        self.L = None  # (N, 3) whitening (a, b, c) and Huber weights, refreshed by update()
        self.h = torch.ones(self.n, dtype=dt)

    def unpack(self, theta: torch.Tensor):
        K = self.K
        return (theta[None, :K], theta[None, K:K + 5], theta[None, K + 5:K + 8],
                theta[K + 8:K + 9].exp(), theta[None, K + 9:K + 12])

    def points(self, theta: torch.Tensor) -> torch.Tensor:
        """(N, 3) deformed world points of the correspondences."""
        return self.pm(*self.unpack(theta), self.sign)

    def project(self, X: torch.Tensor):
        """World points (N, 3) -> pixels (N, 2) in each correspondence's view, and Xc (N, 3)."""
        Xc = torch.einsum("nij,nj->ni", self.Rc, X) + self.tc
        uvw = torch.einsum("nij,nj->ni", self.Kc, Xc)
        return uvw[:, :2] / uvw[:, 2:3], Xc

    def raw_residuals(self, theta: torch.Tensor) -> torch.Tensor:
        """(N, 2) reprojection residuals in pixels."""
        return self.project(self.points(theta))[0] - self.uv

    def update(self, theta: torch.Tensor) -> None:
        """Refresh Sigma_px whitening (uncertainty weighting) and Huber weights at theta."""
        with torch.no_grad():
            theta = theta.detach()
            if self.cfg.uncertainty:
                S = self._pixel_covariance(theta)
            else:
                S = torch.eye(2, dtype=theta.dtype).expand(self.n, 2, 2).clone()
            a = S[:, 0, 0].sqrt()
            b = S[:, 0, 1] / a
            c = (S[:, 1, 1] - b * b).clamp_min(1e-18).sqrt()
            self.L = torch.stack([a, b, c], 1)
            e = self._whiten(self.raw_residuals(theta)).norm(dim=1)
            d = self.cfg.robust_px
            self.h = torch.where(e <= d, torch.ones_like(e), (d / e.clamp_min(1e-12)).sqrt())

    def _pixel_covariance(self, theta: torch.Tensor) -> torch.Tensor:
        """(N, 2, 2) Sigma_px = J Sigma_toc J^T + s0^2 I, J = d pixel / d TOC (see module doc)."""
        z_s, z_p, r, s, t = self.unpack(theta)
        A = self.pm.blended_rotation(z_s[0], z_p[0])
        if self.sign < 0:
            A = torch.diag(torch.tensor([1.0, -1.0, 1.0], dtype=A.dtype)) @ A
        A = s * axis_angle_to_matrix(r)[0] @ A  # (N, 3, 3) d world / d template
        _, Xc = self.project(self.points(theta))
        J = self._dpix_dworld(Xc) @ A * self.box  # (N, 2, 3) d pixel / d TOC
        S = torch.einsum("nij,nj,nkj->nik", J, self.var_toc, J)
        return S + (self.cfg.px_std_floor ** 2) * torch.eye(2, dtype=S.dtype)

    def _whiten(self, r: torch.Tensor) -> torch.Tensor:
        a, b, c = self.L.unbind(1)
        e0 = r[:, 0] / a
        return torch.stack([e0, (r[:, 1] - b * e0) / c], 1)

    def residuals(self, theta: torch.Tensor) -> torch.Tensor:
        """Whitened, Huber-weighted residuals / sqrt(N) and the regulariser rows: the
        objective is their sum of squares."""
        e = self._whiten(self.raw_residuals(theta)) * self.h[:, None]
        K = self.K
        reg = torch.cat([np.sqrt(self.cfg.shape_reg) * theta[:K],
                         np.sqrt(self.cfg.pose_reg) * theta[K:K + 5]])
        return torch.cat([e.reshape(-1) / np.sqrt(self.n), reg])

    def jacobian(self, theta: torch.Tensor, fd_step: float = 1e-6) -> torch.Tensor:
        """(2N + K + 5, K + 12) Jacobian of :meth:`residuals` in the LM parameterisation:
        columns [z_s, z_p, omega, log s, t], with omega a left rotation increment
        (Rot(r) <- Rot(omega) Rot(r)); skinning columns from
        :meth:`PointModel.local_jacobian`, the rest analytic."""
        K = self.K
        with torch.no_grad():
            z_s, z_p, r, s, t = self.unpack(theta)
            zz = theta[:K + 5]
            x0, dx = self.pm.local_jacobian(zz[:K], zz[K:], fd_step)  # (N, 3), (N, 3, K + 5)
            mirror = torch.tensor([1.0, self.sign, 1.0], dtype=x0.dtype)
            Rm = axis_angle_to_matrix(r)[0]
            y = x0 * mirror
            X = s * y @ Rm.T + t[0]
            dX_dz = s * torch.einsum("ij,njk->nik", Rm, dx * mirror[None, :, None])
            d = X - t[0]
            zero = torch.zeros_like(d[:, 0])
            cross = torch.stack([torch.stack([zero, d[:, 2], -d[:, 1]], 1),
                                 torch.stack([-d[:, 2], zero, d[:, 0]], 1),
                                 torch.stack([d[:, 1], -d[:, 0], zero], 1)], 1)  # -[d]_x
            eye = torch.eye(3, dtype=d.dtype).expand(self.n, 3, 3)
            dX = torch.cat([dX_dz, cross, d[:, :, None], eye], 2)  # (N, 3, K + 12)
            _, Xc = self.project(X)
            D = self._dpix_dworld(Xc)
            dr = D @ dX  # (N, 2, P)
            a, b, c = self.L.unbind(1)
            e0 = dr[:, 0] / a[:, None]
            e1 = (dr[:, 1] - b[:, None] * e0) / c[:, None]
            Je = torch.stack([e0, e1], 1) * (self.h / np.sqrt(self.n))[:, None, None]
            Jreg = torch.zeros(K + 5, K + 12, dtype=d.dtype)
            Jreg[:K, :K] = np.sqrt(self.cfg.shape_reg) * torch.eye(K, dtype=d.dtype)
            Jreg[K:, K:K + 5] = np.sqrt(self.cfg.pose_reg) * torch.eye(5, dtype=d.dtype)
            return torch.cat([Je.reshape(2 * self.n, -1), Jreg], 0)

    def _dpix_dworld(self, Xc: torch.Tensor) -> torch.Tensor:
        """(N, 2, 3) d pixel / d world point at camera-frame points Xc (N, 3); zero skew."""
        iz = 1.0 / Xc[:, 2]
        f = torch.stack([self.Kc[:, 0, 0], self.Kc[:, 1, 1]], 1)
        zero = torch.zeros_like(iz)
        D = torch.stack([torch.stack([iz, zero, -Xc[:, 0] * iz * iz], 1),
                         torch.stack([zero, iz, -Xc[:, 1] * iz * iz], 1)], 1)
        return f[:, :, None] * D @ self.Rc

    def loss(self, theta: torch.Tensor) -> float:
        """Objective value at theta (weights refreshed at theta)."""
        self.update(theta)
        r = self.residuals(theta)
        return float(r @ r)


def apply_step(theta: torch.Tensor, delta: torch.Tensor, K: int,
               lo: torch.Tensor | None = None, hi: torch.Tensor | None = None) -> torch.Tensor:
    """theta + delta in the LM parameterisation (see :meth:`Problem.jacobian`), with
    z_s, z_p clamped to [lo, hi] ((K + 5,) each) when given."""
    out = theta + delta
    if lo is not None:
        out[:K + 5] = torch.maximum(torch.minimum(out[:K + 5], hi), lo)
    R = axis_angle_to_matrix(delta[None, K + 5:K + 8])[0] @ axis_angle_to_matrix(theta[None, K + 5:K + 8])[0]
    out[K + 5:K + 8] = torch.as_tensor(rotation_to_axis_angle(R.numpy()), dtype=theta.dtype)
    return out


def levenberg_marquardt(prob: Problem, theta: torch.Tensor, free: torch.Tensor, iters: int,
                        lam: float = 1e-3, rtol: float = 1e-5) -> torch.Tensor:
    """LM over the ``free`` (P,) bool entries of theta, reweighting at every iteration;
    stops when an iteration lowers the objective by less than ``rtol`` (relative)."""
    theta = theta.clone()
    idx = torch.nonzero(free)[:, 0]
    K = prob.K
    with torch.no_grad():
        for _ in range(iters):
            prob.update(theta)
            r = prob.residuals(theta)
            cost = float(r @ r)
            J = prob.jacobian(theta)[:, idx]
            JtJ, g = J.T @ J, J.T @ r
            damp = torch.diag(torch.diag(JtJ).clamp_min(1e-12))
            new_cost = cost
            while lam < 1e10:
                step = torch.zeros_like(theta)
                step[idx] = torch.linalg.solve(JtJ + lam * damp, -g)
                cand = apply_step(theta, step, K, prob.lo, prob.hi)
                r_new = prob.residuals(cand)
                new_cost = float(r_new @ r_new)
                if new_cost < cost:
                    theta = cand
                    lam = max(lam / 3, 1e-9)
                    break
                lam *= 4
            if not new_cost < cost * (1 - rtol):
                break
    return theta


def adam(prob: Problem, theta: torch.Tensor, free: torch.Tensor, steps: int, lr: float) -> torch.Tensor:
    """The paper's solver: Adam on the same objective, weights refreshed every step."""
    theta = theta.clone()
    param = theta[free].clone().requires_grad_(True)
    opt = torch.optim.Adam([param], lr=lr)
    for _ in range(steps):
        th = theta.clone()
        th[free] = param
        prob.update(th)
        r = prob.residuals(th)
        opt.zero_grad()
        (r @ r).backward()
        opt.step()
    theta[free] = param.detach()
    return theta


@dataclass(frozen=True)
class FitResult:
    """Fitted model parameters (metres, radians) and the objective per stage."""

    z_s: np.ndarray
    z_p: np.ndarray
    r: np.ndarray
    s: float
    t: np.ndarray
    side: str
    losses: dict
    n_corr: int

    def to_dict(self) -> dict:
        return {"z_s": self.z_s.tolist(), "z_p": self.z_p.tolist(), "r": self.r.tolist(),
                "s": self.s, "t": self.t.tolist(), "side": self.side, "losses": self.losses,
                "n_correspondences": self.n_corr}

    def mesh(self, model: FootModel) -> tuple[np.ndarray, np.ndarray]:
        """Watertight model mesh at the fitted parameters: (verts (V, 3), faces (F, 3))."""
        return model.posed(self.z_s, self.z_p, self.r, self.s, self.t, side=self.side)


def _theta(model: FootModel, r, s, t) -> torch.Tensor:
    th = torch.zeros(model.n_shape + 12, dtype=torch.float64)
    th[model.n_shape + 5:model.n_shape + 8] = torch.as_tensor(r)
    th[model.n_shape + 8] = float(np.log(s))
    th[model.n_shape + 9:] = torch.as_tensor(t)
    return th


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
    side, r0, s0, t0, rms0 = initial_registration(tmpl, init_world, cfg.side)
    n = min(cfg.n_samples, cfg.max_total // len(views)) if cfg.max_total > 0 else cfg.n_samples
    corr = sample_correspondences(views, decoder, n, cfg.toc_std_floor, rng)
    prob = Problem(model, views, corr, side, cfg)
    theta = _theta(model, r0, s0, t0)
    K = model.n_shape
    reg_only = torch.zeros(K + 12, dtype=torch.bool)
    reg_only[K + 5:] = True
    every = torch.ones(K + 12, dtype=torch.bool)
    losses = {"init": prob.loss(theta), "init_rms_m": rms0}
    for name, free, iters, steps in (("registration", reg_only, cfg.iters_reg, cfg.adam_steps[0]),
                                     ("all", every, cfg.iters_all, cfg.adam_steps[1])):
        if cfg.solver == "lm":
            theta = levenberg_marquardt(prob, theta, free, iters)
        elif cfg.solver == "adam":
            theta = adam(prob, theta, free, steps, cfg.adam_lr)
        else:
            raise ValueError(f"unknown solver {cfg.solver!r}: use 'lm' or 'adam'")
        losses[name] = prob.loss(theta)
    th = theta.numpy()
    return FitResult(z_s=th[:K].copy(), z_p=th[K:K + 5].copy(), r=th[K + 5:K + 8].copy(),
                     s=float(np.exp(th[K + 8])), t=th[K + 9:].copy(), side=side, losses=losses,
                     n_corr=prob.n)


def region_faces(model: FootModel, band: float = 0.004, cos: float = 0.7) -> dict:
    """Face indices of the fitted mesh's unobservable parts, picked on the rest template
    (the same faces in every fit): ``sole`` (centroid below ``band`` metres, facing down)
    and ``ankle_cap`` (within ``band`` of the top, facing up), e.g. to exclude them from an
    evaluation."""
    from foot.geometry import face_normals

    v, f = np.asarray(model.verts), np.asarray(model.faces)
    c, n = v[f].mean(1), face_normals(v, f)
    top = v[:, 2].max()
    return {"sole": np.nonzero((c[:, 2] < band) & (n[:, 2] < -cos))[0].tolist(),
            "ankle_cap": np.nonzero((c[:, 2] > top - band) & (n[:, 2] > cos))[0].tolist()}
