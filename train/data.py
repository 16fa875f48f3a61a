"""webdataset pipeline over the shard tars: deterministic, resumable, corrupt-tolerant.

The training data are ``S = world_size * max(workers, 1)`` infinite *streams*. Stream ``s``
reads, epoch after epoch, the shards in an order shuffled by ``(seed, epoch)``: shards
``perm[s::S]`` when there are at least ``S`` shards, otherwise every shard keeping the raw
samples whose running index is ``s`` modulo ``S``. Samples pass a shuffle buffer seeded by
``(seed, epoch, s)``, are filtered by scan id (held-out scans for validation) from their JSON,
decoded (OpenEXR), augmented with a generator seeded by ``(seed, epoch, s, position)`` and
batched inside the stream. A stream's state is ``(epoch, position)``: the number of buffer
outputs it has consumed in that epoch; resuming replays the epoch's raw stream up to there
without decoding. A corrupt sample (unreadable tar member, bad EXR, missing map, non-finite
values) is skipped with a warning and counted in the batch's ``skipped`` field.
"""
from __future__ import annotations

import json
import logging
import math
import tarfile
from dataclasses import dataclass
from typing import Any, Iterator, Optional

import numpy as np
import torch
from torch.utils.data import IterableDataset, get_worker_info
from webdataset.tariterators import tarfile_samples

from foot.io.shards import decode_wds_sample
from train.augment import make_example
from train.config import AugConfig

log = logging.getLogger(__name__)

REQUIRED_MAPS = ("rgb", "mask", "toc", "normal")


def side_of(label: dict) -> str | None:
    """The footedness of a sample label ("left" | "right"; synth's ``foot.side``), or None."""
    foot = label.get("foot")
    side = foot.get("side") if isinstance(foot, dict) else label.get("side")
    return side if side in ("left", "right") else None


def scan_of(label: dict) -> str:
    """The scan id of a sample label: synth's ``foot.scan``, else ``scan_id`` or ``scan``."""
    foot = label.get("foot")
    if isinstance(foot, dict) and foot.get("scan") is not None:
        return str(foot["scan"])
    for key in ("scan_id", "scan"):
        v = label.get(key)
        if isinstance(v, dict):
            v = v.get("id", v.get("name"))
        if v is not None:
            return str(v)
    raise ValueError("label has no scan id (foot.scan / scan_id / scan)")


def check_maps(key: str, maps: dict[str, np.ndarray]) -> None:
    """Raise ValueError naming ``key`` if a decoded sample lacks a map or has bad values."""
    missing = [k for k in REQUIRED_MAPS if k not in maps]
    if missing:
        raise ValueError(f"sample {key!r}: missing maps {missing}")
    hw = maps["rgb"].shape[:2]
    for k in REQUIRED_MAPS:
        if maps[k].shape[:2] != hw:
            raise ValueError(f"sample {key!r}: map {k} is {maps[k].shape[:2]}, rgb is {hw}")
        if not np.all(np.isfinite(maps[k])):
            raise ValueError(f"sample {key!r}: non-finite values in {k}")


@dataclass(frozen=True)
class StreamSpec:
    """What a stream reads and how. scans/exclude: keep only (or drop) these scan ids."""
    urls: tuple[str, ...]
    out_hw: tuple[int, int]
    aug: AugConfig
    batch_size: int
    seed: int
    fg_threshold: float = 0.5
    shuffle_buffer: int = 32
    scans: Optional[frozenset] = None
    exclude: bool = False
    augment: bool = True


class _Counter:
    """Exception handler for webdataset that logs, counts and continues."""

    def __init__(self) -> None:
        self.n = 0

    def __call__(self, exn: Exception) -> bool:
        self.n += 1
        log.warning("skipping corrupt shard data: %s", exn)
        return True


def _epoch_raw(spec: StreamSpec, stream: int, n_streams: int, epoch: int,
               handler: _Counter) -> Iterator[dict]:
    """Raw samples (undecoded dicts) of one stream in one epoch, after the shuffle buffer."""
    perm = np.random.default_rng([spec.seed, epoch]).permutation(len(spec.urls))
    if len(spec.urls) >= n_streams:
        urls, modulo = [spec.urls[i] for i in perm[stream::n_streams]], False
    else:
        urls, modulo = [spec.urls[i] for i in perm], True
    raw = tarfile_samples(({"url": u} for u in urls), handler=handler)
    if modulo:
        raw = (s for i, s in enumerate(raw) if i % n_streams == stream)
    rng = np.random.default_rng([spec.seed, epoch, stream, 1])
    buf: list[dict] = []
    for s in raw:
        buf.append(s)
        if len(buf) >= spec.shuffle_buffer:
            yield buf.pop(int(rng.integers(len(buf))))
    while buf:
        yield buf.pop(int(rng.integers(len(buf))))


def _decode(spec: StreamSpec, s: dict, rng: Optional[np.random.Generator]) -> Optional[dict]:
    """Raw sample -> example dict, None when filtered out by scan; raises if corrupt."""
    try:
        label = json.loads(s["json"])
        scan = scan_of(label)
    except Exception as e:
        raise ValueError(f"sample {s.get('__key__')!r} in {s.get('__url__')}: bad label: {e}") from e
    if spec.scans is not None and ((scan in spec.scans) == spec.exclude):
        return None
    key, maps, _ = decode_wds_sample(s)
    check_maps(key, maps)
    ex = make_example(maps, spec.out_hw, spec.aug, rng, spec.fg_threshold, side_of(label))
    ex["key"] = key
    return ex


