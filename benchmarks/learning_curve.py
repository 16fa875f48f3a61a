"""Learning curves of the predictor: held-out error against samples seen and core-hours.

    # the curves of finished (or running) training runs, e.g. the shipped checkpoint's
    python -m benchmarks.learning_curve runs=[runs/ship]
    # a grid: training-set sizes x variants, each trained for the same budget
    python -m benchmarks.learning_curve data=data/ship val_data=data/ship_val \\
        sizes=320,1280,5120 budget_s=600 'variants=["default:","wide:model.widths=[24,32,64,128,224] model.blocks=1"]'

Every run validates on held-out scans (``val_data``) every ``val_every`` steps; this script
reads their ``metrics.jsonl`` and prints one table row per validation (variant, training
samples, step, samples seen, core-hours = training wall time x CPU cores, TOC error median in
box units and mm, mask IoU, normal error median, TOC 1-sigma coverage) and plots them to
``plot`` (TOC error and normal error against core-hours, log-log, one line per run). A
subset of a shard folder is a folder of links to its first shards (``OUT/data-N``).
"""
from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from foot.config import from_cli
from foot.errors import cli_errors

COLUMNS = ("toc_err_median", "toc_err_mm_median", "mask_iou", "normal_err_median_deg", "toc_within_1sigma")


def subset(data: Path, n: int, out: Path) -> tuple[Path, int]:
    """A folder of links to the first shards of ``data`` holding >= ``n`` samples (all if fewer)."""
    folder = out / f"data-{n}"
    folder.mkdir(parents=True, exist_ok=True)
    total = 0
    for index in sorted(data.glob("shard-*.json")):
        tar = index.with_suffix(".tar")
        if total >= n or not tar.is_file():
            break
        for p in (index, tar):
            link = folder / p.name
            if not link.exists():
                link.symlink_to(p.resolve())
        total += len(json.loads(index.read_text()).get("keys", [])) or n
    return folder, total


def train_run(name: str, data: Path, args, overrides: list[str]) -> Path | None:
    """``python -m train`` on ``data`` with the benchmark's budget; returns the run folder, or
    None (with the reason printed) when the run fails, so the rest of the grid still runs."""
    out = Path(args.out) / name
    cmd = [sys.executable, "-m", "train", f"data={data}", f"val_data={args.val_data}", f"out={out}",
           f"steps={args.steps}", f"budget_s={args.budget_s}", f"val_every={args.val_every}",
           f"ckpt_every={args.val_every}", f"val_max_samples={args.val_samples}", *overrides]
    print("+", " ".join(cmd), flush=True)
    done = subprocess.run(cmd)
    if done.returncode != 0:
        print(f"run {name} failed (exit {done.returncode}); left out of the curves", flush=True)
        return None
    return out


def read_curve(run: Path) -> list[dict]:
    """The validations of a run folder (``metrics.jsonl``), in order."""
    path = Path(run) / "metrics.jsonl"
    if not path.is_file():
        raise FileNotFoundError(f"{path}: not a training run folder (no metrics.jsonl)")
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    for r in rows:
        r["core_h"] = (r.get("train_s") or 0.0) * (r.get("cpu_cores") or 1) / 3600.0
    return rows


def chained(runs: list[Path], start_h: float = 0.0) -> list[dict]:
    """One curve of runs that followed each other (each started from the one before with
    ``init=``): their validations in order, each run's core-hours added to those of the runs
    before it and to ``start_h`` (what the first run's starting weights had cost)."""
    rows, spent = [], start_h
    for run in runs:
        curve = read_curve(run)
        for r in curve:
            rows.append({**r, "core_h": spent + r["core_h"], "run": Path(run).name})
        spent += curve[-1]["core_h"] if curve else 0.0
    return rows


def print_table(curves: dict[str, list[dict]]) -> None:
    head = f"{'run':28s} {'step':>7s} {'seen':>8s} {'core-h':>7s} " + " ".join(f"{c[:14]:>14s}" for c in COLUMNS)
    print(head)
    print("-" * len(head))
    for name, rows in curves.items():
        for r in rows:
            vals = " ".join(f"{r.get(c) if r.get(c) is not None else float('nan'):14.4f}" for c in COLUMNS)
            print(f"{name:28s} {r.get('step', 0):7d} {r.get('samples_seen', 0):8d} {r['core_h']:7.3f} {vals}")


