"""Checkpoints: one ``torch.save`` dict written atomically, loaded with clear errors.

Payload keys: ``format`` (``"focus-foot-predictor/1"``), ``model`` (state dict),
``model_config`` (ModelConfig as dict), ``config`` (the resolved TrainConfig as dict),
``step``, ``train_size`` ([height, width]), and for resuming ``optimizer``, ``scheduler``,
``scaler``, ``data`` (stream states, worker and world counts), ``skipped``, ``val_scans``,
``metrics`` (the last validation), ``versions``.
"""
from __future__ import annotations

import io
from pathlib import Path
from typing import Any

import torch

from foot.io.atomic import write_bytes_atomic
from foot.config import from_dict
from foot.resources import SHIPPED_PREDICTOR
from train.config import ModelConfig
from train.network import FootNet

FORMAT = "focus-foot-predictor/1"
#: the checkpoint that ships with the project (weights in fp16 and the resolved config)
SHIPPED = SHIPPED_PREDICTOR
#: payload keys a shipped (inference-only) checkpoint keeps
SHIPPED_KEYS = ("model_config", "config", "step", "train_size", "val_scans", "metrics", "train_s", "versions")


def checkpoint_path(path=None) -> Path:
    """``path``, or the shipped checkpoint when None (FileNotFoundError naming it if absent)."""
    if path not in (None, ""):
        return Path(path)
    if not SHIPPED.is_file():
        raise FileNotFoundError(f"no ckpt= given and the shipped checkpoint {SHIPPED} is missing "
                                "(train one: python -m train ..., or restore models/ from the repository)")
    return SHIPPED


def export_checkpoint(src, dst, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """Write an inference-only copy of checkpoint ``src`` to ``dst``: fp16 weights (floating
    tensors only), the resolved config and facts (:data:`SHIPPED_KEYS`), plus ``extra``
    (e.g. the command that trained it). Returns the payload without the weights."""
    ck = load_checkpoint(src)
    model = {k: v.half() if v.is_floating_point() else v for k, v in ck["model"].items()}
    facts = {k: ck[k] for k in SHIPPED_KEYS if k in ck}
    facts.update(extra or {})
    save_checkpoint(dst, {**facts, "model": model})
    return facts


def save_checkpoint(path, payload: dict[str, Any]) -> None:
    """Write ``payload`` (plus ``format``) to ``path`` atomically (temp name, then rename).

    The bytes are serialised in memory first and written by Python, so a full disk or a
    read-only folder raises an ``OSError`` naming the file (torch's own writer says neither)."""
    buf = io.BytesIO()
    torch.save({**payload, "format": FORMAT}, buf)
    write_bytes_atomic(path, buf.getvalue())


def load_checkpoint(path, map_location: str | torch.device = "cpu") -> dict[str, Any]:
    """Read a checkpoint; ValueError naming the file if it is missing, unreadable or foreign."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"checkpoint not found: {path}")
    try:
        ckpt = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as e:
        first = (str(e).strip().splitlines() or [""])[0][:200]
        raise ValueError(f"cannot read checkpoint {path}: {type(e).__name__}: {first}") from e
    if not isinstance(ckpt, dict) or ckpt.get("format") != FORMAT:
        found = ckpt.get("format") if isinstance(ckpt, dict) else type(ckpt).__name__
        raise ValueError(f"{path} is not a predictor checkpoint (format {found!r}, expected {FORMAT!r})")
    for key in ("model", "model_config", "step"):
        if key not in ckpt:
            raise ValueError(f"checkpoint {path} lacks {key!r}")
    return ckpt


def model_config_of(ckpt: dict[str, Any]) -> dict[str, Any]:
    """The checkpoint's ModelConfig dict; one written before ``side_head``, ``side_global`` or
    ``paper_head`` existed has none of them, and one before ``toc_range`` the range (0, 1)."""
    cfg = {"side_head": False, "side_global": False, "paper_head": False, "toc_range": (0.0, 1.0),
           **ckpt["model_config"]}
    return {**cfg, "toc_range": tuple(cfg["toc_range"])}


def retarget_toc(state: dict[str, Any], channels: dict[str, int], old: tuple[float, float],
                 new: tuple[float, float]) -> dict[str, Any]:
    """``state`` with the head's TOC rows (weights and bias) scaled by the ratio of the
    ranges' widths, old / new: the outputs ``lo + (hi - lo) sigmoid(raw)`` keep their slope
    at the middle of the range (and their value there when both ranges are centred alike)."""
    start = 0
    for name, n in channels.items():
        if name == "toc":
            break
        start += n
    ratio = (old[1] - old[0]) / (new[1] - new[0])
    state = dict(state)
    for key in ("head.weight", "head.bias"):
        w = state[key].clone()
        w[start:start + channels["toc"]] *= ratio
        state[key] = w
    return state


def load_weights(model: FootNet, state: dict[str, Any], grow_head: bool = False) -> None:
    """Load ``state`` into ``model`` (fp16 weights cast up). ``grow_head``: the state's 1x1
    head may have fewer output channels (a checkpoint without the footedness or paper head):
    its channels fill the first rows and the new ones keep the model's own initialisation, and
    an image-wide footedness term the state lacks (``side_global``) keeps its own zeros."""
    state = {k: v.float() if v.is_floating_point() else v for k, v in state.items()}
    if grow_head:
        state = {**{k: v for k, v in model.state_dict().items() if k.startswith("side_global.")}, **state}
        for key in ("head.weight", "head.bias"):
            own = model.state_dict()[key].clone()
            if state[key].shape[0] < own.shape[0]:
                own[: state[key].shape[0]] = state[key]
                state[key] = own
    model.load_state_dict(state)


def model_from_checkpoint(ckpt: dict[str, Any], path: str = "<checkpoint>") -> FootNet:
    """Rebuild the network of a loaded checkpoint (eval mode, CPU)."""
    try:
        cfg = from_dict(ModelConfig, model_config_of(ckpt))
        model = FootNet(cfg)
        load_weights(model, ckpt["model"])
    except (ValueError, TypeError, RuntimeError, KeyError) as e:
        raise ValueError(f"checkpoint {path} does not match the network: {e}") from e
    return model.eval()
