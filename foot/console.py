"""The process' C-level output: libraries that print from C (Cycles, COLMAP) are silenced here."""
from __future__ import annotations

import contextlib
import os
import sys


@contextlib.contextmanager
def silenced(enabled: bool = True):
    """Redirect the process' C-level stdout/stderr (fd 1, 2) to /dev/null inside the block."""
    if not enabled:
        yield
        return
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)
