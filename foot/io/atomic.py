"""Atomic file writes: write to a hidden temporary name in the same folder, then rename.

A reader never sees a half-written file, and a failed write leaves nothing behind.
"""
from __future__ import annotations

import ctypes
import errno
import json
import os
import shutil
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator


def temp_path(path: Path, suffix: str = "") -> Path:
    """A hidden temporary sibling of ``path`` (``suffix`` keeps a file type for writers that need one)."""
    return path.with_name(f".{path.name}.tmp{os.getpid()}{suffix}")


def write_bytes_atomic(path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (parent folders are created)."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)


def write_text_atomic(path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    return write_bytes_atomic(path, text.encode("utf-8"))


def read_json(path, what: str = "file"):
    """The JSON document at ``path``; a missing file is FileNotFoundError and bad JSON a
    ValueError, each one line naming ``what`` and the path."""
    path = Path(path)
    try:
        return json.loads(path.read_text())
    except FileNotFoundError:
        raise FileNotFoundError(f"{what} not found: {path}") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({what}): {e}") from e


def write_json_atomic(path, obj, indent: int = 1, default=None) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (``default`` as for :func:`json.dumps`)."""
    return write_text_atomic(path, json.dumps(obj, indent=indent, default=default))


@contextmanager
def atomic_path(path, suffix: str = "") -> Iterator[Path]:
    """Yield a hidden temporary sibling of ``path`` to write; on success it is renamed onto
    ``path``, on any error it is removed, so ``path`` is never half-written. Parent folders
    are created. ``suffix`` keeps a file type for writers that need one (``.npz``, ``.png``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temp_path(path, suffix)
    try:
        yield tmp
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def replace_folder(new, final) -> Path:
    """Put the finished folder ``new`` at ``final``. On Linux the two are exchanged in one
    atomic rename (``renameat2`` with ``RENAME_EXCHANGE``), so ``final`` is the old or the new
    folder at every moment, never missing; elsewhere the old ``final`` moves aside to a hidden
    name first. The old folder is removed after the swap."""
    new, final = Path(new), Path(final)
    if final.is_dir() and exchange_paths(new, final):
        shutil.rmtree(new, ignore_errors=True)  # ``new`` now names the old folder
        return final
    old = final.with_name(f".{final.name}.old{os.getpid()}")
    if old.exists():
        shutil.rmtree(old)
    if final.exists():
        os.replace(final, old)
    os.replace(new, final)
    shutil.rmtree(old, ignore_errors=True)
    return final


#: renameat2 flag that swaps two paths atomically (linux/fs.h)
RENAME_EXCHANGE = 2


def exchange_paths(a, b) -> bool:
    """Swap the paths ``a`` and ``b`` (both must exist) in one atomic step; False where the
    system cannot (not Linux, an old C library, a file system without the call)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = libc.renameat2
    except (OSError, AttributeError):
        return False
    at_fdcwd = -100
    rc = fn(at_fdcwd, os.fsencode(str(a)), at_fdcwd, os.fsencode(str(b)), RENAME_EXCHANGE)
    if rc == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.ENOTSUP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def check_writable(folder) -> None:
    """OSError naming ``folder`` when files cannot be written there, for commands to call before
    any work. Nothing is created: the nearest existing folder on the path is probed."""
    folder = Path(folder)
    near = folder
    while not near.exists() and near != near.parent:
        near = near.parent
    if not near.is_dir():
        raise NotADirectoryError(errno.ENOTDIR, "a path component is not a folder", str(near))
    probe = near / f".probe{os.getpid()}"
    try:
        probe.write_bytes(b"")
        probe.unlink()
    except OSError as e:
        raise OSError(e.errno, e.strerror, str(folder)) from None
