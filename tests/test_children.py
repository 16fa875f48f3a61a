"""foot.children: a driver's children run in their own group and never outlive it."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.helpers.procs import default_signals, live

#: a driver that starts a sleeping child (which starts a sleeping grandchild) and waits
DRIVER = """
import sys, time
from foot.children import start_child, end_group, stop_on_signals
tag = sys.argv[1]
code = "import subprocess, sys, time; subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(60)', sys.argv[1] + '-grandchild']); time.sleep(60)"
with stop_on_signals():
    p = start_child([sys.executable, "-c", code, tag + "-child"])
    print(p.pid, flush=True)
    try:
        p.wait()
    except BaseException:
        end_group(p, grace_s=2)
        raise
"""


def gone(text: str, timeout: float = 10.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if not live(text):
            return True
        time.sleep(0.05)
    return False


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP, signal.SIGKILL])
def test_no_child_outlives_its_driver(tmp_path, sig):
    tag = f"children-test-{os.getpid()}-{int(sig)}"
    d = subprocess.Popen([sys.executable, "-c", DRIVER, tag], cwd=Path(__file__).resolve().parents[1],
                         stdout=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=default_signals)
    child = int(d.stdout.readline())
    assert os.getpgid(child) == child != os.getpgid(d.pid)  # its own process group
    t0 = time.monotonic()
    while len(live(f"{tag}-child")) < 2 and time.monotonic() - t0 < 20:
        time.sleep(0.05)
    assert len(live(f"{tag}-child")) == 2, live(tag)  # the child and its own child
    d.send_signal(sig)
    d.wait(timeout=20)
    try:
        if sig == signal.SIGKILL:  # nothing ran in the driver: the child dies with it (PR_SET_PDEATHSIG)
            assert gone(f"{tag}-child "), live(tag)
        else:  # the driver ends the child's whole group, its own child too
            assert gone(f"{tag}-child"), live(tag)
            assert d.returncode == {signal.SIGINT: -2, signal.SIGTERM: 143, signal.SIGHUP: 129}[sig]  # -2: KeyboardInterrupt
    finally:
        for pid in live(f"{tag}-child"):  # tidy up what was left
            os.kill(pid, signal.SIGKILL)


def test_a_hangup_the_driver_was_started_ignoring_stays_ignored():
    """Under nohup (SIGHUP ignored) a hang-up does not end the run; SIGTERM still does."""
    def nohup():
        default_signals()
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    tag = f"children-nohup-{os.getpid()}"
    d = subprocess.Popen([sys.executable, "-c", DRIVER, tag], cwd=Path(__file__).resolve().parents[1],
                         stdout=subprocess.PIPE, text=True, start_new_session=True, preexec_fn=nohup)
    try:
        int(d.stdout.readline())
        d.send_signal(signal.SIGHUP)
        with pytest.raises(subprocess.TimeoutExpired):
            d.wait(timeout=1.5)
        d.send_signal(signal.SIGTERM)
        assert d.wait(timeout=20) == 143 and gone(f"{tag}-child"), live(tag)
    finally:
        for pid in live(f"{tag}-child") + ([d.pid] if d.poll() is None else []):
            os.kill(pid, signal.SIGKILL)
