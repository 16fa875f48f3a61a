"""FIND's neural field in numpy, with its weights read from the authors' ONNX export.

The field (Boyne, Charles & Cipolla, BMVC 2022; graph in ``foot/data/find/README.md``) maps a
template point p (metres, the template's own frame) and latents to a displacement and a
colour:

    enc(p)  = [p, sin(2 pi p B), cos(2 pi p B)]           (515,)   B: (3, 256) constant
    base(p) = ReLU MLP 515 -> 256 x 5                      (256,)   independent of the latents
    disp    = 0.1 tanh(MLP_disp([base, z_shape, z_pose]))  (3,)     metres
    col     = 0.5 (tanh(MLP_col([base, z_tex])) + 1)       (3,)     RGB in (0, 1)

The deformed point is ``p + disp``. Everything is per point, so any template-surface points
can be evaluated. ``base`` does not depend on the latents: fits compute it once
(:meth:`FindField.encode`) and reuse it. Shapes: N points, L = 100 latent dims. The field
computes in the dtype of its weights (float32, as exported; :meth:`FindField.astype` gives a
float64 copy for finite differences).
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import onnx
from onnx import numpy_helper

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


def _layers(weights: dict, prefix: str, n: int, dtype) -> list[tuple[np.ndarray, np.ndarray]]:
    """(W (out, in), b (out,)) of the ``n`` Linear layers of one MLP of the export."""
    return [(np.ascontiguousarray(weights[f"{prefix}.{2 * k}.weight"], dtype),
             np.ascontiguousarray(weights[f"{prefix}.{2 * k}.bias"], dtype)) for k in range(n)]


class FindField:
    """The FIND field (see module doc): frozen weights, computed in their ``dtype``.

    Latents are (L,) (one for every point) or (N, L) (one per point); inputs are cast to the
    field's dtype and outputs come in it.
    """

    def __init__(self, weights: dict[str, np.ndarray], dtype=np.float32):
        self.weights = weights
        self.dtype = np.dtype(dtype)
        self.B = np.asarray(weights["B"], self.dtype)
        self.freq = float(weights["freq"])
        self.base = _layers(weights, "base", 5, self.dtype)
        self.disp_mlp = _layers(weights, "mlp_disp", 4, self.dtype)
        self.col_mlp = _layers(weights, "mlp_col", 4, self.dtype)
        self.width = self.base[-1][0].shape[0]  # 256 features

    @classmethod
    def from_onnx(cls, path) -> "FindField":
        return cls(read_onnx_weights(path))

    def astype(self, dtype) -> "FindField":
        """The field computing in ``dtype`` (itself when it already does)."""
        return self if np.dtype(dtype) == self.dtype else FindField(self.weights, dtype)

    def encode(self, points: np.ndarray) -> np.ndarray:
        """(N, 3) template points -> (N, 256) latent-independent features."""
        p = np.asarray(points, self.dtype)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"points must be (N, 3), got {p.shape}")
        x = p @ self.B * self.dtype.type(self.freq)
        h = np.concatenate([p, np.sin(x), np.cos(x)], 1)
        for W, b in self.base:
            h = np.maximum(h @ W.T + b, 0)
        return h

    def _first(self, mlp, feat: np.ndarray, latents: dict) -> np.ndarray:
        """(N, 256) first-layer output of a head on [feat, *latents] (the latents' columns
        applied apart: a shared (L,) latent costs one vector product)."""
        feat = np.asarray(feat, self.dtype)
        if feat.ndim != 2 or feat.shape[1] != self.width:
            raise ValueError(f"feat must be (N, {self.width}), got {feat.shape}")
        W, b = mlp[0]
        h, col = feat @ W[:, :self.width].T + b, self.width
        for name, z in latents.items():
            z = np.asarray(z, self.dtype)
            if z.shape not in ((LATENT_DIM,), (len(feat), LATENT_DIM)):
                raise ValueError(f"{name} must be ({LATENT_DIM},) or (N, {LATENT_DIM}) with N = {len(feat)}, "
                                 f"got {z.shape}")
            h += z @ W[:, col:col + LATENT_DIM].T
            col += LATENT_DIM
        return h

    @staticmethod
    def _rest(mlp, h: np.ndarray, masks: list | None = None) -> np.ndarray:
        """A head's pre-tanh output (N, 3) from its first-layer output h; ``masks`` collects
        the ReLU masks (N, 256) of the hidden layers."""
        for W, b in mlp[1:]:
            if masks is not None:
                masks.append(h > 0)
            h = np.maximum(h, 0) @ W.T + b
        return h

    def displacement(self, feat: np.ndarray, z_shape: np.ndarray, z_pose: np.ndarray) -> np.ndarray:
        """(N, 256) features, (L,) or (N, L) latents -> (N, 3) displacement, metres."""
        h = self._first(self.disp_mlp, feat, {"z_shape": z_shape, "z_pose": z_pose})
        return _DISP_SCALE * np.tanh(self._rest(self.disp_mlp, h))

    def colour(self, feat: np.ndarray, z_tex: np.ndarray) -> np.ndarray:
        """(N, 256) features, (L,) or (N, L) texture latent -> (N, 3) RGB in (0, 1)."""
        h = self._first(self.col_mlp, feat, {"z_tex": z_tex})
        return 0.5 * (np.tanh(self._rest(self.col_mlp, h)) + 1)

    def __call__(self, points, z_shape, z_pose, z_tex=None):
        """(N, 3) points -> (disp (N, 3), colour (N, 3) or None)."""
        feat = self.encode(points)
        disp = self.displacement(feat, z_shape, z_pose)
        return disp, (None if z_tex is None else self.colour(feat, z_tex))

    def displacement_pass(self, feat: np.ndarray, z_shape: np.ndarray,
                          z_pose: np.ndarray) -> tuple[np.ndarray, tuple]:
        """(N, 3) displacement (metres, as :meth:`displacement`) and the forward pass that
        :meth:`backpropagate` needs: the head's tanh output (N, 3) and the ReLU masks
        (N, 256) of its hidden layers."""
        masks: list = []
        h = self._first(self.disp_mlp, feat, {"z_shape": z_shape, "z_pose": z_pose})
        th = np.tanh(self._rest(self.disp_mlp, h, masks))
        return _DISP_SCALE * th, (th, masks)

    def backpropagate(self, forward: tuple, left: np.ndarray | None = None) -> np.ndarray:
        """The Jacobian of the displacement w.r.t. [z_shape, z_pose] from the ``forward``
        pass of :meth:`displacement_pass`: (N, 3, 2L); with ``left``
        (N, K, 3), the Jacobian of ``left @ disp`` (N, K, 2L) (a fit's K residual rows per
        point: K rows back-propagated instead of 3).

        Exact, by back-propagating through the ReLU/tanh MLP per point (the latents enter
        linearly in the first layer, so d disp / d z = d disp / d h1 . W1[:, latents]); each
        layer is one (K N, 256) product.
        """
        th, masks = forward
        n = len(th)
        rows = np.eye(3, dtype=self.dtype)[None] if left is None else np.asarray(left, self.dtype)
        if rows.ndim != 3 or rows.shape[2] != 3 or rows.shape[0] not in (1, n):
            raise ValueError(f"left must be (N, K, 3) with N = {n}, got {rows.shape}")
        rows = rows * (_DISP_SCALE * (1 - th * th))[:, None, :]         # d left.disp / d pre-tanh
        k = rows.shape[1]
        J = (rows.reshape(n * k, 3) @ self.disp_mlp[-1][0]).reshape(n, k, -1)
        back = [W for W, _ in self.disp_mlp[1:-1]][::-1] + [self.disp_mlp[0][0][:, self.width:]]
        for m, W in zip(masks[::-1], back):
            J = ((J * m[:, None, :]).reshape(n * k, -1) @ W).reshape(n, k, -1)
        return J

    def displacement_jacobian(self, feat: np.ndarray, z_shape: np.ndarray, z_pose: np.ndarray,
                              left: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Displacement (N, 3) and its Jacobian (:meth:`backpropagate`, ``left`` as there):
        one forward and one backward pass."""
        disp, forward = self.displacement_pass(feat, z_shape, z_pose)
        return disp, self.backpropagate(forward, left)
