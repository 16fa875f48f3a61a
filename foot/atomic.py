"""Atomic file writes: write to a hidden temporary name in the same folder, then rename.

A reader never sees a half-written file, and a failed write leaves nothing behind.
"""
from __future__ import annotations

import os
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


def write_json_atomic(path, obj, indent: int = 1, default=None) -> Path:
    """Write ``obj`` as JSON to ``path`` atomically (``default`` as for :func:`json.dumps`)."""
    import json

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
    """Put the finished folder ``new`` at ``final``: the old ``final`` (if any) moves aside to
    a hidden name and is removed only after the rename, so ``final`` is always a whole folder."""
    import shutil

    new, final = Path(new), Path(final)
    old = final.with_name(f".{final.name}.old{os.getpid()}")
    if old.exists():
        shutil.rmtree(old)
    if final.exists():
        os.replace(final, old)
    os.replace(new, final)
    shutil.rmtree(old, ignore_errors=True)
    return final


def check_writable(folder) -> None:
    """OSError naming ``folder`` when files cannot be written there, for commands to call before
    any work. Nothing is created: the nearest existing folder on the path is probed."""
    import errno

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
