"""The foot model in torch: F(x1, z_s, z_p, r, s, t), batched and differentiable.

Shapes: B = batch of parameter sets, V = template vertices, N = query points, K = shape dims.
All tensors are in metres and radians. ``side`` is +1 (right) or -1 (left; mirrored y).
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from .model import FootModel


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
    """Buffers of a :class:`FootModel` on a device, and the deformation F."""

    def __init__(self, model: FootModel, dtype=torch.float32, device=None):
        super().__init__()
        self.parents = [int(p) for p in model.parents]
        self.n_shape = model.n_shape
        for name in ("verts", "shape_basis", "weights", "joints_rest", "joint_regressor", "pose_map",
                     "toc_lo", "toc_hi"):
            self.register_buffer(name, torch.as_tensor(np.asarray(getattr(model, name)), dtype=dtype,
                                                       device=device))
        self.register_buffer("faces", torch.as_tensor(model.faces, dtype=torch.long, device=device))

    def _check(self, z_s, z_p, r, s, t) -> int:
        B = z_s.shape[0]
        want = {"z_s": (z_s, (B, self.n_shape)), "z_p": (z_p, (B, 5)), "r": (r, (B, 3)),
                "s": (s, (B,)), "t": (t, (B, 3))}
        for name, (x, shape) in want.items():
            if tuple(x.shape) != shape:
                raise ValueError(f"{name} must have shape {shape}, got {tuple(x.shape)}")
        return B

    def shaped(self, z_s: torch.Tensor) -> torch.Tensor:
        """(B, K) -> (B, V, 3) rest-pose vertices."""
        return self.verts + torch.einsum("bk,kvi->bvi", z_s, self.shape_basis)

    def bone_transforms(self, z_s: torch.Tensor, z_p: torch.Tensor, v_shaped: torch.Tensor):
        """Global bone rotations (B, J, 3, 3) and translations (B, J, 3)."""
        joints = self.joints_rest + torch.einsum("jv,bvi->bji", self.joint_regressor, v_shaped - self.verts)
        local = axis_angle_to_matrix(torch.einsum("bd,dji->bji", z_p, self.pose_map))
        Rs, ts = [], []
        for j, p in enumerate(self.parents):
            t_local = joints[:, j] - (local[:, j] @ joints[:, j, :, None])[..., 0]
            if p < 0:
                Rs.append(local[:, j]); ts.append(t_local)
            else:
                Rs.append(Rs[p] @ local[:, j]); ts.append((Rs[p] @ t_local[..., None])[..., 0] + ts[p])
        return torch.stack(Rs, 1), torch.stack(ts, 1)

    def vertices(self, z_s, z_p, r, s, t, side: float = 1.0) -> torch.Tensor:
        """All deformed vertices: (B, V, 3) in the world frame."""
        self._check(z_s, z_p, r, s, t)
        v = self.shaped(z_s)
        Rg, tg = self.bone_transforms(z_s, z_p, v)
        per_bone = torch.einsum("bjik,bvk->bvji", Rg, v) + tg[:, None]
        v = torch.einsum("vj,bvji->bvi", self.weights, per_bone)
        if side < 0:
            v = v * torch.tensor([1.0, -1.0, 1.0], dtype=v.dtype, device=v.device)
        R = axis_angle_to_matrix(r)
        return s[:, None, None] * torch.einsum("bij,bvj->bvi", R, v) + t[:, None]

    def points(self, face_idx: torch.Tensor, bary: torch.Tensor, z_s, z_p, r, s, t,
               side: float = 1.0) -> torch.Tensor:
        """Deformed template surface points given as (face (N,), barycentric (N, 3)): (B, N, 3)."""
        if bary.shape != (face_idx.shape[0], 3):
            raise ValueError(f"bary must be (N, 3) with N = {face_idx.shape[0]}, got {tuple(bary.shape)}")
        v = self.vertices(z_s, z_p, r, s, t, side)
        tri = v[:, self.faces[face_idx]]  # (B, N, 3, 3)
        return torch.einsum("nk,bnki->bni", bary.to(v.dtype), tri)

    def faces_for(self, side: float = 1.0) -> torch.Tensor:
        """(F, 3) faces with outward winding for the given side."""
        return self.faces if side > 0 else self.faces.flip(1)
