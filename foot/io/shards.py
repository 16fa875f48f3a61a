"""webdataset-compatible tar shards of rendered samples (synth -> train).

A shard ``shard-000042.tar`` holds, for every sample ``KEY``, two consecutive members
``KEY.exr`` (one multi-channel EXR, see :mod:`foot.io.exr`) and ``KEY.json`` (the sample's
label: seed, scan, pose, camera, render settings...). Next to it, the index
``shard-000042.json`` is ``{"index": 42, "keys": [...], "count": n, "failed": [{"key",
"reason"}, ...]}``. Both files are written atomically (hidden temporary name, then
``os.replace``), the tar first and the index last, so a shard counts as complete only when
its index exists and agrees with the tar: an interrupted run resumes by listing
:func:`complete_shards` and re-rendering the rest.

Keys must be non-empty and contain no ``.`` or ``/`` (webdataset splits member names at the
first dot of the base name).
"""
from __future__ import annotations

import io
import json
import re
import sys
import tarfile
from pathlib import Path
from dataclasses import dataclass
from typing import Iterator, Optional

import numpy as np

from foot.config import from_cli
from foot.errors import cli_errors
from foot.io.exr import read_maps
from foot.io.atomic import atomic_path, read_json

_SHARD_RE = re.compile(r"^shard-(\d{6,})\.tar$")


def shard_name(index: int) -> str:
    """``7 -> "shard-000007.tar"``."""
    if int(index) != index or index < 0:
        raise ValueError(f"shard index must be a non-negative integer, got {index!r}")
    return f"shard-{int(index):06d}.tar"


def index_name(index: int) -> str:
    """``7 -> "shard-000007.json"`` (the shard's index file)."""
    return shard_name(index)[:-4] + ".json"


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def dumps_label(label: dict) -> bytes:
    """A label dict -> UTF-8 JSON bytes (numpy arrays and scalars become lists/numbers)."""
    return json.dumps(label, default=_json_default, sort_keys=True).encode("utf-8")


def _check_samples(samples: list[dict]) -> None:
    seen = set()
    for i, s in enumerate(samples):
        key = s.get("__key__") if isinstance(s, dict) else None
        if not isinstance(key, str) or not key or "." in key or "/" in key:
            raise ValueError(f"sample {i}: bad __key__ {key!r} (non-empty, no '.' or '/')")
        if key in seen:
            raise ValueError(f"sample {i}: duplicate key {key!r}")
        seen.add(key)
        if not isinstance(s.get("exr"), (bytes, bytearray)):
            raise ValueError(f"sample {key!r}: 'exr' must be bytes")
        if not isinstance(s.get("json"), dict):
            raise ValueError(f"sample {key!r}: 'json' must be a dict")


def _add_member(tar: tarfile.TarFile, name: str, data: bytes) -> None:
    info = tarfile.TarInfo(name)
    info.size = len(data)
    info.mtime = 0  # reproducible bytes: no clock in the content
    info.mode = 0o644
    tar.addfile(info, io.BytesIO(data))


def _atomic_write(path: Path, write) -> None:
    """Call ``write(tmp_path)`` then rename to ``path``; the temp file is removed on error."""
    with atomic_path(path) as tmp:
        write(tmp)


def write_shard(out_dir, index: int, samples: list[dict], failed: list[dict] | None = None) -> Path:
    """Write shard ``index`` into ``out_dir`` atomically and return the tar's path.

    Args:
        out_dir: folder (created when missing).
        index: shard number (>= 0).
        samples: ``[{"__key__": str, "exr": bytes, "json": dict}, ...]`` in order.
        failed: ``[{"key": str, "reason": str}, ...]`` samples that could not be rendered;
            recorded in the index only.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    _check_samples(samples)
    failed = [{"key": str(f["key"]), "reason": str(f["reason"])} for f in (failed or [])]
    tar_path, idx_path = out_dir / shard_name(index), out_dir / index_name(index)
    if idx_path.exists():  # an old index must never vouch for a new tar
        idx_path.unlink()

    def write_tar(tmp: Path) -> None:
        with tarfile.open(tmp, "w", format=tarfile.USTAR_FORMAT) as tar:
            for s in samples:
                _add_member(tar, s["__key__"] + ".exr", bytes(s["exr"]))
                _add_member(tar, s["__key__"] + ".json", dumps_label(s["json"]))

    keys = [s["__key__"] for s in samples]
    index_doc = {"index": int(index), "keys": keys, "count": len(keys), "failed": failed}
    _atomic_write(tar_path, write_tar)
    _atomic_write(idx_path, lambda tmp: tmp.write_text(json.dumps(index_doc, indent=1)))
    return tar_path


def read_index(path) -> dict:
    """The index of a shard, given the tar's or the index's path."""
    p = Path(path)
    p = p.with_suffix(".json") if p.suffix == ".tar" else p
    return read_json(p, "shard index")


def _tar_keys(path: Path) -> list[str]:
    keys: list[str] = []
    with tarfile.open(path, "r") as tar:
        for name in tar.getnames():
            key = name.split(".", 1)[0]
            if not keys or keys[-1] != key:
                keys.append(key)
    return keys


def _is_complete(tar_path: Path, index: int, verify: bool) -> list[str] | None:
    try:
        doc = read_index(tar_path)
    except (FileNotFoundError, ValueError):
        return None
    keys = doc.get("keys")
    if doc.get("index") != index or not isinstance(keys, list) or doc.get("count") != len(keys):
        return None
    if verify:
        try:
            if _tar_keys(tar_path) != keys:
                return None
        except (tarfile.TarError, OSError):
            return None
    return keys


def complete_shards(out_dir, verify: bool = True) -> dict[int, list[str]]:
    """``{index: keys}`` of the shards in ``out_dir`` whose tar and index both exist and agree.

    Temporary files and tars without an index are ignored. ``verify`` also lists the tar's
    members and checks they match the index keys (reads member headers only).
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        return {}
    done: dict[int, list[str]] = {}
    for p in sorted(out_dir.iterdir()):
        m = _SHARD_RE.match(p.name)
        if m and p.is_file():
            keys = _is_complete(p, int(m.group(1)), verify)
            if keys is not None:
                done[int(m.group(1))] = keys
    return done


