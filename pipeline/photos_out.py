"""How ``pipeline.photos`` owns its ``out=`` folder: staged, swapped in whole, marked.

* A run builds everything in a staging folder beside ``out=`` (``.NAME.partial-PID``) and,
  when it ends well, swaps it in whole (:func:`foot.io.atomic.replace_folder`: one atomic
  exchange on Linux); until then ``out=`` holds the previous result, untouched.
* A failed or interrupted run removes its staging folder; its step logs move to
  ``.NAME.failed/logs/`` beside ``out=`` (the error line names the log). A run killed
  outright (SIGKILL) leaves its staging folder, which the next run removes: its marker
  names the process, and that process is gone.
* The marker file ``.focus-photos`` (JSON: pid and process start time) says a folder is the
  command's own; ``out=`` may be missing, empty, or the command's own (marker, or the
  ``photos.json`` of an earlier version), and anything else is refused in one line.
"""
from __future__ import annotations

import json
import os
import shutil
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional

from foot.io.atomic import replace_folder, write_json_atomic

#: the file that marks a folder as the photos command's own
MARKER = ".focus-photos"


def check_out(out: Path, images: Path) -> None:
    """ValueError (one line) when ``out`` cannot be the photos command's folder: a file, a
    folder of something else, or the folder that holds (or lies inside) the photos."""
    out, images = Path(out).resolve(), Path(images).resolve()
    if out == images or out in images.parents:
        raise ValueError(f"images={images} lies inside out={out}: a finished run replaces out= whole; "
                         "keep the photos elsewhere")
    if out.exists() and not out.is_dir():
        raise ValueError(f"out={out} is a file, not a folder")
    if out.is_dir() and any(out.iterdir()) and not is_own(out):
        raise ValueError(f"out={out} holds files that are not this command's (no {MARKER}): "
                         "give a new or empty folder")


def is_own(folder: Path) -> bool:
    """Whether ``folder`` is a photos command's output (its marker, or an earlier version's
    ``photos.json`` or step logs beside ``rgb/``)."""
    folder = Path(folder)
    return ((folder / MARKER).is_file() or (folder / "photos.json").is_file()
            or ((folder / "rgb").is_dir() and (folder / "logs" / "predict.log").is_file()))


def staging_path(out: Path, pid: Optional[int] = None) -> Path:
    """The staging folder of process ``pid`` (default: this one) for ``out``."""
    out = Path(out).resolve()
    return out.with_name(f".{out.name}.partial-{os.getpid() if pid is None else pid}")


def failed_path(out: Path) -> Path:
    """Where the logs of the last failed run into ``out`` go."""
    out = Path(out).resolve()
    return out.with_name(f".{out.name}.failed")


def process_start(pid: int) -> Optional[str]:
    """The start time of process ``pid`` (clock ticks since boot, /proc/PID/stat field 22),
    None when there is no such process; "?" where /proc cannot tell."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except FileNotFoundError:
        return None
    except OSError:
        return "?"
    return stat.rsplit(")", 1)[-1].split()[19]


def write_marker(folder: Path) -> None:
    """Mark ``folder`` as this process' photos output."""
    write_json_atomic(Path(folder) / MARKER, {"command": "pipeline.photos", "pid": os.getpid(),
                                              "start": process_start(os.getpid())})


def is_stale(stage: Path, grace_s: float = 60.0) -> bool:
    """Whether a staging folder belongs to a process that is gone; one without a readable
    marker is stale once it is ``grace_s`` old (a run writes its marker right after mkdir)."""
    try:
        mark = json.loads((stage / MARKER).read_text())
        pid, start = int(mark["pid"]), mark.get("start")
    except (OSError, ValueError, KeyError, TypeError):
        try:
            return time.time() - stage.stat().st_mtime > grace_s
        except OSError:
            return False
    now = process_start(pid)
    return now is None or (start is not None and now not in ("?", start))


def remove_stale(out: Path) -> list[Path]:
    """Remove the staging folders beside ``out`` left by runs that were killed; the removed paths."""
    out = Path(out).resolve()
    gone = []
    for stage in out.parent.glob(f".{out.name}.partial-*"):
        if stage.is_dir() and is_stale(stage):
            shutil.rmtree(stage, ignore_errors=True)
            gone.append(stage)
    return gone


@contextmanager
def staging(out: Path) -> Iterator[Path]:
    """A fresh, marked staging folder for ``out``; on any exit but :func:`swap_in` it is
    removed, keeping its logs in :func:`failed_path` (``out`` is never touched)."""
    remove_stale(out)
    stage = staging_path(out)
    shutil.rmtree(stage, ignore_errors=True)
    stage.mkdir(parents=True)
    write_marker(stage)
    try:
        yield stage
    finally:
        if stage.exists():
            keep_logs(stage, failed_path(out))
            shutil.rmtree(stage, ignore_errors=True)


def keep_logs(stage: Path, failed: Path) -> None:
    """Move a failed run's ``logs/`` to ``failed/logs`` (replacing an older failure's)."""
    if (stage / "logs").is_dir():
        shutil.rmtree(failed, ignore_errors=True)
        failed.mkdir(parents=True, exist_ok=True)
        replace_folder(stage / "logs", failed / "logs")


def swap_in(stage: Path, out: Path) -> Path:
    """Put the finished ``stage`` at ``out`` in one step; the previous result is removed after
    the swap, and an older failure's logs go too."""
    out = Path(out).resolve()
    replace_folder(stage, out)
    shutil.rmtree(failed_path(out), ignore_errors=True)
    return out
