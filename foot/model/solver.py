"""The one parameter layout, Jacobian and Levenberg-Marquardt solver of every FIND fit.

Both fits (:mod:`foot.model.fit`: a scan by surface distance; ``reconstruct.optim``: FOCUS-O by
reprojection) minimise a sum of squared residuals over

    theta = [z_s (L), z_p (L), r (3), log s (1), t (3)]        (P = 2L + 7)

and share :func:`world_jacobian` (world points of fixed template points and their
derivatives), :func:`prior_matrix` (the latent priors), :func:`apply_step` and
:func:`levenberg_marquardt`. The rotation columns are a left increment omega:
``Rot(r) <- Rot(omega) Rot(r)``.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from foot.model.batched import FixedPoints
from foot.model.numpy_model import FootModel
from foot.model.skeleton import rodrigues, rotation_to_axis_angle


@dataclass(frozen=True)
class Layout:
    """Where each parameter lives in theta, for latent size L."""

    L: int

    @property
    def size(self) -> int:
        return 2 * self.L + 7

    def unpack(self, theta: np.ndarray):
        """theta (P,) -> (z_s (L,), z_p (L,), r (3,), s (), t (3,))."""
        L = self.L
        return theta[:L], theta[L:2 * L], theta[2 * L:2 * L + 3], np.exp(theta[2 * L + 3]), theta[2 * L + 4:]

    def pack(self, z_s, z_p, r, s: float, t) -> np.ndarray:
        """(P,) float64 theta of the parameters (s > 0)."""
        parts = [np.asarray(z_s, float), np.asarray(z_p, float), np.asarray(r, float),
                 np.array([np.log(float(s))]), np.asarray(t, float)]
        return np.concatenate(parts)

    def mask(self, *names: str) -> np.ndarray:
        """Boolean (P,) mask of the named blocks (z_s, z_p, r, s, t)."""
        L = self.L
        spans = {"z_s": (0, L), "z_p": (L, 2 * L), "r": (2 * L, 2 * L + 3), "s": (2 * L + 3, 2 * L + 4),
                 "t": (2 * L + 4, 2 * L + 7)}
        m = np.zeros(self.size, dtype=bool)
        for n in names:
            a, b = spans[n]
            m[a:b] = True
        return m


def world_jacobian(pts: FixedPoints, lay: Layout, theta: np.ndarray, sign: float,
                   latents: bool = True, left: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """World points X (N, 3) of the fixed template points at theta (P,) and dX / dtheta
    (N, 3, P), metres; with ``left`` (N, K, 3), d (left @ X) / dtheta (N, K, P) (a fit's K
    residual rows per point, for K/3 of the field's cost). With ``latents=False`` the latent
    columns are left zero (not computed)."""
    z_s, z_p, r, s, t = lay.unpack(theta)
    n, a = len(pts.points), 2 * lay.L
    G = np.broadcast_to(np.eye(3), (n, 3, 3)) if left is None else np.asarray(left, float)
    M = s * rodrigues(r) * [1.0, sign, 1.0]  # d world / d local: s Rot(r) mirror
    J = np.zeros((n, G.shape[1], lay.size))
    if latents:
        x0, J[:, :, :a] = pts.local_jacobian(z_s, z_p, G @ M)
    else:
        x0 = pts.local(z_s, z_p)
    d = x0 @ M.T
    J[:, :, a:a + 3] = np.cross(d[:, None, :], G)       # G (-[d]_x): the left increment omega
    J[:, :, a + 3] = np.einsum("nkj,nj->nk", G, d)      # log s
    J[:, :, a + 4:] = G                                 # t
    return d + t, J


def prior_matrix(model: FootModel, shape_weight: float, pose_weight: float) -> tuple[np.ndarray, np.ndarray]:
    """(R, P) rows ``A`` and (R,) offsets ``b``: the prior residual is ``A theta - b``
    (whitened latents times sqrt(weight))."""
    L = len(model.shape.mean)
    Ws, Wp = model.shape.whitening(), model.pose.whitening()
    A = np.zeros((len(Ws) + len(Wp), 2 * L + 7))
    A[:len(Ws), :L] = np.sqrt(shape_weight) * Ws
    A[len(Ws):, L:2 * L] = np.sqrt(pose_weight) * Wp
    b = np.concatenate([np.sqrt(shape_weight) * Ws @ model.shape.mean, np.sqrt(pose_weight) * Wp @ model.pose.mean])
    return A, b


def apply_step(theta: np.ndarray, delta: np.ndarray, lay: Layout) -> np.ndarray:
    """theta + delta (P,), with the rotation block a left increment."""
    out = theta + delta
    a = 2 * lay.L
    out[a:a + 3] = rotation_to_axis_angle(rodrigues(delta[a:a + 3]) @ rodrigues(theta[a:a + 3]))
    return out


def rotation_jacobian(r: np.ndarray) -> np.ndarray:
    """(3, 3) d omega / d r: how the left increment omega of :func:`apply_step` moves with the
    axis-angle r (3,) itself (SO(3)'s left Jacobian); a gradient in omega times it is the
    gradient in r."""
    K = np.cross(np.eye(3), r)  # [r]_x
    th2 = float(r @ r)
    if th2 < 1e-12:
        return np.eye(3) + K / 2 + K @ K / 6
    th = np.sqrt(th2)
    return np.eye(3) + (1 - np.cos(th)) / th2 * K + (th - np.sin(th)) / (th2 * th) * K @ K


class LeastSquares(Protocol):
    """What :func:`levenberg_marquardt` needs of a problem."""

    layout: Layout

    def update(self, theta: np.ndarray) -> None: ...          # refresh weights at theta
    def residuals(self, theta: np.ndarray) -> np.ndarray: ...  # (M,)
    def jacobian(self, theta: np.ndarray, latents: bool) -> np.ndarray: ...  # (M, P)


def levenberg_marquardt(prob: LeastSquares, theta: np.ndarray, free: np.ndarray, iters: int,
                        lam: float = 1e-3, rtol: float = 1e-5) -> tuple[np.ndarray, float]:
    """LM over the ``free`` (P,) entries of theta, reweighting at every iteration; stops when an
    iteration lowers the objective by less than ``rtol`` (relative). Returns (theta, cost).

    The damping follows the gain ratio rho (actual over predicted decrease; Nielsen's rule,
    Madsen, Nielsen & Tingleff 2004, eq. 2.21): an accepted step scales lambda by
    max(1/3, 1 - (2 rho - 1)^3), a rejected one by nu, which doubles while steps fail. Cutting
    lambda by 3 after every accepted step instead made the next try fail about every other
    iteration, each failure a forward pass of the model more."""
    theta = np.array(theta, float)
    idx = np.flatnonzero(free)
    latents = bool(free[:2 * prob.layout.L].any())
    cost, nu = float("inf"), 2.0
    for _ in range(iters):
        prob.update(theta)
        r = prob.residuals(theta)
        before = cost = float(r @ r)
        J = prob.jacobian(theta, latents=latents)[:, idx]
        JtJ, g = J.T @ J, J.T @ r
        damp = np.maximum(np.diag(JtJ), 1e-12)
        while lam < 1e10:
            h = np.linalg.solve(JtJ + lam * np.diag(damp), -g)
            step = np.zeros_like(theta)
            step[idx] = h
            cand = apply_step(theta, step, prob.layout)
            r_new = prob.residuals(cand)
            new = float(r_new @ r_new)
            if new < before:
                predicted = float(h @ (JtJ @ h) + 2.0 * lam * (h * damp) @ h)  # |r|^2 - |r + J h|^2
                rho = (before - new) / max(predicted, 1e-300)
                theta, cost = cand, new
                lam, nu = max(lam * max(1 / 3, 1 - (2 * rho - 1) ** 3), 1e-9), 2.0
                break
            lam, nu = lam * nu, 2 * nu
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
    def from_theta(lay: Layout, theta: np.ndarray, side: str, losses: dict, n_points: int) -> "FitResult":
        z_s, z_p, r, s, t = (x.copy() if np.ndim(x) else float(x) for x in lay.unpack(theta))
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
