"""Resumable pipeline stages with stamps: skip what is done, redo what changed.

A :class:`Stage` names its settings (any JSON value), the stages it reads from and the
paths it writes. After a stage succeeds, ``STAMPS/NAME.json`` records

* ``key``: a hash of the stage's settings and of its inputs' keys;
* ``inputs``: the ``digest`` of each input stage's outputs as they were read;
* ``outputs``: every file the stage wrote (path relative to the root: size in bytes,
  modification time, SHA-256) and their ``digest`` (of the paths and contents);
  ``wall_s``, start and end times.

A stage is skipped when its stamp is ``done``, its key and inputs match and every listed
output is still there with the same content (size, then the SHA-256 when the modification
time differs). Otherwise its outputs are removed (unless the
stamp says an identical run was interrupted, which resumes) and it runs again; its new
outputs digest then invalidates every stage that reads it. Stamps are written atomically.
"""
from __future__ import annotations

import hashlib
import json
import shutil
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Optional
from foot.io.atomic import write_text_atomic

STAMP_VERSION = 1


@dataclass(frozen=True)
class Stage:
    """One step of a pipeline.

    Attributes:
        name: stamp name (``STAMPS/NAME.json``), unique in a pipeline.
        settings: JSON-serialisable values that determine the stage's result.
        run: ``run(log)`` does the work; ``log(str)`` prints a progress line.
        deps: names of earlier stages whose outputs this one reads.
        outputs: files or folders the stage writes (listed in the stamp; removed before a
            fresh run when ``clear``).
        required: files that must exist after a successful run.
        clear: whether the outputs may be deleted before a fresh run (False for shared caches).
        always: run every time (a cheap check, e.g. of a cache); its readers are redone
            only when its outputs' content changes.
    """

    name: str
    settings: object
    run: Callable[[Callable[[str], None]], None]
    deps: tuple = ()
    outputs: tuple = ()
    required: tuple = ()
    clear: bool = True
    always: bool = False


@dataclass
class StageResult:
    """What happened to one stage: ``status`` is 'skipped' or 'ran'; ``reason`` says why."""

    name: str
    status: str
    reason: str
    wall_s: float
    stamp: dict = field(default_factory=dict)


