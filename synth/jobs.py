"""Resumable shard jobs and the local spawn pool.

A run of ``n`` samples is cut into shards of ``shard_size`` consecutive sample indices; each
shard is an independent job (:func:`run_shard`) that any process or cluster node can run:

1. skip it when :func:`foot.io.shards.complete_shards` lists it;
2. for each sample not yet staged in ``OUT/.partial/shard-XXXXXX/``: draw its spec from
   ``(seed, index)``, write ``KEY.spec.json``, render (retried ``retries`` times), then write
   ``KEY.exr`` and ``KEY.json`` atomically; a sample that keeps failing is recorded as
   ``KEY.failed.json`` (with the reason) and the shard goes on;
3. pack the staged samples into ``shard-XXXXXX.tar`` + index (:func:`foot.io.shards.write_shard`)
   and remove the staging folder.

A killed run resumes within a shard: staged samples are never rendered twice, and a shard
is listed complete only once its tar and index agree.
"""
from __future__ import annotations

import json
import multiprocessing as mp
import queue as queue_mod
import shutil
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from foot.children import die_with_parent, stop_on_signals
from foot.config import from_dict
from foot.io.exr import encode_maps
from foot.io.shards import complete_shards, dumps_label, write_shard
from foot.io.atomic import write_bytes_atomic
from synth.assets import load_scan
from synth.blender import require_bpy  # no bpy at import: require_bpy imports it when called
from synth.command_config import DatasetConfig
from synth.config import Appearance, CameraShell, RenderSettings, SynthConfig
from synth.render import Renderer
from synth.spec import sample_spec

LABEL_MAPS = ("rgb", "mask", "toc", "normal", "depth")
#: written too where the renderer labels them (raster labels): where the sheet is seen
EXTRA_MAPS = ("paper",)


@dataclass(frozen=True)
class ShardJob:
    """Everything one shard job needs (picklable; no ``bpy`` objects).

    Attributes:
        out: output folder of the dataset.
        index: shard index.
        samples: the sample indices of the shard.
        seed: run seed.
        config: ``synth.config.SynthConfig`` as a dict (``camera``, ``appearance``, ``render``).
        scans: scan folders; hdris / textures: files (empty = procedural sky / floors).
        labels, retries, reset_every: the dataset's keys (:class:`synth.command_config.DatasetConfig`,
            whose defaults these are).
        versions: version strings recorded in every label.
    """

    out: str
    index: int
    samples: tuple[int, ...]
    seed: int
    config: dict
    scans: tuple[str, ...]
    hdris: tuple[str, ...] = ()
    textures: tuple[str, ...] = ()
    labels: str = DatasetConfig.labels
    retries: int = DatasetConfig.retries
    reset_every: int = DatasetConfig.reset_every
    versions: dict = field(default_factory=dict)


def plan_shards(n: int, shard_size: int, only: list[int] | None = None) -> list[tuple[int, tuple[int, ...]]]:
    """``[(shard index, sample indices), ...]`` covering samples 0..n-1 (``only`` keeps some
    shards); ValueError for n or shard_size below 1 or a shard of ``only`` that does not exist."""
    if n < 1 or shard_size < 1:
        raise ValueError(f"need n >= 1 and shard_size >= 1, got n={n}, shard_size={shard_size}")
    plan = [(k, tuple(range(s, min(s + shard_size, n)))) for k, s in enumerate(range(0, n, shard_size))]
    if only is not None:
        bad = sorted(set(only) - {k for k, _ in plan})
        if bad:
            raise ValueError(f"shards {bad} do not exist for n={n}, shard_size={shard_size} "
                             f"(0..{len(plan) - 1})")
        plan = [p for p in plan if p[0] in set(only)]
    return plan


def sample_key(index: int) -> str:
    """The webdataset key of sample ``index``: 8 digits, zero-padded."""
    return f"{index:08d}"


def _atomic_bytes(path: Path, data: bytes) -> None:
    write_bytes_atomic(path, data)