def shard_urls(out_dir, verify: bool = True) -> list[str]:
    """Sorted paths (str) of the complete shards in ``out_dir``, for ``webdataset.WebDataset``."""
    out_dir = Path(out_dir)
    return [str(out_dir / shard_name(i)) for i in sorted(complete_shards(out_dir, verify))]


def decode_sample(key: str, exr: bytes, label: bytes) -> tuple[str, dict, dict]:
    """Raw member bytes -> ``(key, maps, label)``; maps are float32 arrays (see foot.io.exr)."""
    try:
        maps = read_maps(exr)
    except ValueError as e:
        raise ValueError(f"sample {key!r}: {e}") from e
    return key, maps, json.loads(label)


def decode_wds_sample(sample: dict) -> tuple[str, dict, dict]:
    """A raw webdataset sample ``{"__key__", "exr": bytes, "json": bytes}`` -> (key, maps, label).

    Module level, so it pickles for DataLoader workers started with ``spawn``.
    """
    for k in ("exr", "json"):
        if k not in sample:
            raise ValueError(f"sample {sample.get('__key__')!r} from {sample.get('__url__')} lacks .{k}")
    return decode_sample(sample["__key__"], sample["exr"], sample["json"])


def iter_shard(path) -> Iterator[tuple[str, dict, dict]]:
    """Yield ``(key, maps, label)`` for every sample of one shard tar, in order.

    ``maps`` is :func:`foot.io.exr.read_maps`'s dict (``toc`` (H, W, 3) float32, ...);
    ``label`` the sample's JSON dict.
    """
    for key, members in iter_members(path):
        yield decode_sample(key, members["exr"], members["json"])


def iter_members(path) -> Iterator[tuple[str, dict[str, bytes]]]:
    """Yield ``(key, {extension: bytes})`` for every sample of one shard tar, in order,
    undecoded; ValueError naming the shard and sample when one lacks its .exr or .json."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"shard not found: {path}")
    current, members = None, {}
    with tarfile.open(path, "r") as tar:
        for info in tar:
            if not info.isfile():
                continue
            key, _, ext = info.name.partition(".")
            if current is not None and key != current:
                yield _checked(path, current, members)
                members = {}
            current = key
            members[ext] = tar.extractfile(info).read()
        if current is not None:
            yield _checked(path, current, members)


def _checked(path: Path, key: str, members: dict) -> tuple[str, dict]:
    missing = [e for e in ("exr", "json") if e not in members]
    if missing:
        raise ValueError(f"shard {path}: sample {key!r} lacks {missing}")
    return key, members


def shard_tars(out_dir) -> list[str]:
    """Names of the ``shard-NNNNNN.tar`` files in ``out_dir``, complete or not (sorted)."""
    out_dir = Path(out_dir)
    return sorted(p.name for p in out_dir.glob("shard-*.tar") if _SHARD_RE.match(p.name)) if out_dir.is_dir() else []


def summary(out_dir, verify: bool = True) -> dict:
    """``{"complete": n_shards, "samples": n, "failed": n, "incomplete": [tar names]}`` of a folder."""
    out_dir = Path(out_dir)
    done = complete_shards(out_dir, verify)
    tars = shard_tars(out_dir)
    failed = sum(len(read_index(out_dir / shard_name(i)).get("failed", [])) for i in done)
    return {"complete": len(done), "samples": sum(len(k) for k in done.values()), "failed": failed,
            "incomplete": [t for t in tars if int(_SHARD_RE.match(t).group(1)) not in done]}


@dataclass(frozen=True)
class SummaryArgs:
    """folder: a folder of shard-NNNNNN.tar + .json; verify: list each tar's members against its index."""
    folder: Optional[str] = None
    verify: bool = True

    def validate(self) -> None:
        if not self.folder:
            raise ValueError("folder=DIR is required (python -m foot.io.shards --help)")


def main(argv: list[str] | None = None) -> int:
    """CLI ``python -m foot.io.shards folder=DIR [verify=false]``: complete shards, samples, failed
    renders, incomplete tars (exit status 1 when some shard is incomplete)."""
    with cli_errors():
        args = from_cli(SummaryArgs, sys.argv[1:] if argv is None else argv, main.__doc__)
        s = summary(args.folder, verify=args.verify)
    print(f"{args.folder}: {s['complete']} complete shards, {s['samples']} samples, "
          f"{s['failed']} failed renders, {len(s['incomplete'])} incomplete")
    for name in s["incomplete"]:
        print(f"  incomplete: {name}")
    return 1 if s["incomplete"] else 0


if __name__ == "__main__":
    raise SystemExit(main())