def power_law(rows: list[dict], key: str) -> tuple[float, float] | None:
    """Slope and intercept of log(key) against log(core-hours) over the later half of a curve
    (where the schedule's warm-up no longer counts), or None with fewer than 3 points."""
    pts = [(r["core_h"], r[key]) for r in rows if r.get(key) and r["core_h"] > 0]
    pts = pts[len(pts) // 2:]
    if len(pts) < 3:
        return None
    x, y = np.log([p[0] for p in pts]), np.log([p[1] for p in pts])
    slope, icpt = np.polyfit(x, y, 1)
    return float(slope), float(icpt)


def print_extrapolation(curves: dict[str, list[dict]], factors=(1, 4, 10)) -> None:
    """What more compute would buy on the fitted power law (an estimate, not a measurement)."""
    print("\nextrapolated on each curve's power law (later half): error at k x its last core-hours")
    for name, rows in curves.items():
        for key in ("toc_err_median", "normal_err_median_deg"):
            fit = power_law(rows, key)
            if fit is None:
                continue
            h = rows[-1]["core_h"]
            est = ", ".join(f"{k}x: {np.exp(fit[1]) * (k * h) ** fit[0]:.4g}" for k in factors)
            print(f"  {name} {key}: log-log slope {fit[0]:+.2f}; {est}")


@dataclass(frozen=True)
class CurveArgs:
    """The benchmark's arguments."""

    runs: tuple[str, ...] = ()
    """Existing run folders to read (no training), a list: runs=[A,B]."""
    chain: bool = False
    """The runs followed each other (each from the one before, ``init=``): draw them as one
    curve, core-hours added up."""
    chain_start_h: float = 0.0
    """With chain: core-hours already spent on the weights the first run started from."""
    data: Optional[str] = None
    """Shard folder to draw the training subsets from (given: the grid is trained)."""
    val_data: Optional[str] = None
    """Held-out shard folder (validation only); needed with data."""
    sizes: str = "320,1280"
    """Training-set sizes of the grid (samples), comma separated."""
    variants: tuple[str, ...] = ()
    """The grid's variants, a list of 'NAME:key=value key=value' (train overrides, space
    separated); none given: one variant 'default:' (train's defaults)."""
    budget_s: float = 600.0
    """Wall seconds of training per run."""
    steps: int = 100000
    """Schedule length of each run, steps (the budget stops it earlier)."""
    val_every: int = 250
    """Steps between validations (and checkpoints) of each run."""
    val_samples: int = 128
    """Held-out samples scored at each validation (train's val_max_samples)."""
    out: str = "runs/learning_curve"
    """Folder of the run folders and the data subsets."""
    plot: str = "docs/learning_curve.png"
    """The PNG the curves are drawn to."""

    def validate(self) -> None:
        for key in ("runs", "variants"):
            value = getattr(self, key)
            if not isinstance(value, tuple) or not all(isinstance(v, str) for v in value):
                raise ValueError(f"{key} must be a list of text (quote NAME: in it), e.g. {key}=[\"A\",\"B\"]; "
                                 f"got {value!r}")


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(CurveArgs, sys.argv[1:] if argv is None else argv, __doc__)
        curves = run(args)
        from . import _plots  # noqa: PLC0415  (dispatch, after the arguments are parsed: matplotlib, +0.4 s on --help)

        _plots.learning_curve(curves, args.plot)


def run(args: CurveArgs) -> dict:
    """Read (and train, with ``data``) the curves and print their table; returns them."""
    if args.chain and args.runs:
        curves = {"+".join(Path(r).name for r in args.runs): chained([Path(r) for r in args.runs], args.chain_start_h)}
    else:
        curves = {Path(r).name: read_curve(Path(r)) for r in args.runs}
    if args.data:
        if not args.val_data:
            raise ValueError("data= needs val_data= (held-out scans)")
        for spec in args.variants or ["default:"]:
            name, _, over = spec.partition(":")
            for n in (int(s) for s in args.sizes.split(",")):
                data, total = subset(Path(args.data), n, Path(args.out))
                run_dir = train_run(f"{name}-{total}", data, args, over.split())
                if run_dir is not None:
                    curves[f"{name}-{total}"] = read_curve(run_dir)
    if not curves:
        raise ValueError("nothing to show: give runs= and/or data=")
    print_table(curves)
    print_extrapolation(curves)
    return curves


if __name__ == "__main__":
    main()
