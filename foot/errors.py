"""One error line for every command: what went wrong, naming the file or key, and why.

Every CLI entry point runs its work inside :func:`cli_errors`; an ``OSError`` (missing file,
disk full, read-only folder, ...) or a ``ValueError`` (bad input) ends the command with
``error: ...`` on stderr and exit status 2 instead of a traceback; Ctrl-C
(``KeyboardInterrupt``) ends it with ``interrupted`` on stderr and exit status 130; any other
exception (a bug) with ``error: internal error: TYPE: message`` and exit status 1
(``FOOT_TRACEBACK=1`` or ``HYDRA_FULL_ERROR=1`` shows the traceback instead).
"""
from __future__ import annotations

import errno
import os
import sys
from contextlib import contextmanager
from typing import Iterator

#: plain words for the errno values a user meets when writing results
_REASONS = {
    errno.ENOSPC: "disk full (no space left on the device)",
    errno.EDQUOT: "disk quota exceeded",
    errno.EROFS: "read-only file system",
    errno.EACCES: "permission denied",
    errno.EPERM: "operation not permitted",
    errno.ENOENT: "no such file or folder",
    errno.ENOTDIR: "a path component is not a folder",
    errno.EISDIR: "is a folder, not a file",
}


def error_line(e: BaseException) -> str:
    """One line for ``e``: ``PATH: reason`` for OS errors, the message's first line otherwise."""
    if isinstance(e, OSError) and e.errno is not None:
        reason = _REASONS.get(e.errno, e.strerror or str(e))
        path = e.filename if e.filename is not None else ""
        return f"{path}: {reason}" if path else reason
    text = str(e).strip()
    if "No space left on device" in text or "file write failed" in text:
        return f"disk full while writing ({text.splitlines()[0][:160]})"
    return text.splitlines()[0] if text else type(e).__name__


@contextmanager
def cli_errors(*extra: type[BaseException], stream=None) -> Iterator[None]:
    """Turn OSError / ValueError (and the ``extra`` types) raised inside into ``error: LINE``
    on stderr and exit status 2, Ctrl-C into ``interrupted`` and exit status 130, and a
    closed output pipe into a quiet exit status 1."""
    try:
        yield
    except BrokenPipeError:  # the reader left (``--help | head``): nothing more to say to it
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        raise SystemExit(1) from None
    except (OSError, ValueError, *extra) as e:
        print(f"error: {error_line(e)}", file=stream or sys.stderr)
        raise SystemExit(2) from None
    except KeyboardInterrupt:
        print("interrupted", file=stream or sys.stderr)
        raise SystemExit(130) from None
    except Exception as e:  # noqa: BLE001  (what the command did not expect: still one line)
        if os.environ.get("FOOT_TRACEBACK") == "1" or os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        print(f"error: {internal_line(e)}", file=stream or sys.stderr)
        raise SystemExit(1) from None


def internal_line(e: BaseException) -> str:
    """One line for an exception a command did not expect: its type and message's first line."""
    text = str(e).strip().splitlines()
    return (f"internal error: {type(e).__name__}: {text[0] if text else ''} "
            "(FOOT_TRACEBACK=1 shows the traceback)")
