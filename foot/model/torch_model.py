"""The foot model in torch: F(x1, z_s, z_p, r, s, t), batched and differentiable.

``F = s Rot(r) mirror(place(x1 + disp(x1; z_s, z_p))) + t`` (see :mod:`foot.model`).
Shapes: B parameter sets, N template points, L = 100 latent dims. Metres and radians.
``sign`` is +1 for the template's own footedness, -1 for the mirrored one (y -> -y).
"""
from __future__ import annotations

import copy

import numpy as np
import torch
from torch import nn

from foot.model.numpy_model import FootModel


def axis_angle_to_matrix(aa: torch.Tensor) -> torch.Tensor:
    """Rodrigues: (..., 3) axis-angle -> (..., 3, 3); smooth at zero (Taylor terms)."""
    theta2 = (aa * aa).sum(-1, keepdim=True)[..., None]
    small = theta2 < 1e-12
    theta2_safe = torch.where(small, torch.ones_like(theta2), theta2)
    theta = torch.sqrt(theta2_safe)
    a = torch.where(small, 1 - theta2 / 6, torch.sin(theta) / theta)
    b = torch.where(small, 0.5 - theta2 / 24, (1 - torch.cos(theta)) / theta2_safe)
    x, y, z = aa.unbind(-1)
    zero = torch.zeros_like(x)
    K = torch.stack([zero, -z, y, z, zero, -x, -y, x, zero], -1).reshape(aa.shape[:-1] + (3, 3))
    eye = torch.eye(3, dtype=aa.dtype, device=aa.device).expand_as(K)
    return eye + a * K + b * (K @ K)


class TorchFoot(nn.Module):
    """FIND's field and the model's placement on a device, and the deformation F."""

    def __init__(self, model: FootModel, dtype=torch.float32, device=None, field_dtype=None):
        super().__init__()
        self.field = copy.deepcopy(model.field).to(dtype=field_dtype or dtype, device=device)
        self.n_latent = int(model.shape.mean.shape[0])
        for name in ("verts", "place_R", "place_t", "toc_lo", "toc_hi"):
            self.register_buffer(name, torch.as_tensor(np.asarray(getattr(model, name)), dtype=dtype,
                                                       device=device))
        self.register_buffer("faces", torch.as_tensor(model.faces, dtype=torch.long, device=device))

    def template_points(self, face_idx: torch.Tensor, bary: torch.Tensor) -> torch.Tensor:
        """Template surface points given as (face (N,), barycentric (N, 3)): (N, 3)."""
        if bary.shape != (face_idx.shape[0], 3):
            raise ValueError(f"bary must be (N, 3) with N = {face_idx.shape[0]}, got {tuple(bary.shape)}")
        return torch.einsum("nk,nki->ni", bary.to(self.verts.dtype), self.verts[self.faces[face_idx]])

    def canonical(self, points: torch.Tensor, z_s: torch.Tensor, z_p: torch.Tensor) -> torch.Tensor:
        """(N, 3) template points, (B, L) latents -> (B, N, 3) world points, native side, rest
        placement."""
        points = points.to(self.verts.dtype)
        feat = self.field.encode(points.to(self.field_dtype))
        B, N = z_s.shape[0], points.shape[0]
        zs = z_s[:, None].expand(B, N, -1).reshape(B * N, -1)
        zp = z_p[:, None].expand(B, N, -1).reshape(B * N, -1)
        disp = self.field.displacement(feat.repeat(B, 1), zs.to(feat.dtype), zp.to(feat.dtype))
        return self.placed(points, disp.reshape(B, N, 3).to(points.dtype))

    def placed(self, points: torch.Tensor, disp: torch.Tensor) -> torch.Tensor:
        """Template points (..., 3) moved by FIND's displacement (..., 3), in the world frame."""
        return (points + disp) @ self.place_R.T + self.place_t

    @property
    def field_dtype(self) -> torch.dtype:
        """The field's dtype (float32 fields run fits twice as fast; the rest stays float64)."""
        return self.field.B.dtype

    @staticmethod
    def transform(x: torch.Tensor, r: torch.Tensor, s: torch.Tensor, t: torch.Tensor,
                  sign: float = 1.0) -> torch.Tensor:
        """(B, N, 3) native-side points -> ``s Rot(r) mirror(x) + t`` for (B, 3), (B,), (B, 3)."""
        if sign < 0:
            x = x * torch.tensor([1.0, -1.0, 1.0], dtype=x.dtype, device=x.device)
        return s[:, None, None] * torch.einsum("bij,bnj->bni", axis_angle_to_matrix(r), x) + t[:, None]

    def _check(self, z_s, z_p, r, s, t) -> None:
        B, L = z_s.shape[0], self.n_latent
        want = {"z_s": (z_s, (B, L)), "z_p": (z_p, (B, L)), "r": (r, (B, 3)), "s": (s, (B,)), "t": (t, (B, 3))}
        for name, (x, shape) in want.items():
            if tuple(x.shape) != shape:
                raise ValueError(f"{name} must have shape {shape}, got {tuple(x.shape)}")

    def forward(self, points: torch.Tensor, z_s, z_p, r, s, t, sign: float = 1.0) -> torch.Tensor:
        """F at (N, 3) template-surface points for B parameter sets: (B, N, 3) world points."""
        self._check(z_s, z_p, r, s, t)
        return self.transform(self.canonical(points, z_s, z_p), r, s, t, sign)

    def points(self, face_idx: torch.Tensor, bary: torch.Tensor, z_s, z_p, r, s, t,
               sign: float = 1.0) -> torch.Tensor:
        """F at template points given as (face (N,), barycentric (N, 3)): (B, N, 3)."""
        return self(self.template_points(face_idx, bary), z_s, z_p, r, s, t, sign)

    def fixed(self, points: torch.Tensor) -> "FixedPoints":
        """F restricted to fixed template points, with their features computed once."""
        return FixedPoints(self, points)


