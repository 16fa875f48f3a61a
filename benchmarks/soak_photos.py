"""Photos soak: many runs of ``pipeline.photos`` into one out=, killed at random moments, with
bad photos and reruns of fewer photos, then counts of what went wrong (all must be 0).

    python -m benchmarks.soak photos=true [runs=50] [seed=0] [out=/tmp/soak_photos] [real=IMAGES]

Each run picks a random subset (3-8) of a pool of photos (portrait, with one landscape among
them now and then) and one of: a clean run, a run killed by SIGTERM or SIGKILL at a random
moment, a run with one unreadable photo added. The process is the real ``pipeline.photos``
(its staging, swap, marker, signals and children); its steps are the quick stand-ins of
``tests/helpers/fake_photo_steps.py`` unless ``real=IMAGES`` gives a folder of real photos,
when the real steps run (minutes a run). After every run it checks:

* mixed: ``out=`` is not one whole run (its photos.json, rgb/, predictions and page disagree,
  or a finished run's photos are not the ones it was given, or a failed or killed run changed
  the previous result);
* orphaned: a step of the run still runs after the photos command has ended;
* refused wrongly: a run was refused as "not this command's", or (stand-in steps) a clean run
  did not end well;
* bad line: a bad photo was not reported in one ``error:`` line naming it, or any output held a
  traceback.
"""
from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import numpy as np
from PIL import Image

ROOT = Path(__file__).resolve().parents[1]
KINDS = ("clean", "sigterm", "sigkill", "bad_photo")


