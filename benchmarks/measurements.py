"""Foot measurements against the true mesh's: every measurement of every method, with error bars.

``python -m benchmarks.measurements [scenes=2] [views=8] [inputs=oracle,pred]
[cameras=calibrated,sheet] [out=outputs/bench/measurements] [plot=PNG] [more_records=[PATH,...]]`` (the README's plot:
``scenes=6 plot=docs/measurements_benchmark.png``)

Scenes (``SCENES``, the first ``scenes`` of them): Blender renders (``synth.scene``, 480x640,
``spp`` samples, an A4 sheet under the foot, the leg in view) of the held-out scans scan_06 and
scan_07, both sides; rendered into ``out/SCAN_SIDE_sSEED`` when missing and predicted with the
shipped checkpoint (or ``ckpt=``; an ``out`` holding another checkpoint's predictions is refused). Each scene is reconstructed (``python -m reconstruct method=all``) from
oracle labels and from predictions, with the calibrated cameras and with the cameras that
``python -m reconstruct.poses board=a4`` recovers from the sheet (what ``pipeline.photos`` does).
Every mesh (FOCUS-O, FOCUS-SfM, hybrid) is measured by :func:`reconstruct.measure.measure`, the
true mesh the same way, and the fused measurement of :mod:`reconstruct.measure_fuse` (each
measurement from the method the table shows best, with its error bar) is added as ``fused``.

Printed: median and max absolute error (mm) per measurement, method, cameras and inputs, and
the fraction of true values within one error bar. Written: ``out/records.json`` (one row per
scene, run, method and measurement: value, truth, error bar) and the plot (PNG, matplotlib;
default ``out/measurements.png``).
Reconstructions are cached in ``out/runs/``; ``fresh=true`` redoes them.
"""
from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from foot.config import from_cli
from foot.errors import cli_errors
from foot.resources import SHIPPED_PREDICTOR
from reconstruct.measure_fuse import KEYS, fuse, measure_mesh, measure_meshes

from ._measure_calib import calibrate, print_calibration

#: (scan, side, seed) of the benchmark scenes, in the order ``scenes=N`` takes them
SCENES = (("scan_07", "right", 1), ("scan_06", "left", 2), ("scan_06", "right", 3),
          ("scan_07", "left", 4), ("scan_07", "right", 5), ("scan_06", "left", 6))
METHODS = ("o", "sfm", "sfm+o")
LIMIT = 40.0  # the plot's error axis, +- mm
NAMES = {"o": "FOCUS-O", "sfm": "FOCUS-SfM", "sfm+o": "hybrid", "fused": "fused"}


@dataclass(frozen=True)
class BenchConfig:
    """scenes: how many of ``SCENES``; views: photos per scene; spp: Cycles samples; inputs:
    comma list of oracle, pred; cameras: comma list of calibrated, sheet; out: scenes, runs and
    records; plot: the PNG (empty: ``out/measurements.png``; none: no plot); fresh: redo cached reconstructions; from_records: no
    measuring, the methods' values from ``out/records.json`` and the fused ones made again;
    ckpt: the predictor (None: the shipped ``models/foot_predictor.ckpt``); more_records:
    records files of other runs of the photos command (``benchmarks.photos_unseen``'s
    ``records.json``, the same rows) that the calibration takes in beside this benchmark's
    (its tables stay this benchmark's own)."""
    scenes: int = 2
    views: int = 8
    spp: int = 2
    inputs: str = "oracle,pred"
    cameras: str = "calibrated,sheet"
    out: str = "outputs/bench/measurements"
    plot: str = ""
    fresh: bool = False
    from_records: bool = False
    ckpt: Optional[str] = None
    more_records: tuple[str, ...] = ()

    def validate(self) -> None:
        if not 1 <= self.scenes <= len(SCENES):
            raise ValueError(f"scenes must be 1..{len(SCENES)}, got {self.scenes}")
        if set(self.inputs.split(",")) - {"oracle", "pred"}:
            raise ValueError(f"inputs must be a comma list of oracle, pred, got {self.inputs!r}")
        if set(self.cameras.split(",")) - {"calibrated", "sheet"}:
            raise ValueError(f"cameras must be a comma list of calibrated, sheet, got {self.cameras!r}")


