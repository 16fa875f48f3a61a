"""Where the project's shipped files live (plain paths: reading them is the caller's business)."""
from __future__ import annotations

from pathlib import Path

from .board import REFERENCES

#: the repository root (the folder that holds ``foot/`` and ``models/``)
ROOT = Path(__file__).resolve().parents[1]
#: the predictor checkpoint that ships with the project, and its facts beside it
SHIPPED_PREDICTOR = ROOT / "models" / "foot_predictor.ckpt"
SHIPPED_PREDICTOR_FACTS = SHIPPED_PREDICTOR.with_suffix(".json")

#: reference sheets a user stands on for metric scale: (long, short) side in metres
#: (plain paper and every printed marker frame of foot.board: ``sheet=a4``, ``sheet=aruco_a3``)
SHEETS = {name: ref.sheet_m for name, ref in REFERENCES.items()}
