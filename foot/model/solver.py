"""The one parameter layout, Jacobian and Levenberg-Marquardt solver of every FIND fit.

Both fits (:mod:`foot.model.fit`: a scan by surface distance; ``reconstruct.optim``: FOCUS-O by
reprojection) minimise a sum of squared residuals over

    theta = [z_s (L), z_p (L), r (3), log s (1), t (3)]        (P = 2L + 7)

and share :func:`world_jacobian` (world points of fixed template points and their
derivatives), :func:`prior_rows` (the latent priors), :func:`apply_step` and
:func:`levenberg_marquardt`. The rotation columns are a left increment omega:
``Rot(r) <- Rot(omega) Rot(r)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np
import torch

from foot.model.numpy_model import FootModel
from foot.model.torch_model import FixedPoints, axis_angle_to_matrix
from foot.model.skeleton import rotation_to_axis_angle


@dataclass(frozen=True)
class Layout:
    """Where each parameter lives in theta, for latent size L."""

    L: int

    @property
    def size(self) -> int:
        return 2 * self.L + 7

    def unpack(self, theta: torch.Tensor):
        """theta -> (z_s (L,), z_p (L,), r (3,), s (), t (3,))."""
        L = self.L
        return theta[:L], theta[L:2 * L], theta[2 * L:2 * L + 3], theta[2 * L + 3].exp(), theta[2 * L + 4:]

    def pack(self, z_s, z_p, r, s: float, t) -> torch.Tensor:
        parts = [np.asarray(z_s, float), np.asarray(z_p, float), np.asarray(r, float),
                 np.array([np.log(float(s))]), np.asarray(t, float)]
        return torch.as_tensor(np.concatenate(parts), dtype=torch.float64)

    def mask(self, *names: str) -> torch.Tensor:
        """Boolean (P,) mask of the named blocks (z_s, z_p, r, s, t)."""
        L = self.L
        spans = {"z_s": (0, L), "z_p": (L, 2 * L), "r": (2 * L, 2 * L + 3), "s": (2 * L + 3, 2 * L + 4),
                 "t": (2 * L + 4, 2 * L + 7)}
        m = torch.zeros(self.size, dtype=torch.bool)
        for n in names:
            a, b = spans[n]
            m[a:b] = True
        return m


def world_jacobian(pts: FixedPoints, lay: Layout, theta: torch.Tensor, sign: float,
                   latents: bool = True):
    """World points X (N, 3) of the fixed template points at theta and dX / dtheta (N, 3, P);
    with ``latents=False`` the latent columns are left zero (not computed)."""
    z_s, z_p, r, s, t = lay.unpack(theta)
    if latents:
        x0, dx = pts.local_jacobian(z_s, z_p)
    else:
        x0 = pts.local(z_s, z_p)
        dx = torch.zeros(len(x0), 3, 2 * lay.L, dtype=x0.dtype)
    mirror = torch.tensor([1.0, sign, 1.0], dtype=x0.dtype)
    R = axis_angle_to_matrix(r)
    d = s * (x0 * mirror) @ R.T
    dX_dz = s * torch.einsum("ij,njk->nik", R, dx * mirror[None, :, None])
    zero = torch.zeros_like(d[:, 0])
    cross = torch.stack([torch.stack([zero, d[:, 2], -d[:, 1]], 1),
                         torch.stack([-d[:, 2], zero, d[:, 0]], 1),
                         torch.stack([d[:, 1], -d[:, 0], zero], 1)], 1)  # -[d]_x
    eye = torch.eye(3, dtype=d.dtype).expand(len(d), 3, 3)
    return d + t, torch.cat([dX_dz, cross, d[:, :, None], eye], 2)


def prior_matrix(model: FootModel, shape_weight: float, pose_weight: float) -> tuple[torch.Tensor, torch.Tensor]:
    """(R, P) rows ``A`` and (R,) offsets ``b``: the prior residual is ``A theta - b``
    (whitened latents times sqrt(weight))."""
    L = len(model.shape.mean)
    Ws, Wp = model.shape.whitening(), model.pose.whitening()
    A = np.zeros((len(Ws) + len(Wp), 2 * L + 7))
    A[:len(Ws), :L] = np.sqrt(shape_weight) * Ws
    A[len(Ws):, L:2 * L] = np.sqrt(pose_weight) * Wp
    b = np.concatenate([np.sqrt(shape_weight) * Ws @ model.shape.mean, np.sqrt(pose_weight) * Wp @ model.pose.mean])
    return torch.as_tensor(A), torch.as_tensor(b)


def apply_step(theta: torch.Tensor, delta: torch.Tensor, lay: Layout) -> torch.Tensor:
    """theta + delta, with the rotation block a left increment."""
    out = theta + delta
    a = 2 * lay.L
    R = axis_angle_to_matrix(delta[a:a + 3]) @ axis_angle_to_matrix(theta[a:a + 3])
    out[a:a + 3] = torch.as_tensor(rotation_to_axis_angle(R.numpy()), dtype=theta.dtype)
    return out


class LeastSquares(Protocol):
    """What :func:`levenberg_marquardt` needs of a problem."""

    layout: Layout

    def update(self, theta: torch.Tensor) -> None: ...          # refresh weights at theta
    def residuals(self, theta: torch.Tensor) -> torch.Tensor: ...  # (M,)
    def jacobian(self, theta: torch.Tensor, latents: bool) -> torch.Tensor: ...  # (M, P)


def levenberg_marquardt(prob: LeastSquares, theta: torch.Tensor, free: torch.Tensor, iters: int,
                        lam: float = 1e-3, rtol: float = 1e-5) -> tuple[torch.Tensor, float]:
    """LM over the ``free`` (P,) entries of theta, reweighting at every iteration; stops when an
    iteration lowers the objective by less than ``rtol`` (relative). Returns (theta, cost)."""
    theta = theta.clone()
    idx = torch.nonzero(free)[:, 0]
    latents = bool(free[:2 * prob.layout.L].any())
    cost = float("inf")
    with torch.no_grad():
        for _ in range(iters):
            prob.update(theta)
            r = prob.residuals(theta)
            before = cost = float(r @ r)
            J = prob.jacobian(theta, latents=latents)[:, idx]
            JtJ, g = J.T @ J, J.T @ r
            damp = torch.diag(torch.diag(JtJ).clamp_min(1e-12))
            while lam < 1e10:
                step = torch.zeros_like(theta)
                step[idx] = torch.linalg.solve(JtJ + lam * damp, -g)
                cand = apply_step(theta, step, prob.layout)
                r_new = prob.residuals(cand)
                if float(r_new @ r_new) < before:
                    theta, cost, lam = cand, float(r_new @ r_new), max(lam / 3, 1e-9)
                    break
                lam *= 4
            if not cost < before * (1 - rtol):
                break
    return theta, cost


@dataclass(frozen=True)
class FitResult:
    """Fitted FIND parameters (latents, axis-angle r, scale s, translation t metres), side,
    the objective per stage and the number of residual points."""

    z_s: np.ndarray
    z_p: np.ndarray
    r: np.ndarray
    s: float
    t: np.ndarray
    side: str
    losses: dict
    n_points: int

    @staticmethod
    def from_theta(lay: Layout, theta: torch.Tensor, side: str, losses: dict, n_points: int) -> "FitResult":
        z_s, z_p, r, s, t = (x.detach().numpy().copy() if x.ndim else float(x) for x in lay.unpack(theta))
        return FitResult(z_s, z_p, r, float(s), t, side, losses, int(n_points))

    def to_dict(self) -> dict:
        return {"z_s": self.z_s.tolist(), "z_p": self.z_p.tolist(), "r": self.r.tolist(), "s": self.s,
                "t": self.t.tolist(), "side": self.side, "losses": self.losses, "n_points": self.n_points}

    @staticmethod
    def from_dict(d: dict) -> "FitResult":
        return FitResult(np.asarray(d["z_s"], float), np.asarray(d["z_p"], float), np.asarray(d["r"], float),
                         float(d["s"]), np.asarray(d["t"], float), str(d["side"]), dict(d.get("losses", {})),
                         int(d.get("n_points", 0)))

    def mesh(self, model: FootModel, level: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Watertight model mesh at the fitted parameters: (verts (V, 3), faces (F, 3))."""
        kw = {} if level is None else {"level": level}
        return model.posed(self.z_s, self.z_p, self.r, self.s, self.t, side=self.side, **kw)
