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

from foot.atomic import write_bytes_atomic
from foot.config import from_dict
from train.config import ModelConfig
from train.network import FootNet

FORMAT = "focus-foot-predictor/1"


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


def model_from_checkpoint(ckpt: dict[str, Any], path: str = "<checkpoint>") -> FootNet:
    """Rebuild the network of a loaded checkpoint (eval mode, CPU)."""
    try:
        cfg = from_dict(ModelConfig, ckpt["model_config"])
        model = FootNet(cfg)
        model.load_state_dict(ckpt["model"])
    except (ValueError, TypeError, RuntimeError, KeyError) as e:
        raise ValueError(f"checkpoint {path} does not match the network: {e}") from e
    return model.eval()
