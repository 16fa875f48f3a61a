"""``python -m train.export src=RUN/last.ckpt dst=models/foot_predictor.ckpt``: an
inference-only checkpoint (fp16 weights, resolved config, validation facts) to ship.

``command=`` and ``note=`` are recorded in it, and beside it as ``DST.json`` (the exact
command that trained it, the config and the held-out metrics, for a person to read).
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from foot.io.atomic import write_json_atomic
from foot.config import from_cli
from foot.errors import cli_errors
from train.checkpoint import SHIPPED, export_checkpoint


@dataclass(frozen=True)
class ExportConfig:
    """src: the training checkpoint; dst: the shipped file; command: how it was trained;
    note: free text (e.g. the data it saw)."""
    src: str = "runs/train/last.ckpt"
    dst: str = str(SHIPPED)
    command: Optional[str] = None
    note: Optional[str] = None


def main(argv: list[str] | None = None) -> None:
    with cli_errors():
        cfg = from_cli(ExportConfig, sys.argv[1:] if argv is None else argv, __doc__)
        facts = export_checkpoint(cfg.src, cfg.dst, {"command": cfg.command, "note": cfg.note})
        write_json_atomic(Path(cfg.dst).with_suffix(".json"), facts, default=str)
        size = Path(cfg.dst).stat().st_size / 1e6
    print(f"wrote {cfg.dst} ({size:.1f} MB, step {facts['step']})")


if __name__ == "__main__":
    main()