def command(*args: str) -> float:
    """Wall seconds of ``python -m ARGS``; a failure raises RuntimeError with its last line."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise RuntimeError(f"python -m {' '.join(args[:2])} failed: {last}")
    return time.perf_counter() - t0


def ensure_scene(cfg: BenchConfig, scan: str, side: str, seed: int) -> Path:
    """The rendered (and, for inputs=pred, predicted) scene folder of one benchmark scene."""
    scene = Path(cfg.out) / f"{scan}_{side}_s{seed}"
    if not (scene / "cameras.json").is_file():
        print(f"rendering {scene} ({cfg.views} views, Blender) ...", flush=True)
        command("synth.scene", f"out={scene}", f"views={cfg.views}", "width=480", "height=640",
                f"spp={cfg.spp}", f"scan={scan}", f"side={side}", f"seed={seed}", "sheet=a4")
    if "pred" in cfg.inputs:
        predictions(cfg, scene)
    return scene


def predictions(cfg: BenchConfig, scene: Path) -> None:
    """``scene/pred`` from ``cfg.ckpt`` (the shipped checkpoint when None): made when missing;
    ValueError when they are another checkpoint's (their runs would be too)."""
    want = Path(cfg.ckpt) if cfg.ckpt else SHIPPED_PREDICTOR
    done = scene / "pred" / "predict.json"
    if not done.is_file():
        command("train.predict", f"scene={scene}", f"ckpt={want}")
        return
    got = json.loads(done.read_text()).get("ckpt")
    if got is None or Path(got).resolve() != want.resolve():
        raise ValueError(f"{scene}/pred: predicted with {got}, not {want}: give another out=")


def run_variant(scene: Path, cameras: str, inputs: str, runs: Path, fresh: bool) -> Path:
    """Reconstruct ``scene`` (method=all) with the given cameras and inputs in a copy under
    ``runs``; cached unless ``fresh``. Returns the copy's folder."""
    run = runs / scene.name / f"{cameras}_{inputs}"
    if (run / "done.json").is_file() and not fresh:
        return run
    shutil.rmtree(run, ignore_errors=True)
    skip = ["recon", "pred" if inputs == "oracle" else "oracle"]
    skip += ["cameras.json", "sparse"] if cameras == "sheet" else []
    shutil.copytree(scene, run, ignore=shutil.ignore_patterns(*skip))
    secs = {}
    if cameras == "sheet":
        secs["poses"] = command("reconstruct.poses", f"scene={run}", f"inputs={inputs}", "board=a4")
        posed = set(json.loads((run / "poses.json").read_text())["registered"])
        for f in (run / inputs).glob("*.exr"):  # as pipeline.photos: unposed photos take no part
            if f.stem not in posed:
                (run / "unregistered").mkdir(exist_ok=True)
                f.rename(run / "unregistered" / f.name)
    try:
        secs["reconstruct"] = command("reconstruct", f"scene={run}", "method=all", f"inputs={inputs}")
    except RuntimeError as e:  # once more: a failure is reported, not a transient one
        print(f"{run}: {e}; once more", flush=True)
        secs["reconstruct"] = command("reconstruct", f"scene={run}", "method=all", f"inputs={inputs}")
    (run / "done.json").write_text(json.dumps(secs))
    return run


def measure_run(run: Path, inputs: str) -> dict:
    """{method: measure_fuse.measure_mesh dict} for each method's mesh, plus 'fused'."""
    failed: dict = {}
    per = measure_meshes(run / "recon", failed=failed)
    return {**per, "fused": fuse(per, inputs, failed)}


def truth_of(scene: Path) -> dict:
    """The true mesh measured the same way (side from the scene's spec)."""
    side = json.loads((scene / "scene.json").read_text())["foot"]["side"]
    return measure_mesh(scene / "mesh.obj", side)


def records(cfg: BenchConfig) -> list[dict]:
    """One row per scene, cameras, inputs, method and measurement (mm)."""
    rows = []
    for scan, side, seed in SCENES[:cfg.scenes]:
        scene = ensure_scene(cfg, scan, side, seed)
        truth = truth_of(scene)
        for cameras in cfg.cameras.split(","):
            for inputs in cfg.inputs.split(","):
                try:
                    got = measure_run(run_variant(scene, cameras, inputs, Path(cfg.out) / "runs", cfg.fresh), inputs)
                except (RuntimeError, ValueError) as e:
                    print(f"{scene.name} {cameras} {inputs}: {e}", flush=True)
                    continue
                for method, m in got.items():
                    rows += [{"scene": scene.name, "cameras": cameras, "inputs": inputs, "method": method,
                              "key": k, "value": m["values"][k], "truth": truth["values"][k],
                              "sigma": m.get("sigmas", {}).get(k)} for k in KEYS]
    return rows


