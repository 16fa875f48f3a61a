"""The foot model evaluated at fixed template surface points, with cheap Jacobians."""
from __future__ import annotations

import torch

from foot.model_torch import TorchFoot, axis_angle_to_matrix


class PointModel:
    """F evaluated only at fixed template surface points, equal to :meth:`TorchFoot.points`
    (bary-interpolation of linear-blend-skinned vertices; a test checks it to 1e-12 m) but
    without deforming every template vertex:

    x = sum_b R_b q_b(z_s) + omega_b t_b, with omega_b = sum_k bary_k w_kb and
    q_b = sum_k bary_k w_kb v_k(z_s), linear in z_s (precomputed); the joints are linear in
    z_s too; then mirror (left feet), s Rot(r), + t. Everything is a small matmul, so
    forward-mode Jacobians are cheap.
    """

    def __init__(self, foot: TorchFoot, face: torch.Tensor, bary: torch.Tensor):
        self.parents = foot.parents
        self.pose_map = foot.pose_map
        tri = foot.faces[face]  # (N, 3)
        bw = bary[:, :, None] * foot.weights[tri]  # (N, 3, B)
        N, _, B = bw.shape
        self.B = B
        self.omega = bw.sum(1)  # (N, B)
        self.q0 = torch.einsum("nkb,nki->nbi", bw, foot.verts[tri]).reshape(N, B * 3)
        Q = torch.einsum("nkb,cnki->nbic", bw, foot.shape_basis[:, tri])  # (N, B, 3, K)
        self.Q = Q.reshape(N * B * 3, -1)
        self.j0 = foot.joints_rest  # (B, 3)
        self.JQ = torch.einsum("jv,kvi->jik", foot.joint_regressor, foot.shape_basis)  # (B, 3, K)

    def bones(self, z_s: torch.Tensor, z_p: torch.Tensor):
        """Global bone rotations (B, 3, 3) and translations (B, 3) for (K,) shape, (5,) pose."""
        joints = self.j0 + self.JQ @ z_s
        local = axis_angle_to_matrix(torch.einsum("d,dji->ji", z_p, self.pose_map))
        Rs, ts = [], []
        for j, p in enumerate(self.parents):
            t_local = joints[j] - local[j] @ joints[j]
            if p < 0:
                Rs.append(local[j])
                ts.append(t_local)
            else:
                Rs.append(Rs[p] @ local[j])
                ts.append(Rs[p] @ t_local + ts[p])
        return torch.stack(Rs), torch.stack(ts)

    def shaped(self, z_s: torch.Tensor) -> torch.Tensor:
        """(K,) -> (N, B*3) bone-weighted rest positions q_b of the points."""
        return self.q0 + (self.Q @ z_s).reshape(self.q0.shape)

    def skin(self, q: torch.Tensor, Rg: torch.Tensor, tg: torch.Tensor) -> torch.Tensor:
        """(N, B*3) q, (B, 3, 3) rotations, (B, 3) translations -> (N, 3) skinned points."""
        return q @ Rg.transpose(1, 2).reshape(self.B * 3, 3) + self.omega @ tg

    def local(self, z_s: torch.Tensor, z_p: torch.Tensor) -> torch.Tensor:
        """(K,), (5,) -> skinned, unmirrored points (N, 3)."""
        return self.skin(self.shaped(z_s), *self.bones(z_s, z_p))

    def blended_rotation(self, z_s: torch.Tensor, z_p: torch.Tensor) -> torch.Tensor:
        """(N, 3, 3) sum_b omega_b R_b: the local linear part of the skinning at the points."""
        return torch.einsum("nb,bij->nij", self.omega, self.bones(z_s, z_p)[0])

    def local_jacobian(self, z_s: torch.Tensor, z_p: torch.Tensor, h: float = 1e-6):
        """Skinned points x (N, 3) and d x / d [z_s, z_p] (N, 3, K + 5).

        x is affine in z_s for a fixed pose: sum_b R_b Q_b plus the joints' shift of the
        bone translations (forward differences of the tiny bone chain, exact up to rounding);
        the pose columns are forward differences of the skinning with q fixed.
        """
        q = self.shaped(z_s)
        Rg, tg = self.bones(z_s, z_p)
        x0 = self.skin(q, Rg, tg)
        K = len(z_s)
        N = q.shape[0]
        d_shape = torch.einsum("bji,nbik->njk", Rg, self.Q.reshape(N, self.B, 3, K))
        eye = torch.eye(K, dtype=z_s.dtype) * h
        dt = torch.stack([(self.bones(z_s + eye[k], z_p)[1] - tg) / h for k in range(K)], -1)  # (B, 3, K)
        d_shape = d_shape + torch.einsum("nb,bik->nik", self.omega, dt)
        eye5 = torch.eye(5, dtype=z_p.dtype) * h
        d_pose = torch.stack([(self.skin(q, *self.bones(z_s, z_p + eye5[d])) - x0) / h
                              for d in range(5)], -1)
        return x0, torch.cat([d_shape, d_pose], -1)

    def __call__(self, z_s, z_p, r, s, t, sign: float) -> torch.Tensor:
        """(1, K), (1, 5), (1, 3), (1,), (1, 3) -> (N, 3) world points."""
        x = self.local(z_s[0], z_p[0])
        if sign < 0:
            x = x * torch.tensor([1.0, -1.0, 1.0], dtype=x.dtype)
        return s * x @ axis_angle_to_matrix(r)[0].T + t[0]
