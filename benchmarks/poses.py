"""Photos without calibration: pose, scale and floor errors, and seconds per stage.

Usage: python -m benchmarks.poses [scene=DIR] [sheet=aruco_a3|a4|letter] [inputs=oracle|pred]
                                  [poses_from=auto|toc|board] [views=12] [seed=0]

A rendered eval scene with the printed ArUco frame (or a plain sheet of paper, ``sheet=``)
under the foot (``synth.scene ... sheet=aruco_a3``; rendered into ``scene=`` with Blender
when that folder is missing) is copied without its cameras; ``python -m reconstruct.poses
board=SHEET`` recovers them:
from the board's markers (``poses_from=auto`` or ``board``), or from the TOC maps with the
board fixing only scale and floor (``toc``). Printed: rotation and camera-centre errors after the best
similarity, scale error (camera-to-camera distances), height and floor-tilt errors (no
alignment: the board fixes them), the seconds of each command, and the chamfer of
FOCUS-SfM, FOCUS-O and the hybrid from the recovered cameras against the calibrated run
(meshes brought to the true frame by a rigid motion: the heading about Z and the floor
position are the foot's, not the scene's).
"""
from __future__ import annotations

import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from foot.config import from_cli
from foot.errors import cli_errors
from foot.io import mesh_io
from foot.geometry.camera import Camera
from foot.geometry.metrics import evaluate
from foot.scene.folder import Scene
from reconstruct.similarity import umeyama


def timed(*args: str) -> float:
    """Wall seconds of ``python -m ARGS``; a failure ends the benchmark with its last line."""
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", *args], capture_output=True, text=True)
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["(no output)"])[-1]
        raise SystemExit(f"python -m {args[0]} failed after {time.perf_counter() - t0:.1f} s: {last}")
    return time.perf_counter() - t0


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(a @ b.T) - 1) / 2, -1, 1))))


def pose_table(got: dict[str, Camera], truth: dict[str, Camera]) -> tuple[dict, tuple]:
    names = sorted(got)
    C, T = np.array([got[n].center for n in names]), np.array([truth[n].center for n in names])
    s, R, t = umeyama(C, T)
    centre = np.linalg.norm(s * C @ R.T + t - T, axis=1)
    rot = [angle_deg(got[n].R @ R.T, truth[n].R) for n in names]
    i, j = np.triu_indices(len(names), 1)
    ratio = np.linalg.norm(C[i] - C[j], axis=1) / np.linalg.norm(T[i] - T[j], axis=1)
    tilt = [np.degrees(np.arccos(np.clip(got[n].R[:, 2] @ truth[n].R[:, 2], -1, 1))) for n in names]
    row = {"views": len(names), "rotation deg (max)": max(rot), "centre mm (max)": 1e3 * centre.max(),
           "scale error % (similarity)": 100 * abs(1 / s - 1),
           "focal error % (max)": 100 * max(abs(got[n].K[0, 0] / truth[n].K[0, 0] - 1) for n in names),
           "scale error % (max)": 100 * np.abs(ratio - 1).max(),
           "height error mm (max)": 1e3 * np.abs(C[:, 2] - T[:, 2]).max(), "floor tilt deg (max)": max(tilt)}
    return row, (R, T.mean(0) - C.mean(0) @ R.T)  # the rigid part: the board fixed the scale


def stale_predictions(scene: Path, ckpt: Path = Path("models/foot_predictor.ckpt")) -> bool:
    """True when ``scene/pred`` is missing or older than the shipped checkpoint (predicted by
    an earlier one)."""
    made = scene / "pred" / "predict.json"
    return not made.is_file() or made.stat().st_mtime < ckpt.stat().st_mtime


def render(scene: Path, views: int, seed: int, sheet: str) -> None:
    print(f"rendering {scene} (Blender, {views} views) ...", flush=True)
    subprocess.run([sys.executable, "-m", "synth.scene", f"out={scene}", f"views={views}", "width=480",
                    "height=640", "spp=16", "scan=scan_07", f"seed={seed}", f"sheet={sheet}"], check=True)