def staging_dir(out, index: int) -> Path:
    """``OUT/.partial/shard-NNNNNN``: where shard ``index`` is rendered before it is packed."""
    return Path(out) / ".partial" / f"shard-{index:06d}"


def _staged(stage: Path, key: str) -> str | None:
    """"done" / "failed" / None for a sample in the staging folder."""
    if (stage / f"{key}.exr").is_file() and (stage / f"{key}.json").is_file():
        return "done"
    if (stage / f"{key}.failed.json").is_file():
        return "failed"
    return None


class LazyRenderer:
    """A :class:`synth.render.Renderer` made on the first render (so that a process whose
    shards are all complete never starts Blender), with a scan cache shared across shards."""

    def __init__(self, labels: str, reset_every: int):
        self.labels, self.reset_every = labels, reset_every
        self._renderer = None
        self._scans: dict = {}

    def scan(self, folder: str):
        """The :class:`synth.assets.ScanAsset` of ``folder``, loaded once."""
        if folder not in self._scans:
            self._scans[folder] = load_scan(folder)
        return self._scans[folder]

    def render(self, spec: dict):
        """:meth:`synth.render.Renderer.render` of a spec (Blender starts on the first call)."""
        if self._renderer is None:
            self._renderer = Renderer(labels=self.labels, reset_every=self.reset_every)
            self._renderer._scans = self._scans
        return self._renderer.render(spec)

    def close(self) -> None:
        """Close the renderer, if one was made (the next render makes a new one)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


def run_shard(job: ShardJob, progress=None, renderer=None) -> dict:
    """Render (or finish) one shard; returns ``{"index", "rendered", "skipped", "failed", "seconds"}``.

    ``progress`` is an optional queue that receives 1 per finished sample; ``renderer`` an
    object with ``render(spec) -> maps`` (and optionally ``scan(folder)``), shared across
    shards by :func:`run_shards`; by default a :class:`LazyRenderer` for this shard only.
    Writes ``OUT/shard-XXXXXX.tar`` and its index (see the module doc), staging in
    :func:`staging_dir`; a sample that keeps failing is counted, not raised.
    """
    t0 = time.perf_counter()
    stats = {"index": job.index, "rendered": 0, "skipped": 0, "failed": 0, "seconds": 0.0}
    if job.index in complete_shards(job.out):
        stats["skipped"] = len(job.samples)
        _tick(progress, len(job.samples))
        return stats
    stage = staging_dir(job.out, job.index)
    stage.mkdir(parents=True, exist_ok=True)
    own = renderer is None
    renderer = LazyRenderer(job.labels, job.reset_every) if own else renderer
    try:
        for idx in job.samples:
            key = sample_key(idx)
            if _staged(stage, key):
                stats["skipped"] += 1
            else:
                ok = _render_sample(job, idx, key, stage, renderer)
                stats["rendered" if ok else "failed"] += 1
            _tick(progress, 1)
    finally:
        if own:
            renderer.close()
    _pack(job, stage)
    stats["seconds"] = time.perf_counter() - t0
    return stats


def _tick(progress, k: int) -> None:
    if progress is not None:
        progress.put(k)


def _render_sample(job: ShardJob, idx: int, key: str, stage: Path, renderer) -> bool:
    cfg, scans, hdris, textures = _job_inputs(job, renderer)
    spec = sample_spec(cfg, scans, hdris, textures, job.seed, idx)
    _atomic_bytes(stage / f"{key}.spec.json", dumps_label(spec))
    error = None
    for _ in range(job.retries + 1):
        try:
            maps = renderer.render(spec)
            written = [k for k in LABEL_MAPS + EXTRA_MAPS if k in maps]
            exr = encode_maps({k: maps[k] for k in written})
            break
        except Exception as e:  # noqa: BLE001 - recorded with its reason, the run goes on
            error = f"{type(e).__name__}: {e}"
            last_tb = traceback.format_exc(limit=3)
    else:
        _atomic_bytes(stage / f"{key}.failed.json",
                      json.dumps({"key": key, "reason": error, "traceback": last_tb}).encode())
        return False
    label = {**spec, "versions": job.versions, "maps": written}
    _atomic_bytes(stage / f"{key}.exr", exr)
    _atomic_bytes(stage / f"{key}.json", dumps_label(label))
    return True


def _job_inputs(job: ShardJob, renderer):
    """Config and loaded scans of a job (scans cached on the renderer when it has a cache)."""
    c = job.config
    cfg = SynthConfig(camera=from_dict(CameraShell, c["camera"]),
                      appearance=from_dict(Appearance, c["appearance"]),
                      render=from_dict(RenderSettings, c["render"]))
    loader = getattr(renderer, "scan", load_scan)
    return cfg, [loader(f) for f in job.scans], list(job.hdris), list(job.textures)


def _pack(job: ShardJob, stage: Path) -> None:
    samples, failed = [], []
    for idx in job.samples:
        key = sample_key(idx)
        state = _staged(stage, key)
        if state == "done":
            samples.append({"__key__": key, "exr": (stage / f"{key}.exr").read_bytes(),
                            "json": json.loads((stage / f"{key}.json").read_text())})
        elif state == "failed":
            failed.append(json.loads((stage / f"{key}.failed.json").read_text()))
        else:
            raise RuntimeError(f"shard {job.index}: sample {key} neither rendered nor failed")
    write_shard(job.out, job.index, samples, failed)
    shutil.rmtree(stage, ignore_errors=True)
    try:
        stage.parent.rmdir()  # OUT/.partial, once no shard is in progress
    except OSError:
        pass


def run_shards(jobs: list[ShardJob], progress=None) -> list[dict]:
    """Run shard jobs one after the other with one Blender scene (and scan cache); the
    :func:`run_shard` stats of each, in order."""
    if not jobs:
        return []
    renderer = LazyRenderer(jobs[0].labels, jobs[0].reset_every)
    try:
        return [run_shard(job, progress, renderer) for job in jobs]
    finally:
        renderer.close()


def _worker(jobs: list[ShardJob]) -> list[dict]:
    require_bpy()  # first: bpy must load before pymeshlab in a process (Embree clash)
    return run_shards(jobs, _WorkerProgress.queue)


class _WorkerProgress:
    """The progress queue of a pool worker, handed over once when the worker starts (a queue
    can only reach a spawned process that way)."""

    queue = None


def _init_worker(q) -> None:
    """Pool initialiser: keep the progress queue, and die with the parent
    (:func:`foot.children.die_with_parent`), so a killed ``synth.dataset`` leaves no render
    process behind."""
    _WorkerProgress.queue = q
    die_with_parent()


def run_pool(jobs: list[ShardJob], workers: int, total: int, desc: str = "render") -> list[dict]:
    """Run shard jobs: in this process (``workers=0``) or in ``workers`` spawned processes
    (never forked: bpy must not be forked). A tqdm bar counts samples (rate and ETA).
    Returns the :func:`run_shard` stats of every job, sorted by shard index."""
    bar = tqdm(total=total, desc=desc, unit="sample", smoothing=0.1)
    try:
        if workers <= 0:
            q = _BarQueue(bar)
            return run_shards(jobs, q)
        workers = min(workers, len(jobs))
        groups = [jobs[w::workers] for w in range(workers)]  # one Blender per worker process
        ctx = mp.get_context("spawn")
        q = ctx.Queue()
        with stop_on_signals(), ctx.Pool(workers, initializer=_init_worker, initargs=(q,)) as pool:
            res = pool.map_async(_worker, groups, chunksize=1)
            while not res.ready():
                res.wait(0.5)
                _drain(q, bar)
            _drain(q, bar)
            return sorted((s for group in res.get() for s in group), key=lambda s: s["index"])
    finally:
        bar.close()


class _BarQueue:
    """In-process stand-in for the progress queue: ``put`` advances the bar at once."""

    def __init__(self, bar):
        self.bar = bar

    def put(self, k: int) -> None:
        self.bar.update(k)


def _drain(q, bar) -> None:
    while True:
        try:
            bar.update(q.get_nowait())
        except (queue_mod.Empty, EOFError):
            return
