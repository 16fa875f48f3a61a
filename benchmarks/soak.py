"""Soak: 200 tiny samples through render -> train -> predict -> reconstruct, with kills at
random moments and corrupt files injected, then counts of what was lost or duplicated.

    python -m benchmarks.soak [n=200] [kills=3] [seed=0] [out=/tmp/soak]
    python -m benchmarks.soak photos=true [runs=50] [seed=0] [out=/tmp/soak_photos] [real=IMAGES [board=a4]]

``photos=true``: the photos command's soak (:mod:`benchmarks.soak_photos`): runs into one out=
with random kills, bad photos and reruns, counting runs that mixed, orphaned a step or were
refused wrongly (all must be 0).

Prints one table: per stage the kills (SIGKILL at a random moment), the runs that resumed,
and every bad input met with the line the command reported it with; then samples lost and
duplicated (both must be 0).
"""
from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from foot.config import from_cli
from foot.errors import cli_errors

TINY = ["width=64", "height=64", "spp=1", "workers=0", "threads=2"]
ENV = {**os.environ, "OMP_NUM_THREADS": "2", "OMP_WAIT_POLICY": "PASSIVE"}


def _cmd(module: str, *args) -> list[str]:
    return [sys.executable, "-m", module, *map(str, args)]


def run(module: str, *args) -> subprocess.CompletedProcess:
    return subprocess.run(_cmd(module, *args), env=ENV, capture_output=True, text=True)


def killed_then_finished(module: str, args: list, kills: int, rng: random.Random, window: tuple) -> dict:
    """Start the command, SIGKILL it at random moments ``kills`` times, then let it finish."""
    resumed = 0
    for _ in range(kills):
        p = subprocess.Popen(_cmd(module, *args), env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
        time.sleep(rng.uniform(*window))
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            resumed += 1
        p.wait()
    last = run(module, *args)
    if last.returncode != 0:
        raise SystemExit(f"{module} did not finish after the kills: {last.stderr.strip()[-500:]}")
    return {"kills": kills, "resumed": resumed, "stdout": last.stdout, "stderr": last.stderr}


def first_error(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if "error" in ln.lower() or "warning" in ln.lower()]
    return (lines or ["(nothing reported)"])[0].strip()[:140]


def count_samples(shards: dict) -> tuple[int, int, set]:
    """(samples, duplicates, keys) of ``{shard index: sample keys}`` (foot.io.shards.complete_shards)."""
    keys = [k for ks in shards.values() for k in ks]
    return len(keys), len(keys) - len(set(keys)), set(keys)


def corrupt(path: Path, how: str) -> None:
    data = path.read_bytes()
    path.write_bytes(b"" if how == "empty" else data[: len(data) // 3])


@dataclass(frozen=True)
class SoakArgs:
    """The benchmark's arguments."""

    n: int = 200
    """Samples rendered (the pipeline soak)."""
    kills: int = 3
    """SIGKILLs at random moments per killed stage (render, train)."""
    seed: int = 0
    """Seed of the kill moments (and of the photos soak's choices)."""
    out: Optional[str] = None
    """Work folder, emptied first (None: /tmp/soak, or /tmp/soak_photos with photos=true)."""
    photos: bool = False
    """Run the photos command's soak (benchmarks.soak_photos) instead."""
    runs: int = 50
    """Photos soak: runs of the photos command."""
    real: Optional[str] = None
    """Photos soak: a folder of real photos (the real steps run)."""
    board: Optional[str] = None
    """Photos soak with real=: board= of the photos command."""


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(SoakArgs, sys.argv[1:] if argv is None else argv, __doc__)
    if args.photos:
        from benchmarks.soak_photos import report, soak  # noqa: PLC0415  (dispatch: numpy, PIL, +0.1 s on --help)

        work, extra = Path(args.out or "/tmp/soak_photos"), (f"board={args.board}",) if args.board else ()
        raise SystemExit(1 if report(soak(args.runs, args.seed, work, args.real, extra), work) else 0)
    rng, out = random.Random(args.seed), Path(args.out or "/tmp/soak")
    shutil.rmtree(out, ignore_errors=True)
    from foot.io.shards import complete_shards  # noqa: PLC0415  (dispatch: numpy, OpenEXR, +0.3 s on --help)
    from tests.helpers.toy import write_toy_scan  # noqa: PLC0415  (dispatch: numpy, +0.06 s on --help)
    write_toy_scan(out / "scans" / "toy_a")
    rows, bad = [], []

    shards = out / "shards"
    r = killed_then_finished("synth.dataset", [f"out={shards}", f"n={args.n}", "shard_size=20", f"scans={out / 'scans'}",
                                               "seed=1", *TINY], args.kills, rng, (4.0, 15.0))
    n, dup, keys = count_samples(complete_shards(shards))
    lost = len({f"{i:08d}" for i in range(args.n)} - keys)
    rows.append(("render", r["kills"], r["resumed"]))

    # corrupt copies of two shards: training must name them and go on without them
    data = out / "train_data"
    shutil.copytree(shards, data)
    tars = sorted(data.glob("shard-*.tar"))
    corrupt(tars[0], "truncated")
    corrupt(tars[1], "empty")
    t = killed_then_finished("train", [f"data={data}", f"out={out / 'run'}", "steps=60", "width=64", "height=64",
                                       "batch_size=4", "workers=0", "device=cpu", "val_every=30", "ckpt_every=10",
                                       "val_scans=[]"], args.kills, rng, (6.0, 12.0))
    rows.append(("train", t["kills"], t["resumed"]))
    bad.append(("train", "2 corrupt shards (truncated, empty)", first_error(t["stdout"] + t["stderr"])))

    scene = out / "scene"
    s = run("synth.scene", f"out={scene}", "views=4", "width=96", "height=128", "spp=1", "scan=toy_a",
            f"scans={out / 'scans'}", "threads=2")
    if s.returncode != 0:
        raise SystemExit(f"synth.scene failed: {s.stderr[-500:]}")
    p = run("train.predict", f"ckpt={out / 'run' / 'last.ckpt'}", f"scene={scene}", "device=cpu")
    rows.append(("predict", 0, 0))
    bad.append(("predict", "-", first_error(p.stderr) if p.returncode else "(none)"))
    name = sorted((scene / "pred").glob("*.exr"))[0]
    corrupt(name, "truncated")
    rc = run("reconstruct", f"scene={scene}", "method=sfm", "inputs=oracle", "sfm.poisson_depth=5")
    rp = run("reconstruct", f"scene={scene}", "method=sfm", "inputs=pred", "sfm.poisson_depth=5")
    bad.append(("reconstruct", f"truncated {name.name}", first_error(rp.stderr)))
    rows.append(("reconstruct", 0, 0))

    print("| stage | kills | runs that resumed |\n|---|---|---|")
    for stage, k, res in rows:
        print(f"| {stage} | {k} | {res} |")
    print("\n| stage | bad input met | how it was reported |\n|---|---|---|")
    for stage, what, line in bad:
        print(f"| {stage} | {what} | `{line}` |")
    print(f"\nsamples rendered {n} of {args.n}: lost {lost}, duplicated {dup}; "
          f"train reached step 60: {(out / 'run' / 'last.ckpt').is_file()}; "
          f"reconstruct from oracle labels: exit {rc.returncode}, from the corrupted predictions: exit {rp.returncode}")
    if lost or dup:
        raise SystemExit(1)


if __name__ == "__main__":
    main()
