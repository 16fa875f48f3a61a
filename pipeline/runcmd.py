"""Run one command as a subprocess, its output in a log file, with a short progress line.

The demo runs every stage exactly as a user would type it (``python -m synth.dataset ...``);
the full output goes to ``LOG`` and, every ``progress_s`` seconds, the last line the command
printed (tqdm bars included) is echoed with the elapsed time. The command runs in its own
process group and dies with its driver (:mod:`foot.children`): SIGINT, SIGTERM and SIGHUP
on the driver end it, and so does the driver's death by SIGKILL.
"""
from __future__ import annotations

import os
import re
import shlex
import subprocess
import time
from pathlib import Path
from typing import Callable, Optional

from foot.children import end_group, start_child, stop_on_signals


class CommandError(RuntimeError):
    """A command exited with a non-zero status; ``last`` is the last line it printed and
    ``reason`` its own error in one line (its last ``error: ...`` line less the prefix, else
    its last line, e.g. an exception's)."""

    def __init__(self, message: str, last: str, reason: str = ""):
        super().__init__(message)
        self.last = last
        self.reason = reason or last


def _tail_lines(path: Path, nbytes: int, start: int = 0) -> list[str]:
    """The non-empty lines (stripped) of the last ``nbytes`` of a text file after byte
    ``start``, split at newlines and tqdm's carriage returns; [] when unreadable."""
    try:
        with open(path, "rb") as f:
            f.seek(0, os.SEEK_END)
            f.seek(max(start, f.tell() - nbytes))
            text = f.read().decode("utf-8", "replace")
    except OSError:
        return []
    return [p.strip() for p in re.split(r"[\r\n]+", text) if p.strip()]


def error_reason(path: Path, start: int = 0, nbytes: int = 16384) -> str:
    """The last ``error: ...`` line a command wrote to its log after byte ``start`` (less the
    prefix), else its last non-empty line; "" for an empty log."""
    lines = [ln for ln in _tail_lines(path, nbytes, start)
             if not ln.startswith("Set the environment variable HYDRA_FULL_ERROR")]
    errors = [ln[len("error:"):].strip() for ln in lines if ln.startswith("error:")]
    return errors[-1] if errors else (lines[-1] if lines else "")


def last_line(path: Path, nbytes: int = 4096, start: int = 0) -> str:
    """The last non-empty line of a text file after byte ``start``, splitting at newlines
    and tqdm's carriage returns."""
    lines = _tail_lines(path, nbytes, start)
    return lines[-1] if lines else ""


def tail(path: Path, lines: int = 25) -> str:
    """The last ``lines`` lines of a log (carriage-return updates collapsed)."""
    try:
        text = Path(path).read_text(errors="replace")
    except OSError:
        return ""
    rows = [r.split("\r")[-1] for r in text.splitlines()]
    return "\n".join(rows[-lines:])


def stage_env(threads: int, extra: Optional[dict] = None) -> dict:
    """The environment of a stage: thread caps (OMP, MKL, torch), passive OpenMP waits."""
    env = dict(os.environ)
    for k in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        env[k] = str(threads)
    env.setdefault("OMP_WAIT_POLICY", "PASSIVE")
    env["PYTHONUNBUFFERED"] = "1"
    env.update(extra or {})
    return env


def run_command(argv: list[str], log_path: Path, log: Callable[[str], None] = print,
                progress_s: float = 30.0, env: Optional[dict] = None, cwd: Optional[Path] = None) -> float:
    """Run ``argv``, appending its stdout/stderr to ``log_path``; returns the wall seconds.

    Raises :class:`CommandError` with the command, its exit status and the log's last lines
    when it fails (the log is kept).
    """
    log_path = Path(log_path)
    log_path.parent.mkdir(parents=True, exist_ok=True)
    cmd = shlex.join(argv)
    log(f"$ {cmd}")
    t0 = time.perf_counter()
    with open(log_path, "ab") as out:
        out.write(f"\n$ {cmd}\n".encode())
        out.flush()
        start = out.tell()
        with stop_on_signals():
            proc = start_child(argv, stdout=out, stderr=subprocess.STDOUT, env=env, cwd=cwd,
                               stdin=subprocess.DEVNULL)
            try:
                rc = _wait(proc, log_path, start, progress_s, log, t0)
            except BaseException:  # Ctrl-C, SIGTERM/SIGHUP (SystemExit), any error: end the group
                end_group(proc)
                raise
    wall = time.perf_counter() - t0
    if rc != 0:
        raise CommandError(f"command failed with exit status {rc} after {wall:.0f} s: {cmd}\n"
                           f"--- last lines of {log_path} ---\n{tail(log_path)}",
                           last_line(log_path, start=start), error_reason(log_path, start))
    return wall


def _wait(proc: subprocess.Popen, log_path: Path, start: int, progress_s: float,
          log: Callable[[str], None], t0: float) -> int:
    """Wait for ``proc``, echoing its newest log line every ``progress_s`` seconds; its exit status."""
    shown = ""
    while True:
        try:
            return proc.wait(timeout=progress_s if progress_s > 0 else None)
        except subprocess.TimeoutExpired:
            line = last_line(log_path, start=start)
            if line and line != shown:
                log(f"  {time.perf_counter() - t0:5.0f} s  {line[:110]}")
                shown = line