def refuse(rows: list[dict]) -> list[dict]:
    """``rows`` with the fused rows made again from the methods' rows (the current constants)."""
    runs: dict = {}
    for r in rows:
        if r["method"] != "fused":
            runs.setdefault((r["scene"], r["cameras"], r["inputs"]), {}).setdefault(
                r["method"], {"values": {}, "side": "right"})["values"][r["key"]] = r["value"]
    truth = {(r["scene"], r["key"]): r["truth"] for r in rows}
    out = [r for r in rows if r["method"] != "fused"]
    for (scene, cameras, inputs), per in runs.items():
        f = fuse(per, inputs)
        out += [{"scene": scene, "cameras": cameras, "inputs": inputs, "method": "fused", "key": k,
                 "value": f["values"][k], "truth": truth[(scene, k)], "sigma": f["sigmas"][k]} for k in KEYS]
    return out


def summary(rows: list[dict]) -> dict:
    """{(cameras, inputs): {method: {key: (median |err|, max |err|, n)}}} in mm."""
    out: dict = {}
    for r in rows:
        e = abs(r["value"] - r["truth"])
        out.setdefault((r["cameras"], r["inputs"]), {}).setdefault(r["method"], {}) \
           .setdefault(r["key"], []).append(e)
    return {g: {m: {k: (float(np.median(v)), float(np.max(v)), len(v)) for k, v in d.items()}
                for m, d in ms.items()} for g, ms in out.items()}


def coverage(rows: list[dict]) -> dict:
    """{(cameras, inputs): fraction of fused values within one error bar of the truth}."""
    hits: dict = {}
    for r in rows:
        if r["method"] == "fused" and r["sigma"]:
            hits.setdefault((r["cameras"], r["inputs"]), []).append(abs(r["value"] - r["truth"]) <= r["sigma"])
    return {g: (float(np.mean(h)), len(h)) for g, h in hits.items()}


def print_tables(rows: list[dict]) -> None:
    """Markdown tables: median / max |error| (mm) per measurement (rows) and method (columns)."""
    cov = coverage(rows)
    for (cameras, inputs), ms in summary(rows).items():
        n = len({r["scene"] for r in rows if (r["cameras"], r["inputs"]) == (cameras, inputs)})
        print(f"\n== cameras {cameras}, inputs {inputs}: |error| median / max (mm), {n} scenes")
        methods = [m for m in (*METHODS, "fused") if m in ms]
        print("| mm | " + " | ".join(NAMES[m] for m in methods) + " |")
        print("|---|" + "---|" * len(methods))
        for k in KEYS:
            cells = [f"{ms[m][k][0]:.1f} / {ms[m][k][1]:.1f}" for m in methods]
            print(f"| {k[:-3].replace('_', ' ')} | " + " | ".join(cells) + " |")
        if (cameras, inputs) in cov:
            f, n = cov[(cameras, inputs)]
            print(f"fused: {100 * f:.0f} % of {n} true values within one error bar (target 60-76 %)")
    f_all = [abs(r["value"] - r["truth"]) <= r["sigma"] for r in rows if r["method"] == "fused" and r["sigma"]]
    if f_all:
        print(f"\nall runs: {100 * np.mean(f_all):.0f} % of {len(f_all)} true values within one error bar")


USAGE = __doc__.split("\n\n")[1]


def more_records(cfg: BenchConfig) -> list[dict]:
    """The rows of ``cfg.more_records`` (records files); ValueError naming a missing one."""
    rows = []
    for f in cfg.more_records:
        if not Path(f).is_file():
            raise ValueError(f"more_records: {f}: no such file (benchmarks.photos_unseen writes OUT/records.json)")
        rows += json.loads(Path(f).read_text())
    return rows


def main(argv=None) -> int:
    with cli_errors():
        cfg = from_cli(BenchConfig, sys.argv[1:] if argv is None else argv, USAGE)
    out = Path(cfg.out)
    with cli_errors(RuntimeError):
        extra = more_records(cfg)  # before any work: a wrong path fails at once
        rows = refuse(json.loads((out / "records.json").read_text())) if cfg.from_records else records(cfg)
    out.mkdir(parents=True, exist_ok=True)
    (out / "records.json").write_text(json.dumps(rows, indent=1))
    print_tables(rows)
    cal = calibrate(rows + extra, KEYS)
    if cal:
        print_calibration(cal, KEYS)
    if cfg.plot != "none" and rows:
        from . import _plots  # noqa: PLC0415  (dispatch, after the arguments are parsed: matplotlib, +0.4 s on --help)

        png = _plots.measurements(rows, Path(cfg.plot or out / "measurements.png"), KEYS, METHODS, NAMES, LIMIT)
        print(f"wrote {out / 'records.json'} and {png}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