def collate(examples: list[dict]) -> dict[str, Any]:
    """Stack example tensors (B, ...) that every example has and keep keys as a list."""
    common = [k for k in examples[0] if k != "key" and all(k in e for e in examples)]
    out: dict[str, Any] = {k: torch.stack([e[k] for e in examples]) for k in common}
    out["key"] = [e["key"] for e in examples]
    return out


class TrainStream(IterableDataset):
    """Infinite batches for one rank. Each item: the collated batch plus ``stream`` (int),
    ``epoch``, ``pos`` (stream state after this batch) and ``skipped`` (corrupt samples met).

    state: ``{stream_id: (epoch, pos)}`` to resume from; rotation: worker ``i`` plays local
    stream ``(i + rotation) % W`` so that batch order continues across a restart.
    """

    def __init__(self, spec: StreamSpec, rank: int, world: int, workers: int,
                 state: Optional[dict[int, tuple[int, int]]] = None, rotation: int = 0):
        self.spec, self.rank, self.world, self.workers = spec, rank, world, max(workers, 1)
        self.state = dict(state or {})
        self.rotation = rotation

    def stream_id(self) -> int:
        info = get_worker_info()
        local = 0 if info is None else info.id
        return self.rank * self.workers + (local + self.rotation) % self.workers

    def __iter__(self) -> Iterator[dict]:
        sid = self.stream_id()
        n_streams = self.world * self.workers
        epoch, start = self.state.get(sid, (0, 0))
        handler = _Counter()
        batch: list[dict] = []
        skipped = 0
        warned: set = set()  # corrupt samples already reported (they recur every epoch)
        empty_epochs = 0
        while True:
            pos, produced = 0, False
            for s in _epoch_raw(self.spec, sid, n_streams, epoch, handler):
                pos += 1
                if pos <= start:
                    produced = True
                    continue
                rng = np.random.default_rng([self.spec.seed, epoch, sid, pos])
                try:
                    ex = _decode(self.spec, s, rng if self.spec.augment else None)
                except Exception as e:
                    skipped += 1
                    key = (s.get("__url__"), s.get("__key__"))
                    (log.debug if key in warned else log.warning)("skipping corrupt sample: %s", e)
                    warned.add(key)
                    continue
                if ex is None:
                    continue
                produced = True
                batch.append(ex)
                if len(batch) == self.spec.batch_size:
                    out = collate(batch)
                    out.update(stream=sid, epoch=epoch, pos=pos, skipped=skipped + handler.n)
                    batch, skipped, handler.n = [], 0, 0
                    yield out
            empty_epochs = 0 if produced else empty_epochs + 1
            if empty_epochs >= 50:
                raise RuntimeError(f"stream {sid}: no usable training sample in 50 epochs over "
                                   f"{len(self.spec.urls)} shards (all corrupt or held out?)")
            epoch, start = epoch + 1, 0


class ValStream(IterableDataset):
    """One finite, un-augmented pass; worker ``i`` of ``W`` takes raw samples ``i`` mod ``W``."""

    def __init__(self, spec: StreamSpec, max_samples: int):
        self.spec, self.max_samples = spec, max_samples

    def __iter__(self) -> Iterator[dict]:
        info = get_worker_info()
        wid, nw = (0, 1) if info is None else (info.id, info.num_workers)
        handler = _Counter()
        raw = tarfile_samples(({"url": u} for u in self.spec.urls), handler=handler)
        batch, n, skipped = [], 0, 0
        cap = math.ceil(self.max_samples / nw)
        for i, s in enumerate(raw):
            if i % nw != wid or n >= cap:
                continue
            try:
                ex = _decode(self.spec, s, None)
            except Exception as e:
                skipped += 1
                log.warning("skipping corrupt sample: %s", e)
                continue
            if ex is None:
                continue
            batch.append(ex)
            n += 1
            if len(batch) == self.spec.batch_size:
                yield {**collate(batch), "skipped": skipped + handler.n}
                batch, skipped, handler.n = [], 0, 0
        if batch:
            yield {**collate(batch), "skipped": skipped + handler.n}


def list_scans(urls: list[str]) -> dict[str, int]:
    """``{scan_id: sample count}`` over the shards, reading only the JSON members."""
    counts: dict[str, int] = {}
    for u in urls:
        try:
            with tarfile.open(u, "r") as tar:
                for info in tar:
                    if info.isfile() and info.name.endswith(".json"):
                        try:
                            scan = scan_of(json.loads(tar.extractfile(info).read()))
                        except Exception:
                            continue
                        counts[scan] = counts.get(scan, 0) + 1
        except (tarfile.TarError, OSError) as e:
            log.warning("cannot list %s: %s", u, e)
    return counts


def split_scans(counts: dict[str, int], val_scans: Optional[tuple[str, ...]]) -> frozenset:
    """The held-out scan ids: ``val_scans`` (empty: none, no validation), or by default the
    last one in sorted order (none when there is a single scan)."""
    if val_scans is not None:
        unknown = sorted(set(val_scans) - set(counts))
        if unknown:
            raise ValueError(f"val_scans {unknown} not in the data (scans: {sorted(counts)})")
        if set(val_scans) >= set(counts):
            raise ValueError(f"val_scans {sorted(val_scans)} leave no training scans")
        return frozenset(val_scans)
    if len(counts) < 2:
        log.warning("only scans %s in the data: none held out, no validation", sorted(counts))
        return frozenset()
    return frozenset([sorted(counts)[-1]])
