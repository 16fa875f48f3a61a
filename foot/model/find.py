"""FIND's neural field in torch, with its weights read from the authors' ONNX export.

The field (Boyne, Charles & Cipolla, BMVC 2022; graph in ``foot/data/find/README.md``) maps a
template point p (metres, the template's own frame) and latents to a displacement and a
colour:

    enc(p)  = [p, sin(2 pi p B), cos(2 pi p B)]           (515,)   B: (3, 256) constant
    base(p) = ReLU MLP 515 -> 256 x 5                      (256,)   independent of the latents
    disp    = 0.1 tanh(MLP_disp([base, z_shape, z_pose]))  (3,)     metres
    col     = 0.5 (tanh(MLP_col([base, z_tex])) + 1)       (3,)     RGB in (0, 1)

The deformed point is ``p + disp``. Everything is per point, so any template-surface points
can be evaluated. ``base`` does not depend on the latents: fits compute it once
(:meth:`FindField.encode`) and reuse it. Shapes: N points, L = 100 latent dims.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
import torch
from onnx import numpy_helper
from torch import nn

LATENT_DIM = 100
#: the export's node names of the positional-encoding constants, found by op position
_DISP_SCALE = 0.1


def read_onnx_weights(path) -> dict[str, np.ndarray]:
    """The initialisers (weights, biases) and the encoding constants of FIND's ONNX file.

    Returns a dict with every ``base.* / mlp_disp.* / mlp_col.*`` tensor and ``B`` (3, 256),
    ``freq`` (the scalar 2 pi). Errors name the file.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"FIND model file not found: {path}")
    try:
        graph = onnx.load(str(path)).graph
    except Exception as e:  # protobuf raises several kinds
        raise ValueError(f"{path}: not a readable ONNX file ({e})") from None
    out = {t.name: numpy_helper.to_array(t).astype(np.float32) for t in graph.initializer
           if t.name.startswith(("base.", "mlp_disp.", "mlp_col."))}
    consts = [numpy_helper.to_array(n.attribute[0].t) for n in graph.node if n.op_type == "Constant"]
    mats = [c for c in consts if c.shape == (3, 256)]
    # the first scalar constant multiplies p B (2 pi); the others are 0.1, 1, 0.5 of the heads
    scalars = [float(c) for c in consts if c.ndim == 0]
    if len(mats) != 1 or not scalars or "mlp_disp.6.weight" not in out:
        raise ValueError(f"{path}: not FIND's field graph (positional encoding or heads missing)")
    out["B"], out["freq"] = mats[0].astype(np.float32), np.float32(scalars[0])
    return out


def _mlp(weights: dict, prefix: str, layers: int) -> nn.Sequential:
    mods: list[nn.Module] = []
    for k in range(layers):
        w = torch.as_tensor(weights[f"{prefix}.{2 * k}.weight"])
        lin = nn.Linear(w.shape[1], w.shape[0])
        with torch.no_grad():
            lin.weight.copy_(w)
            lin.bias.copy_(torch.as_tensor(weights[f"{prefix}.{2 * k}.bias"]))
        mods += [lin, nn.ReLU()]
    return nn.Sequential(*mods)


class FindField(nn.Module):
    """The FIND field (see module doc); parameters frozen (``requires_grad=False``)."""

    def __init__(self, weights: dict[str, np.ndarray]):
        super().__init__()
        self.register_buffer("B", torch.as_tensor(weights["B"]))
        self.freq = float(weights["freq"])
        self.base = _mlp(weights, "base", 5)
        self.disp_mlp = _mlp(weights, "mlp_disp", 4)[:-1]   # no ReLU after the last layer
        self.col_mlp = _mlp(weights, "mlp_col", 4)[:-1]
        for p in self.parameters():
            p.requires_grad_(False)

    @classmethod
    def from_onnx(cls, path) -> "FindField":
        return cls(read_onnx_weights(path))

    def encode(self, points: torch.Tensor) -> torch.Tensor:
        """(N, 3) template points -> (N, 256) latent-independent features."""
        if points.ndim != 2 or points.shape[1] != 3:
            raise ValueError(f"points must be (N, 3), got {tuple(points.shape)}")
        x = points @ self.B.to(points.dtype) * self.freq
        return self.base(torch.cat([points, torch.sin(x), torch.cos(x)], 1))

    def _latents(self, feat: torch.Tensor, *zs: torch.Tensor) -> torch.Tensor:
        cols = [feat]
        for z in zs:
            if z.shape[-1] != LATENT_DIM:
                raise ValueError(f"latents must have {LATENT_DIM} entries, got {tuple(z.shape)}")
            cols.append(z.to(feat.dtype).expand(feat.shape[0], LATENT_DIM) if z.ndim == 1 else z)
        return torch.cat(cols, 1)

    def displacement(self, feat: torch.Tensor, z_shape: torch.Tensor, z_pose: torch.Tensor) -> torch.Tensor:
        """(N, 256) features, (L,) or (N, L) latents -> (N, 3) displacement, metres."""
        return _DISP_SCALE * torch.tanh(self.disp_mlp(self._latents(feat, z_shape, z_pose)))

    def colour(self, feat: torch.Tensor, z_tex: torch.Tensor) -> torch.Tensor:
        """(N, 256) features, (L,) or (N, L) texture latent -> (N, 3) RGB in (0, 1)."""
        return 0.5 * (torch.tanh(self.col_mlp(self._latents(feat, z_tex))) + 1.0)

    def forward(self, points, z_shape, z_pose, z_tex=None):
        """(N, 3) points -> (disp (N, 3), colour (N, 3) or None)."""
        feat = self.encode(points)
        disp = self.displacement(feat, z_shape, z_pose)
        return disp, (None if z_tex is None else self.colour(feat, z_tex))

    def displacement_jacobian(self, feat: torch.Tensor, z_shape: torch.Tensor,
                              z_pose: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Displacement (N, 3) and its Jacobian w.r.t. [z_shape, z_pose]: (N, 3, 2L).

        Exact, by back-propagating through the ReLU/tanh MLP per point (the latents enter
        linearly in the first layer, so d disp / d z = d disp / d h1 . W1[:, latents]).
        """
        x = self._latents(feat, z_shape, z_pose)
        lins = [m for m in self.disp_mlp if isinstance(m, nn.Linear)]
        acts, h = [], x
        for k, lin in enumerate(lins):
            h = lin(h)
            if k < len(lins) - 1:
                acts.append(h > 0)
                h = torch.relu(h)
        th = torch.tanh(h)
        J = (_DISP_SCALE * (1 - th * th))[:, :, None] * lins[-1].weight.to(h.dtype)  # (N, 3, 256)
        for lin, act in zip(reversed(lins[:-1]), reversed(acts)):
            J = J * act[:, None, :].to(J.dtype)
            if lin is lins[0]:
                J = J @ lin.weight[:, feat.shape[1]:].to(J.dtype)
            else:
                J = J @ lin.weight.to(J.dtype)
        return _DISP_SCALE * th, J
