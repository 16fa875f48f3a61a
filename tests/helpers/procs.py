"""Live processes of this machine from /proc, for the tests that kill drivers and look for
children left behind."""
from __future__ import annotations

import os
from pathlib import Path


def alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie waiting to be reaped does not)."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return False


def live(text: str) -> list[int]:
    """Running processes (not zombies, not this one) whose command line mentions ``text``."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit() or int(d.name) == os.getpid():
            continue
        try:
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if text in cmd and alive(int(d.name)):
            out.append(int(d.name))
    return out


def default_signals() -> None:
    """``preexec_fn`` of a driver a test signals: SIGINT, SIGTERM and SIGHUP back to their
    default dispositions, so a suite run in the background (SIGINT ignored) or under nohup
    (SIGHUP ignored) tests what a person's terminal gives the command."""
    import signal  # noqa: PLC0415

    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, signal.SIG_DFL)