def make_pool(folder: Path, n: int = 8) -> list[Path]:
    """``n`` small photos (80x60 portrait, the last landscape)."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        shape = (60, 80, 3) if i == n - 1 else (80, 60, 3)
        Image.fromarray(np.full(shape, 25 * i, np.uint8)).save(folder / f"p{i:02d}.jpg")
    return sorted(folder.glob("*.jpg"))


def live(text: str) -> list[int]:
    """Live (not zombie) processes whose command line mentions ``text``."""
    found = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            state = (d / "stat").read_text().rsplit(")", 1)[1].split()[0]
        except (OSError, IndexError):
            continue
        if text in cmd and state != "Z":
            found.append(int(d.name))
    return found


def whole(out: Path) -> tuple[bool, list]:
    """Whether ``out`` is one whole run, and its photos."""
    try:
        s = json.loads((out / "photos.json").read_text())
    except (OSError, ValueError):
        return False, []
    rgb = sorted(p.stem for p in (out / "rgb").glob("*.png"))
    pred = sorted(p.stem for d in ("pred", "unregistered") for p in (out / d).glob("*.exr"))
    page = (out / "index.html").read_text() if (out / "index.html").is_file() else ""
    ok = rgb == sorted(s["photos"]) == pred and set(s["registered"]) <= set(s["photos"]) \
        and f"from {len(rgb)} photos" in page
    return ok, sorted(s["photos"])


def command(images: Path, out: Path, real: bool, extra: tuple = ()) -> list[str]:
    """The photos command (real steps, or the stand-ins) with ``extra`` key=value arguments."""
    if real:
        return [sys.executable, "-m", "pipeline.photos", f"images={images}", f"out={out}", *extra]
    return [sys.executable, "-m", "tests.helpers.fake_photo_steps", "photos", f"images={images}", f"out={out}"]


def one_run(i: int, kind: str, pool: list[Path], work: Path, rng: random.Random, real: bool,
            window: float, extra: tuple = ()) -> dict:
    """One run of the command; the checks of the module doc."""
    out, images = work / "out", work / f"img{i:03d}"
    chosen = sorted(rng.sample(pool, rng.randint(3, len(pool))))
    images.mkdir()
    for p in chosen:
        shutil.copy(p, images / p.name)
    if kind == "bad_photo":
        (images / "zz_bad.jpg").write_bytes(b"\xff\xd8 half a download")
    before = (out / "photos.json").read_bytes() if (out / "photos.json").is_file() else None
    env = {**os.environ, "FAKE_STEP_S": str(rng.uniform(0.05, 0.6)), "OMP_NUM_THREADS": "1"}
    t0 = time.monotonic()
    p = subprocess.Popen(command(images, out, real, extra), cwd=ROOT, env=env, stdout=subprocess.PIPE,
                         stderr=subprocess.PIPE, text=True, start_new_session=True)
    stage, in_step = work / f".out.partial-{p.pid}", False
    if kind in ("sigterm", "sigkill"):
        try:
            p.wait(timeout=rng.uniform(0.2, window))
        except subprocess.TimeoutExpired:
            in_step = bool(live(str(stage)))
            p.send_signal(signal.SIGTERM if kind == "sigterm" else signal.SIGKILL)
    stdout, stderr = p.communicate()
    wall = time.monotonic() - t0
    deadline = time.monotonic() + 5.0
    while live(str(stage)) and time.monotonic() < deadline:
        time.sleep(0.05)
    return {**judge(kind, p.returncode, stdout, stderr, out, before, [c.stem for c in chosen],
                    bool(live(str(stage))), wall, real), "killed_in_step": in_step}


def judge(kind: str, rc: int, stdout: str, stderr: str, out: Path, before, chosen: list, orphan: bool,
          wall: float, real: bool = False) -> dict:
    """The counts of one run (see the module doc)."""
    ok, got = whole(out) if out.exists() else (True, [])
    now = (out / "photos.json").read_bytes() if (out / "photos.json").is_file() else None
    if rc == 0:
        mixed = not ok or got != sorted(chosen)
    else:  # the previous result, untouched (or, killed after the swap, this run's whole result)
        mixed = not ok or (now != before and got != sorted(chosen))
    lines = stderr.strip().splitlines()
    refused = (kind == "clean" and rc != 0 and not real) or "not this command's" in stderr
    bad_line = "Traceback" in stdout + stderr or (
        kind == "bad_photo" and not (rc == 2 and len(lines) == 1 and "zz_bad.jpg" in lines[0]))
    return {"kind": kind, "rc": rc, "mixed": mixed, "orphaned": orphan, "refused_wrongly": refused,
            "bad_line": bad_line, "wall_s": wall, "last": lines[-1][:120] if lines else ""}


def soak(runs: int, seed: int, work: Path, real_images: str | None = None, extra: tuple = ()) -> list[dict]:
    """``runs`` runs into one out= (see the module doc); one result dict each."""
    rng = random.Random(seed)
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir(parents=True)
    pool = sorted(Path(real_images).glob("*")) if real_images else make_pool(work / "pool")
    window = 30.0 if real_images else 6.0  # seconds: kills land inside the steps
    results = []
    for i in range(runs):
        r = one_run(i, rng.choice(KINDS), pool, work, rng, bool(real_images), window, extra)
        results.append(r)
        flags = [k for k in ("mixed", "orphaned", "refused_wrongly", "bad_line") if r[k]]
        print(f"run {i:3d} {r['kind']:9s} exit {r['rc']:4d} {r['wall_s']:5.1f} s {' '.join(flags) or 'ok'}"
              f"  {r['last'][:70]}", flush=True)
    return results


def report(results: list[dict], work: Path) -> int:
    """Print the table; the number of problems."""
    kinds = Counter(r["kind"] for r in results)
    print("\n| run kind | runs | exit 0 | exit 2 | killed (143, -15, -9) | killed while a step ran |\n"
          "|---|---|---|---|---|---|")
    for k in KINDS:
        rs = [r for r in results if r["kind"] == k]
        print(f"| {k} | {kinds[k]} | {sum(r['rc'] == 0 for r in rs)} | {sum(r['rc'] == 2 for r in rs)} | "
              f"{sum(r['rc'] in (143, -15, -9) for r in rs)} | {sum(r['killed_in_step'] for r in rs)} |")
    stale = [p.name for p in work.glob(".out.partial-*")]
    counts = {k: sum(r[k] for r in results) for k in ("mixed", "orphaned", "refused_wrongly", "bad_line")}
    print(f"\n{len(results)} runs: mixed {counts['mixed']}, orphaned {counts['orphaned']}, "
          f"refused wrongly {counts['refused_wrongly']}, bad error lines {counts['bad_line']}; "
          f"staging folders left at the end {len(stale)} (a SIGKILLed run's, removed by the next run)")
    return sum(counts.values())