def digest(obj) -> str:
    """16 hex digits of the SHA-256 of ``obj``'s canonical JSON."""
    text = json.dumps(obj, sort_keys=True, default=str, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def stage_key(settings, dep_keys: dict) -> str:
    """Hash of a stage's settings and of its inputs' keys ``{dep name: key}``."""
    return digest({"settings": settings, "deps": dep_keys, "version": STAMP_VERSION})


def file_sha256(path: Path) -> str:
    """The SHA-256 hex digest of a file, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _file_record(path: Path) -> dict:
    st = path.stat()
    return {"size": st.st_size, "mtime_ns": st.st_mtime_ns, "sha256": file_sha256(path)}


def outputs_digest(outputs: dict) -> str:
    """Digest of a listing's paths and contents (not of its times)."""
    return digest({k: v["sha256"] for k, v in outputs.items()})


def list_outputs(paths, root: Path) -> dict:
    """``{path relative to root: {"size", "mtime_ns", "sha256"}}`` of every file under
    ``paths`` (files or folders). Hidden temporary files (names starting with '.') are left out.
    """
    root = Path(root).resolve()
    out = {}
    for p in paths:
        p = Path(p)
        if p.is_file():
            files = [p]
        elif p.is_dir():
            files = [q for q in p.rglob("*") if q.is_file()
                     and not any(part.startswith(".") for part in q.relative_to(p).parts)]
        else:
            files = []
        for f in files:
            out[_rel(f, root)] = _file_record(f)
    return dict(sorted(out.items()))


def _rel(path: Path, root: Path) -> str:
    path = Path(path).resolve()
    try:
        return str(path.relative_to(root))
    except ValueError:
        return str(path)


def read_stamp(path: Path) -> Optional[dict]:
    """The stamp at ``path``, or None when missing or unreadable (a broken stamp means 'redo')."""
    try:
        stamp = json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None
    return stamp if isinstance(stamp, dict) and stamp.get("version") == STAMP_VERSION else None


def write_stamp(path: Path, stamp: dict) -> None:
    """Write ``stamp`` as JSON atomically (temporary name, then rename)."""
    write_text_atomic(path, json.dumps(stamp, indent=1, sort_keys=True))


def freshness(stamp: Optional[dict], key: str, inputs: dict, root: Path) -> tuple[bool, str]:
    """(whether a stage with this stamp can be skipped, the reason in words): ``key`` and
    ``inputs`` as :func:`run_stage` computes them, outputs looked up under ``root``."""
    if stamp is None:
        return False, "not run yet"
    if stamp.get("key") != key:
        return False, "settings changed"
    if stamp.get("inputs") != inputs:
        changed = sorted(k for k in set(inputs) | set(stamp.get("inputs", {}))
                         if inputs.get(k) != stamp.get("inputs", {}).get(k))
        return False, f"inputs changed: {', '.join(changed)}"
    if stamp.get("status") != "done":
        return False, "interrupted: resuming"
    for rel, rec in stamp.get("outputs", {}).items():
        p = Path(rel) if Path(rel).is_absolute() else Path(root) / rel
        if not p.is_file():
            return False, f"output missing: {rel}"
        st = p.stat()
        if st.st_size != rec.get("size") or (st.st_mtime_ns != rec.get("mtime_ns")
                                             and file_sha256(p) != rec.get("sha256")):
            return False, f"output changed: {rel}"
    return True, "up to date"


def _clear(paths, root: Path) -> None:
    """Remove a stage's outputs; refuses any path outside ``root``."""
    root = Path(root).resolve()
    for p in paths:
        p = Path(p).resolve()
        if p == root or root not in p.parents:
            raise ValueError(f"refusing to delete {p}: not inside the pipeline folder {root}")
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


def run_stage(stage: Stage, root: Path, stamps: Path, dep_stamps: dict,
              log: Callable[[str], None] = print) -> StageResult:
    """Skip or run one stage; ``dep_stamps`` maps each dep name to its (done) stamp. Writes
    ``stamps/NAME.json`` (``running``, then ``done``). ValueError for a dep not in
    ``dep_stamps`` or (when clearing) an output outside ``root``; RuntimeError when a
    ``required`` file is missing after the run; the stage's own error propagates (its stamp
    stays ``running``)."""
    missing = [d for d in stage.deps if d not in dep_stamps]
    if missing:
        raise ValueError(f"stage {stage.name!r} depends on unknown or earlier-failed stages {missing}")
    key = stage_key(stage.settings, {d: dep_stamps[d]["key"] for d in stage.deps})
    inputs = {d: dep_stamps[d]["outputs_digest"] for d in stage.deps}
    path = Path(stamps) / f"{stage.name}.json"
    old = read_stamp(path)
    fresh, reason = freshness(old, key, inputs, root)
    if stage.always:
        fresh, reason = False, "checked on every run"
    if fresh:
        return StageResult(stage.name, "skipped", reason, 0.0, old)
    resume = old is not None and old.get("key") == key and old.get("inputs") == inputs \
        and old.get("status") == "running"
    log(f"running ({reason})")
    if stage.clear and not resume:
        _clear(stage.outputs, root)
    started = time.time()
    base = {"version": STAMP_VERSION, "name": stage.name, "key": key, "inputs": inputs,
            "settings": stage.settings, "started": started}
    write_stamp(path, {**base, "status": "running"})
    t0 = time.perf_counter()
    stage.run(log)
    wall = time.perf_counter() - t0
    absent = [str(p) for p in stage.required if not Path(p).is_file()]
    if absent:
        raise RuntimeError(f"stage {stage.name!r} finished but did not write {absent}")
    outputs = list_outputs(stage.outputs, root)
    stamp = {**base, "status": "done", "wall_s": round(wall, 3), "finished": time.time(),
             "outputs": outputs, "outputs_digest": outputs_digest(outputs)}
    write_stamp(path, stamp)
    return StageResult(stage.name, "ran", reason, wall, stamp)


def run_pipeline(stages: list[Stage], root: Path, stamps: Path,
                 log: Callable[[str], None] = print, record: Optional[dict] = None) -> list[StageResult]:
    """Run ``stages`` in order (deps must come earlier), each skipped when up to date.

    Prints one line per stage: ``[i/n] name: skipped (up to date)`` or ``... done in S s``.
    ``record``, when given, receives ``{name: "ran (reason)" | "skipped (reason)"}`` as each
    stage finishes (later stages may read it). A failing stage raises; the stages before it
    keep their stamps.
    """
    names = [s.name for s in stages]
    if len(set(names)) != len(names):
        raise ValueError(f"duplicate stage names in {names}")
    done: dict = {}
    results = []
    for i, stage in enumerate(stages, 1):
        tag = f"[{i}/{len(stages)}] {stage.name}"
        res = run_stage(stage, root, stamps, done, lambda m, t=tag: log(f"{t}: {m}"))
        if res.status == "skipped":
            log(f"{tag}: skipped ({res.reason})")
        else:
            log(f"{tag}: done in {res.wall_s:.1f} s")
        if record is not None:
            record[stage.name] = f"{res.status} ({res.reason})"
        done[stage.name] = res.stamp
        results.append(res)
    return results
