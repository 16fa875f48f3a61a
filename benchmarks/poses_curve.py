"""Where poses from TOC matches alone stop working: pose error against TOC error.

Usage: python -m benchmarks.poses_curve [scene=DIR] [alphas=0,0.02,0.05,0.1,0.2,0.35,0.5,1]
                                        [plot=PNG]

A rendered eval scene with both the exact labels (``oracle/``) and the shipped predictor's
maps (``pred/``) (default the A4 scene of ``benchmarks.poses``; run that first) gives TOC
maps between the two: ``oracle + alpha * (pred - oracle)`` on the foot, the exact mask, so
alpha = 1 is the predictor's own error with its spatial structure and alpha = 0 is exact.
For each alpha the cameras are withheld and ``python -m reconstruct.poses poses_from=toc``
(no reference) recovers them. Printed per alpha: the TOC error (median over the foot, box
units), the views registered, rotation and camera-centre errors after the best similarity
(or why it failed), and seconds; plotted to ``plot``.
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from benchmarks.poses import pose_table
from foot.config import from_cli
from foot.errors import cli_errors
from foot.io.exr import read_maps, write_maps
from foot.scene.folder import Scene


def blend(scene: Path, out: Path, alpha: float) -> float:
    """Write ``out/pred/NAME.exr``: the oracle maps with the TOC moved ``alpha`` of the way
    to the prediction (where the prediction has the foot too). Returns the median TOC error."""
    errors = []
    (out / "pred").mkdir(parents=True, exist_ok=True)
    for f in sorted((scene / "oracle").glob("*.exr")):
        truth, pred = read_maps(f), read_maps(scene / "pred" / f.name)
        mask = truth["mask"] > 0.5
        mask = mask[..., 0] if mask.ndim == 3 else mask
        both = mask & ((pred["mask"][..., 0] if pred["mask"].ndim == 3 else pred["mask"]) > 0.5)
        toc = truth["toc"].copy()
        toc[both] += alpha * (pred["toc"][both] - truth["toc"][both])
        errors.append(np.linalg.norm(toc[mask] - truth["toc"][mask], axis=1))
        write_maps(out / "pred" / f.name, {**truth, "toc": np.clip(toc, 0, 1).astype(np.float32)}, float_normals=True)
    return float(np.median(np.concatenate(errors)))


def one(scene: Path, alpha: float, tmp: Path) -> dict:
    blind = tmp / f"alpha_{alpha:g}"
    shutil.copytree(scene, blind, ignore=shutil.ignore_patterns("recon", "cameras.json", "sparse", "pred", "poses.json"))
    row = {"alpha": alpha, "toc error (median)": blend(scene, blind, alpha)}
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "reconstruct.poses", f"scene={blind}", "inputs=pred",
                           "poses_from=toc"], capture_output=True, text=True)
    row["seconds"] = time.perf_counter() - t0
    if done.returncode != 0:
        row["failed"] = (done.stderr.strip().splitlines() or ["?"])[-1][:90]
        return row
    got = {c.name: c for c in Scene(blind).cameras()}
    truth = {c.name: c for c in Scene(scene).cameras()}
    errors, _ = pose_table(got, truth)
    row.update({k: errors[k] for k in ("views", "rotation deg (max)", "centre mm (max)")})
    return row


@dataclass(frozen=True)
class CurveArgs:
    """The benchmark's arguments."""

    scene: str = "outputs/bench/a4_scene"
    """Rendered eval scene folder with cameras.json, oracle/ and pred/ (benchmarks.poses'
    sheet=a4 inputs=pred scene)."""
    alphas: str = "0,0.02,0.05,0.1,0.2,0.35,0.5,1"
    """Comma list of alpha: the TOC maps are oracle + alpha * (pred - oracle)."""
    plot: str = "outputs/bench/poses_curve.png"
    """The PNG the curve is drawn to."""

    def values(self) -> list[float]:
        """``alphas`` as numbers; ValueError naming it otherwise."""
        try:
            return [float(a) for a in self.alphas.split(",")]
        except ValueError:
            raise ValueError(f"alphas must be a comma list of numbers, got {self.alphas!r}") from None

    def validate(self) -> None:
        self.values()


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(CurveArgs, sys.argv[1:] if argv is None else argv, __doc__)
        alphas = args.values()
    scene = Path(args.scene)
    if not (scene / "pred").is_dir() or not (scene / "cameras.json").is_file():
        raise SystemExit(f"{scene}: needs cameras.json, oracle/ and pred/ (run python -m benchmarks.poses "
                         f"sheet=a4 inputs=pred first)")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for alpha in alphas:
            rows.append(one(scene, alpha, Path(tmp)))
            r = rows[-1]
            print(f"alpha {alpha:5.2f}  toc {r['toc error (median)']:.4f}  "
                  + (f"FAILED: {r['failed']}" if "failed" in r else
                     f"views {r['views']:2d}  rot {r['rotation deg (max)']:.3f} deg  centre {r['centre mm (max)']:.2f} mm")
                  + f"  {r['seconds']:.0f} s", flush=True)
    from . import _plots  # noqa: PLC0415  (dispatch, after the arguments are parsed: matplotlib, +0.4 s on --help)

    _plots.poses_curve(rows, Path(args.plot))
    print(f"plot: {args.plot}")


if __name__ == "__main__":
    main()