@dataclass(frozen=True)
class PosesBenchArgs:
    """The benchmark's arguments."""

    scene: Optional[str] = None
    """Calibrated scene folder with the sheet in view, rendered there when missing (None:
    outputs/bench/board_scene for aruco_a3, else outputs/bench/SHEET_scene)."""
    sheet: str = "aruco_a3"
    """The sheet under the foot: aruco_a3 (the printed ArUco frame), a4 or letter (plain paper)."""
    inputs: str = "oracle"
    """TOC maps the poses and meshes come from: oracle (exact labels) or pred (the shipped predictor)."""
    poses_from: str = "auto"
    """reconstruct.poses' poses_from: auto, toc or board."""
    views: int = 12
    """Views of a newly rendered scene."""
    seed: int = 0
    """Render seed of a newly rendered scene."""

    def validate(self) -> None:
        for key, allowed in (("sheet", ("aruco_a3", "a4", "letter")), ("inputs", ("oracle", "pred")),
                             ("poses_from", ("auto", "toc", "board"))):
            if getattr(self, key) not in allowed:
                raise ValueError(f"{key} must be one of {', '.join(allowed)}, got {getattr(self, key)!r}")


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(PosesBenchArgs, sys.argv[1:] if argv is None else argv, __doc__)
    scene = Path(args.scene) if args.scene else Path("outputs/bench") / (
        "board_scene" if args.sheet == "aruco_a3" else f"{args.sheet}_scene")
    if not (scene / "cameras.json").is_file():
        render(scene, args.views, args.seed, args.sheet)
    if args.inputs == "pred" and stale_predictions(scene):
        timed("train.predict", f"scene={scene}")
    with tempfile.TemporaryDirectory() as tmp:
        blind = Path(tmp) / "scene"
        shutil.copytree(scene, blind, ignore=shutil.ignore_patterns("recon", "cameras.json", "sparse"))
        secs = {"poses": timed("reconstruct.poses", f"scene={blind}", f"inputs={args.inputs}", f"board={args.sheet}",
                                 f"poses_from={args.poses_from}")}
        got = {c.name: c for c in Scene(blind).cameras()}
        for kind in ("pred", "oracle"):  # as pipeline.photos does: unposed views take no part
            for f in (blind / kind).glob("*.exr"):
                if f.stem not in got:
                    (blind / "unregistered" / kind).mkdir(parents=True, exist_ok=True)
                    f.rename(blind / "unregistered" / kind / f.name)
        truth = {c.name: c for c in Scene(scene).cameras()}
        row, (R, t) = pose_table(got, truth)
        print(f"\n== poses (poses_from={args.poses_from}, inputs={args.inputs}), no cameras given")
        row["heading error deg"] = float(np.degrees(np.arctan2(R[1, 0], R[0, 0])))
        for k, v in row.items():
            print(f"{k:>24}: {v:.4g}" if isinstance(v, float) else f"{k:>24}: {v}")
        gt = mesh_io.load_mesh(scene / "mesh.obj")
        print(f"\n== reconstruction, inputs={args.inputs}: chamfer mean (mm) and seconds")
        print(f"{'method':>8} {'calibrated':>11} {'recovered':>10} {'ratio':>6}")
        secs["reconstruct (calibrated)"] = timed("reconstruct", f"scene={scene}", "method=all", f"inputs={args.inputs}")
        secs["reconstruct (recovered)"] = timed("reconstruct", f"scene={blind}", "method=all", f"inputs={args.inputs}")
        for m in ("sfm", "o", "sfm+o"):
            cal = evaluate(mesh_io.load_mesh(scene / "recon" / m / "mesh.ply"), gt)["chamfer_mm"]["mean"]
            v, f = mesh_io.load_mesh(blind / "recon" / m / "mesh.ply")
            rec = evaluate((v @ R.T + t, f), gt)["chamfer_mm"]["mean"]
            print(f"{m:>8} {cal:>11.3f} {rec:>10.3f} {rec / cal:>6.3f}")
        print("\n== seconds (wall, whole commands)")
        for k, v in secs.items():
            print(f"{k:>26}: {v:.1f}")


if __name__ == "__main__":
    main()
