"""Where the project's files live: the shipped ones and the cache of the built ones (plain
paths: reading them is the caller's business; no library is imported, so the drivers' ``--help``
stays quick)."""
from __future__ import annotations

import os
from pathlib import Path

#: the repository root (the folder that holds ``foot/`` and ``models/``)
ROOT = Path(__file__).resolve().parents[1]
#: the predictor checkpoint that ships with the project, and its facts beside it
SHIPPED_PREDICTOR = ROOT / "models" / "foot_predictor.ckpt"
SHIPPED_PREDICTOR_FACTS = SHIPPED_PREDICTOR.with_suffix(".json")


def default_cache_dir() -> Path:
    """``$FOCUS_CACHE`` or ``./cache``: where the stand-in scans (and other built assets) are kept."""
    return Path(os.environ.get("FOCUS_CACHE", "cache"))