class FixedPoints:
    """F at fixed template points (features cached) with exact latent Jacobians, for fits.

    ``local(z_s, z_p)`` (L,), (L,) -> (N, 3) native-side world points at the rest placement;
    ``local_jacobian`` adds d local / d [z_s, z_p] (N, 3, 2L).
    """

    def __init__(self, foot: TorchFoot, points: torch.Tensor, feat: torch.Tensor | None = None):
        self.foot = foot
        self.points = points
        if feat is None:
            with torch.no_grad():
                feat = foot.field.encode(points.to(foot.field_dtype))
        self.feat = feat
        self._memo = None

    def subset(self, idx) -> "FixedPoints":
        """The points ``idx`` (index array), features reused."""
        idx = torch.as_tensor(idx, dtype=torch.long)
        return FixedPoints(self.foot, self.points[idx], self.feat[idx])

    def local(self, z_s: torch.Tensor, z_p: torch.Tensor) -> torch.Tensor:
        if z_s.requires_grad or z_p.requires_grad:
            return self._local(z_s, z_p)
        key = torch.cat([z_s, z_p])
        if self._memo is None or not torch.equal(self._memo[0], key):  # rigid-only steps reuse it
            self._memo = (key.clone(), self._local(z_s, z_p))
        return self._memo[1]

    def _local(self, z_s: torch.Tensor, z_p: torch.Tensor) -> torch.Tensor:
        f, dt = self.foot, self.feat.dtype
        disp = f.field.displacement(self.feat, z_s.to(dt), z_p.to(dt)).to(self.points.dtype)
        return f.placed(self.points, disp)

    def local_jacobian(self, z_s: torch.Tensor, z_p: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        f, dt = self.foot, self.feat.dtype
        disp, J = f.field.displacement_jacobian(self.feat, z_s.to(dt), z_p.to(dt))
        disp, J = disp.to(self.points.dtype), J.to(self.points.dtype)
        return f.placed(self.points, disp), torch.einsum("ij,njk->nik", f.place_R, J)

    def world(self, z_s, z_p, r, s, t, sign: float = 1.0) -> torch.Tensor:
        """(L,), (L,), (3,), scalar, (3,) -> (N, 3) world points."""
        return TorchFoot.transform(self.local(z_s, z_p)[None], r[None], s.reshape(1), t[None], sign)[0]
