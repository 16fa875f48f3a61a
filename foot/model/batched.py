"""The foot model's F(x1, z_s, z_p, r, s, t) at template points, batched over parameter sets,
and at fixed points with exact latent Jacobians (the fits' evaluator).

``F = s Rot(r) mirror(place(x1 + disp(x1; z_s, z_p))) + t`` (see :mod:`foot.model`).
Shapes: B parameter sets, N template points, L = 100 latent dims. Metres and radians; float64,
except FIND's field (float32 by default: fits run twice as fast).
``sign`` is +1 for the template's own footedness, -1 for the mirrored one (y -> -y).
"""
from __future__ import annotations

import numpy as np

from foot.model.numpy_model import FootModel
from foot.model.skeleton import rodrigues


class BatchedFoot:
    """FIND's field at ``field_dtype`` and the model's placement, and the deformation F."""

    def __init__(self, model: FootModel, field_dtype=np.float32):
        self.model = model
        self.field = model.field.astype(field_dtype)
        self.n_latent = int(model.shape.mean.shape[0])

    def template_points(self, face_idx: np.ndarray, bary: np.ndarray) -> np.ndarray:
        """Template surface points given as (face (N,), barycentric (N, 3)): (N, 3)."""
        face_idx, bary = np.asarray(face_idx), np.asarray(bary, float)
        if bary.shape != (len(face_idx), 3):
            raise ValueError(f"bary must be (N, 3) with N = {len(face_idx)}, got {bary.shape}")
        m = self.model
        return np.einsum("nk,nki->ni", bary, m.verts[m.faces[face_idx]])

    def canonical(self, points: np.ndarray, z_s: np.ndarray, z_p: np.ndarray) -> np.ndarray:
        """(N, 3) template points, (B, L) latents -> (B, N, 3) world points, native side, rest
        placement."""
        points = np.asarray(points, float)
        feat = self.field.encode(points)
        disp = [self.field.displacement(feat, a, b) for a, b in zip(z_s, z_p)]
        return self.placed(points, np.stack(disp).astype(float))

    def placed(self, points: np.ndarray, disp: np.ndarray) -> np.ndarray:
        """Template points (..., 3) moved by FIND's displacement (..., 3), in the world frame."""
        return self.model.to_world(points + disp)

    @staticmethod
    def transform(x: np.ndarray, r: np.ndarray, s: np.ndarray, t: np.ndarray,
                  sign: float = 1.0) -> np.ndarray:
        """(B, N, 3) native-side points -> ``s Rot(r) mirror(x) + t`` for (B, 3), (B,), (B, 3)."""
        x = x * np.array([1.0, sign, 1.0])
        return s[:, None, None] * np.einsum("bij,bnj->bni", rodrigues(r), x) + t[:, None]

    def _check(self, z_s, z_p, r, s, t) -> None:
        B, L = len(z_s), self.n_latent
        want = {"z_s": (z_s, (B, L)), "z_p": (z_p, (B, L)), "r": (r, (B, 3)), "s": (s, (B,)), "t": (t, (B, 3))}
        for name, (x, shape) in want.items():
            if np.shape(x) != shape:
                raise ValueError(f"{name} must have shape {shape}, got {np.shape(x)}")

    def __call__(self, points: np.ndarray, z_s, z_p, r, s, t, sign: float = 1.0) -> np.ndarray:
        """F at (N, 3) template-surface points for B parameter sets: (B, N, 3) world points."""
        self._check(z_s, z_p, r, s, t)
        x = self.canonical(points, z_s, z_p)
        return self.transform(x, np.asarray(r, float), np.asarray(s, float), np.asarray(t, float), sign)

    def points(self, face_idx: np.ndarray, bary: np.ndarray, z_s, z_p, r, s, t,
               sign: float = 1.0) -> np.ndarray:
        """F at template points given as (face (N,), barycentric (N, 3)): (B, N, 3)."""
        return self(self.template_points(face_idx, bary), z_s, z_p, r, s, t, sign)

    def fixed(self, points: np.ndarray) -> "FixedPoints":
        """F restricted to fixed template points, with their features computed once."""
        return FixedPoints(self, points)


class FixedPoints:
    """F at fixed template points (features cached) with exact latent Jacobians, for fits.

    ``local(z_s, z_p)`` (L,), (L,) -> (N, 3) native-side world points at the rest placement;
    ``local_jacobian`` adds d local / d [z_s, z_p] (N, 3, 2L).
    """

    def __init__(self, foot: BatchedFoot, points: np.ndarray, feat: np.ndarray | None = None):
        self.foot = foot
        self.points = np.asarray(points, float)
        self.feat = foot.field.encode(self.points) if feat is None else feat
        self._memo = None

    def subset(self, idx) -> "FixedPoints":
        """The points ``idx`` (index array), features reused."""
        idx = np.asarray(idx, dtype=np.int64)
        return FixedPoints(self.foot, self.points[idx], self.feat[idx])

    def _pass(self, z_s: np.ndarray, z_p: np.ndarray) -> tuple:
        """(local points, the field's forward pass) at these latents, kept for the last
        latents asked: rigid-only steps reuse them, and the Jacobian at the step just
        accepted back-propagates the pass its residuals made."""
        key = np.concatenate([z_s, z_p])
        if self._memo is None or not np.array_equal(self._memo[0], key):
            disp, forward = self.foot.field.displacement_pass(self.feat, z_s, z_p)
            self._memo = (key, self.foot.placed(self.points, disp.astype(float)), forward)
        return self._memo[1:]

    def local(self, z_s: np.ndarray, z_p: np.ndarray) -> np.ndarray:
        return self._pass(z_s, z_p)[0]

    def local_jacobian(self, z_s: np.ndarray, z_p: np.ndarray,
                       left: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """``local`` (N, 3) and d local / d [z_s, z_p] (N, 3, 2L), or with ``left`` (N, K, 3)
        the Jacobian of ``left @ local`` (N, K, 2L)."""
        R = self.foot.model.place_R
        x, forward = self._pass(z_s, z_p)
        J = self.foot.field.backpropagate(forward, R[None] if left is None else left @ R)
        return x, J.astype(float)

    def world(self, z_s, z_p, r, s, t, sign: float = 1.0) -> np.ndarray:
        """(L,), (L,), (3,), scalar, (3,) -> (N, 3) world points."""
        x = self.local(z_s, z_p)[None]
        return BatchedFoot.transform(x, np.asarray(r)[None], np.reshape(s, 1), np.asarray(t)[None], sign)[0]
