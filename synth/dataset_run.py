"""The work of ``python -m synth.dataset`` (:mod:`synth.dataset`: its keys and ``--help``): the
shard jobs of a config, the dataset record that keeps a folder to one configuration, and the
render (in this process or a local pool, :mod:`synth.jobs`)."""
from __future__ import annotations

import hashlib
import json
import os
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from omegaconf import OmegaConf

from foot.config import from_dict, to_dict
from foot.io.atomic import check_writable, write_json_atomic
from synth.assets import load_scan, scan_folders, world_and_floor_files
from synth.assets import resolve_path as _path
from synth.blender import require_bpy  # no bpy at import: require_bpy imports it when called
from synth.command_config import DatasetConfig
from synth.config import SynthConfig
from synth.jobs import ShardJob, plan_shards, run_pool
from synth.spec import SPEC_VERSION

CONFIG_KEYS_THAT_MAY_CHANGE = ("workers", "shards", "device", "threads", "retries", "reset_every")


def dataset_config(cfg):
    """The :class:`synth.command_config.DatasetConfig` of a config mapping (an omegaconf node or a
    dict; ValueError naming a bad key)."""
    if OmegaConf.is_config(cfg):
        cfg = OmegaConf.to_container(cfg, resolve=True)
    return from_dict(DatasetConfig, cfg)


def synth_config(cfg) -> dict:
    """The ``SynthConfig`` dict of a hydra config (validated; raises on impossible ranges)."""
    dc = dataset_config(cfg)
    sc = SynthConfig(camera=dc.camera, appearance=dc.appearance, render=dc.render_settings())
    sc.validate()
    return {"camera": to_dict(sc.camera), "appearance": to_dict(sc.appearance), "render": to_dict(sc.render)}


def _as_list(x):
    if x is None:
        return None
    if isinstance(x, (int, str)):
        return [x]
    return list(x)


def gather_inputs(cfg) -> tuple[list[str], list[str], list[str]]:
    """Scan folders, HDRI files, texture files; every folder/file is validated here
    (FileNotFoundError / ValueError naming it)."""
    scans = scan_folders(_path(cfg.scans), _path(cfg.cache_dir), _as_list(cfg.scan_ids), _as_list(cfg.exclude))
    for f in scans:  # fail before rendering anything
        load_scan(f)
    hdris, textures = world_and_floor_files(cfg.hdri_dir, cfg.texture_dir)
    return scans, hdris, textures


def _check_dataset_record(out: Path, record: dict) -> None:
    path = out / "dataset.json"
    if path.is_file():
        old = json.loads(path.read_text())
        if old.get("fingerprint") != record["fingerprint"]:
            raise SystemExit(f"error: {out} already holds a dataset rendered with another configuration "
                             f"(see {path}); use a new out= folder or delete it")
        return
    write_json_atomic(path, record)


def versions() -> dict:
    """Versions recorded in every label (bpy is read from its package metadata, not imported)."""
    out = {"synth_spec": SPEC_VERSION}
    for pkg in ("bpy", "numpy", "OpenEXR"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = None
    return out


def build_jobs(cfg) -> tuple[list, int, dict]:
    """Shard jobs of a config, the sample count they cover and the dataset record
    (``{"fingerprint", "config"}``, what ``OUT/dataset.json`` keeps)."""
    sconf = synth_config(cfg)  # validates the whole config first
    if int(cfg.workers) > 1 and int(cfg.threads) == 0:  # share the cores, do not oversubscribe
        sconf["render"]["threads"] = max(1, (os.cpu_count() or 1) // int(cfg.workers))
    scans, hdris, textures = gather_inputs(cfg)
    plan = plan_shards(int(cfg.n), int(cfg.shard_size), _as_list(cfg.shards))
    ver = versions()
    fixed = {k: v for k, v in OmegaConf.to_container(cfg, resolve=True).items()
             if k not in CONFIG_KEYS_THAT_MAY_CHANGE and k != "out"}
    fixed["render"] = {k: v for k, v in sconf["render"].items() if k not in ("device", "threads")}
    fixed.update(scan_folders=scans, hdris=hdris, textures=textures, versions=ver)
    fp = hashlib.sha1(json.dumps(fixed, sort_keys=True, default=str).encode()).hexdigest()[:16]
    record = {"fingerprint": fp, "config": fixed}
    jobs = [ShardJob(out=_path(cfg.out), index=k, samples=s, seed=int(cfg.seed), config=sconf,
                     scans=tuple(scans), hdris=tuple(hdris), textures=tuple(textures), labels=cfg.labels,
                     retries=int(cfg.retries), reset_every=int(cfg.reset_every), versions=ver)
            for k, s in plan]
    return jobs, sum(len(s) for _, s in plan), record


def run(cfg, in_process: bool = False) -> dict:
    """Render the dataset of ``cfg`` (an omegaconf node) into ``OUT/shard-XXXXXX.tar`` (+ index)
    and ``OUT/dataset.json``; returns ``{"rendered", "skipped", "failed", "shards", "out"}``.

    ``in_process`` renders in this process whatever ``workers`` says (a launcher job is
    already its own process). SystemExit when ``OUT`` holds a dataset of another configuration.
    """
    if in_process or int(cfg.workers) <= 0:  # load Blender before any mesh library (Embree clash)
        require_bpy()
    out = Path(_path(cfg.out))
    check_writable(out)  # before the stand-in scans are made or anything renders
    jobs, total, record = build_jobs(cfg)
    _check_dataset_record(out, record)
    stats = run_pool(jobs, 0 if in_process else int(cfg.workers), total, desc=f"synth -> {out}")
    summary = {k: sum(s[k] for s in stats) for k in ("rendered", "skipped", "failed")}
    summary.update(shards=len(stats), out=str(out))
    return summary
