"""Print the demo's measured timings and accuracy as markdown tables (for the README).

    python -m benchmarks.demo_timings [demo=DIR]      (default: demo)

Reads ``DIR/stamps/*.json`` (wall time of each stage as last run), ``config.json``
(the sizes) and ``recon/*/metrics.json``; runs nothing.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

from foot.config import from_cli
from foot.errors import cli_errors
from pipeline.demo_config import DemoLayout
from pipeline.report import STAGE_ORDER
from pipeline.report_sections import METHOD_WORDS, read_json, recon_entries, recon_seconds

SIZES = {"dataset": lambda c: f"{c['data']['n']} samples {c['data']['width']}x{c['data']['height']}, "
                              f"{c['data']['spp']} spp",
         "train": lambda c: f"{c['train']['steps']} steps, batch {c['train']['batch_size']}, "
                            f"{c['train']['width']}x{c['train']['height']}",
         "scene": lambda c: f"{c['scene']['views']} views {c['scene']['width']}x{c['scene']['height']}, "
                            f"{c['scene']['spp']} spp",
         "reconstruct": lambda c: f"method={c['recon']['method']}, inputs {inputs_of(c)}"}


@dataclass(frozen=True)
class TimingsArgs:
    """The benchmark's arguments."""

    demo: str = "demo"
    """The demo folder (``python -m pipeline.demo``'s out=) to read."""


def inputs_of(c: dict) -> str:
    """The demo's reconstruction inputs from its config.json: ``inputs`` (one string, or an old
    demo's ``recon.inputs`` list)."""
    given = c.get("inputs", c.get("recon", {}).get("inputs", ""))
    return given if isinstance(given, str) else ", ".join(given)


def timing_table(layout: DemoLayout) -> str:
    cfg = read_json(layout.config) or {}
    rows, total = ["| stage | size | wall time (s) |", "|---|---|---|"], 0.0
    for name in (*STAGE_ORDER, "report"):
        stamp = read_json(layout.stamps / f"{name}.json") or {}
        wall = stamp.get("wall_s") if stamp.get("status") == "done" else None
        total += wall or 0.0
        size = SIZES[name](cfg) if name in SIZES and cfg else ""
        rows.append(f"| {name} | {size} | {'–' if wall is None else f'{wall:.0f}'} |")
    rows.append(f"| **total** | | **{total:.0f}** ({total / 60:.1f} min) |")
    return "\n".join(rows)


def metrics_table(layout: DemoLayout) -> str:
    rows = ["| method | inputs | chamfer mean / median / RMSE (mm) | normal mean / median / RMSE (deg) | time (s) |",
            "|---|---|---|---|---|"]
    for e in recon_entries(layout.recon):
        m = (read_json(e["folder"] / "metrics.json") or {}).get("mesh")
        if not m:
            continue
        c, n = m["chamfer_mm"], m["normal_deg"]
        t = recon_seconds(read_json(e["folder"] / "timing.json") or {})
        rows.append(f"| {METHOD_WORDS.get(e['method'], e['method'])} | {e['inputs']} | "
                    f"{c['mean']:.2f} / {c['median']:.2f} / {c['rmse']:.2f} | "
                    f"{n['mean']:.1f} / {n['median']:.1f} / {n['rmse']:.1f} | {'–' if t is None else f'{t:.1f}'} |")
    return "\n".join(rows)


def main(argv=None) -> int:
    with cli_errors():
        args = from_cli(TimingsArgs, sys.argv[1:] if argv is None else argv, __doc__)
    layout = DemoLayout(Path(args.demo))
    if not layout.stamps.is_dir():
        print(f"no demo run in {layout.root} (run `make demo` first)")
        return 1
    print(timing_table(layout))
    print()
    print(metrics_table(layout))
    errors = read_json(layout.recon / "errors.json")
    if errors:
        print("\nfailed: " + json.dumps(errors))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
