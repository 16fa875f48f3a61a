"""``make demo``: the whole pipeline on the built-in data, ending in ``demo/report.html``.

``python -m pipeline.demo [config=conf/demo.yaml] [key=value ...]`` runs, each stage as
the command a user would type (``sys.executable -m ...``), its output in ``OUT/logs/``:

1. assets       ``python -m foot scans``: foot model and the 8 stand-in scans (cached in the cache folder)
2. dataset      ``python -m synth.dataset``: training shards from every scan but the held-out
                one (only with ``from_scratch=true``; else the shipped checkpoint predicts)
3. train        ``python -m train``: the TOC / normal / mask predictor (idem)
4. scene        ``python -m synth.scene``: an eval scene of the held-out scan
5. predict      ``python -m train.predict``: predictions on the eval images
6. reconstruct  ``python -m reconstruct``: every method from predictions and from oracle labels,
                scored against the true mesh (``OUT/recon/METHOD-INPUTS/``)
7. measure      ``python -m reconstruct.measure``: foot measurements of the truth and each mesh
8. report       ``OUT/report.html`` (self-contained) and ``OUT/screenshot.png`` (headless Chromium)

A stage whose stamp (``OUT/stamps/STAGE.json``) matches its settings and inputs and whose
outputs are intact is skipped, so a second run is quick; changing a setting redoes that
stage and the stages that read its outputs (:mod:`pipeline.stages`).

This module is the command (its settings, ``--help``); the stages and the run are
:mod:`pipeline.demo_run`, imported once the settings are read.
"""
from __future__ import annotations

import sys
from pathlib import Path

from foot.config import from_cli
from foot.errors import cli_errors
from pipeline.demo_config import DemoConfig, check_moved, demo_yaml

DEFAULT_CONFIG = Path(__file__).resolve().parents[1] / "conf" / "demo.yaml"


USAGE = f"""usage: python -m pipeline.demo [config=PATH] [key=value ...]

Run the whole pipeline on the built-in data (see `make demo`), skipping every stage whose
outputs are present and up to date, and write OUT/report.html. Settings come from
config=PATH (default {DEFAULT_CONFIG}; the keys are DemoConfig's in pipeline/demo_config.py) and key=value overrides,
e.g.  out=/tmp/demo data.n=16 train.steps=50 scene.views=5 scene.width=240 scene.height=320
The groups data, train, scene, predict and recon are the stages' own configs (any key of a
stage's command is GROUP.KEY); each stage's paths, held-out scan, threads and cache folder
are the demo's (out=, held_out=, threads=, cache_dir=; setting them in a group is refused).
Stage outputs: OUT/data/shards, OUT/train, OUT/scene, OUT/recon, OUT/measure, OUT/logs,
OUT/stamps; the report embeds everything and opens offline.
"""


def main(argv=None) -> int:
    """The demo command: ``config=PATH`` picks the YAML file, every other argument is a
    ``key=value`` of DemoConfig read over it by :func:`foot.config.from_cli` (see USAGE)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    path = next((a.split("=", 1)[1] for a in argv if a.startswith("config=")), None)
    overrides = [a for a in argv if not a.startswith("config=")]
    with cli_errors(RuntimeError):
        check_moved(overrides)
        yaml_path = Path(path) if path else (DEFAULT_CONFIG if DEFAULT_CONFIG.is_file() else None)
        cfg = from_cli(DemoConfig, overrides, USAGE, base=demo_yaml(yaml_path))
        from pipeline.demo_run import run_demo  # noqa: PLC0415  (dispatch, after the settings are read: trimesh, scipy, +0.7 s on --help)

        run_demo(cfg)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
