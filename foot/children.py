"""Child processes that never outlive their driver: the one implementation every driver uses.

* :func:`start_child` starts a command in its own process group (so a signal meant for the
  group reaches its own children too) with a parent-death signal: on Linux the kernel sends
  the child SIGTERM when the driver dies, even by SIGKILL (``PR_SET_PDEATHSIG``);
* :func:`stop_on_signals` turns SIGTERM and SIGHUP into ``SystemExit(128 + signal)`` in the
  main thread, as Ctrl-C raises ``KeyboardInterrupt``, so ``finally`` blocks run;
* :func:`end_group` ends a child's whole process group: SIGTERM, then SIGKILL after a grace.

``pipeline.runcmd.run_command`` (photos, demo) and ``synth.jobs.run_pool`` (the dataset's
render workers) are built on these.
"""
from __future__ import annotations

import ctypes
import os
import signal
import subprocess
import threading
import time
from contextlib import contextmanager
from typing import Iterator

#: prctl option number of PR_SET_PDEATHSIG (linux/prctl.h)
PR_SET_PDEATHSIG = 1
#: the signals that stop a driver
_STOPS = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}


def die_with_parent(sig: int = signal.SIGTERM) -> bool:
    """Ask the kernel to send ``sig`` to this process when its parent dies (Linux); False where
    that is not available (the parent's signal handlers still end its children)."""
    try:
        return ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


def _preexec(parent: int):
    """The child's first steps after fork: its own process group, death with the parent, and
    exit at once when the parent already died before the death signal was armed."""

    def run() -> None:
        os.setpgid(0, 0)
        die_with_parent()
        if os.getppid() != parent:
            os._exit(143)
    return run


def start_child(argv: list[str], **popen) -> subprocess.Popen:
    """``subprocess.Popen(argv, **popen)`` in its own process group, dying with this process."""
    return subprocess.Popen(argv, preexec_fn=_preexec(os.getpid()), **popen)


def end_group(proc: subprocess.Popen, grace_s: float = 5.0) -> None:
    """End ``proc`` and everything in its process group: SIGTERM, then SIGKILL after
    ``grace_s`` seconds to whatever is left of the group (the leader is reaped last, so its
    group id cannot be reused meanwhile)."""
    held = signal.pthread_sigmask(signal.SIG_BLOCK, _STOPS)  # a second Ctrl-C must not cut this short
    try:
        if proc.returncode is None:
            _kill_group(proc.pid, signal.SIGTERM)
            deadline = time.monotonic() + grace_s
            while not _exited(proc.pid) and time.monotonic() < deadline:
                time.sleep(0.02)
            _kill_group(proc.pid, signal.SIGKILL)
        proc.wait()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def _kill_group(pgid: int, sig: int) -> None:
    try:
        os.killpg(pgid, sig)
    except (ProcessLookupError, PermissionError):
        pass


def _exited(pid: int) -> bool:
    """Whether child ``pid`` has exited, without reaping it."""
    try:
        return os.waitid(os.P_PID, pid, os.WEXITED | os.WNOHANG | os.WNOWAIT) is not None
    except ChildProcessError:
        return True


@contextmanager
def stop_on_signals() -> Iterator[None]:
    """SIGTERM and SIGHUP raise ``SystemExit(128 + signal)`` in the main thread inside the
    block, so drivers end their children (as Ctrl-C does) instead of vanishing and leaving
    them running. A signal the process was started ignoring stays ignored (``nohup`` keeps
    a hang-up from ending the run). Elsewhere than the main thread this does nothing."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def handler(signum, frame):
        raise SystemExit(128 + signum)

    old = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGHUP)
           if signal.getsignal(s) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for s, h in old.items():
            signal.signal(s, h)
