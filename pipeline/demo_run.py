"""The work of ``python -m pipeline.demo`` (:mod:`pipeline.demo`: its settings and ``--help``):
the demo's stages, each the command a user would type, their stamps' settings, and the run.
"""
from __future__ import annotations

import hashlib
import json
import shutil
import sys
import time
from dataclasses import replace
from pathlib import Path

import yaml

from foot.config import cli_args, to_dict
from foot.io.atomic import replace_folder, write_json_atomic
from foot.resources import SHIPPED_PREDICTOR, default_cache_dir
from pipeline.demo_config import OWNED, DemoConfig, DemoLayout, config_dict
from pipeline.report import build_report, chromium, screenshot
from pipeline.runcmd import CommandError, run_command, stage_env
from pipeline.stages import Stage, StageResult, run_pipeline

NOT_HASHED = ("workers", "device", "threads")  # change speed, not results
#: the keys each stage's command is always given, in this order; every other key of the
#: stage's config goes on its command line when it differs from the command's default
STAGE_KEYS = {
    "dataset": ("out", "n", "shard_size", "width", "height", "spp", "seed", "exclude", "workers", "threads"),
    "train": ("data", "out", "steps", "width", "height", "batch_size", "seed", "workers", "device", "val_scans"),
    "scene": ("out", "views", "width", "height", "spp", "scan", "seed", "threads"),
    "predict": ("scene", "device", "turns"),
    "reconstruct": ("scene", "method", "inputs"),
}
#: each stage's group of DemoConfig
GROUPS = {"dataset": "data", "train": "train", "scene": "scene", "predict": "predict", "reconstruct": "recon"}


def stage_configs(cfg: DemoConfig, layout: DemoLayout) -> dict:
    """Each stage command's config: the demo's group of it, with the keys the demo sets
    itself (its layout's paths, the held-out scan, threads, cache folder)."""
    cache = {"cache_dir": str(cache_dir(cfg))} if cfg.cache_dir else {}
    ckpt = str(layout.train / "last.ckpt") if cfg.from_scratch else None  # else the shipped one
    return {
        "dataset": replace(cfg.data, out=str(layout.shards), exclude=(cfg.held_out,), threads=cfg.threads, **cache),
        "train": replace(cfg.train, data=str(layout.shards), out=str(layout.train)),
        "scene": replace(cfg.scene, out=str(layout.scene), scan=cfg.held_out, threads=cfg.threads, **cache),
        "predict": replace(cfg.predict, ckpt=ckpt, scene=str(layout.scene)),
        "reconstruct": replace(cfg.recon, scene=str(layout.scene)),
    }


def stage_args(stage: str, config) -> list[str]:
    """The ``key=value`` arguments of a stage's command (:func:`foot.config.cli_args`)."""
    keys = STAGE_KEYS[stage]
    if stage == "predict" and config.ckpt is not None:
        keys = ("ckpt", *keys)
    return cli_args(config, keys)


def _settings(stage: str, args: list[str]) -> dict:
    """What of a stage's arguments its stamp hashes, each value as the command reads it: every
    key but those the demo sets itself (paths of its layout, the held-out scan, the cache:
    :data:`pipeline.demo_config.OWNED`, hashed apart) and those that change only speed
    (:data:`NOT_HASHED`)."""
    pairs = (a.split("=", 1) for a in args)
    return {k: yaml.safe_load(v) for k, v in pairs
            if k not in OWNED[GROUPS[stage]] and k.split(".")[-1] not in NOT_HASHED}


def cache_dir(cfg: DemoConfig) -> Path:
    """The folder of built assets (stand-in scans, model caches): ``cfg.cache_dir`` or the default."""
    return Path(cfg.cache_dir) if cfg.cache_dir else default_cache_dir()


class Runner:
    """Runs the demo's commands with a fixed interpreter, environment and log folder."""

    def __init__(self, cfg: DemoConfig, layout: DemoLayout, python: str = sys.executable):
        self.cfg, self.layout, self.python = cfg, layout, python
        self.env = stage_env(cfg.threads)

    def module(self, stage: str, module: str, *args: str, log=print) -> float:
        """``python -m MODULE ARGS`` with the stage's log file ``logs/STAGE.log``; the wall
        seconds (:func:`pipeline.runcmd.run_command`: CommandError when it fails)."""
        return run_command([self.python, "-m", module, *args], self.layout.logs / f"{stage}.log", log,
                           self.cfg.progress_s, self.env)


def _assets(r: Runner, cache: Path):
    """``python -m foot scans cache=CACHE out=assets.json``: the foot model and the 8 stand-in
    scans, built or loaded, and the JSON of the model digest and the scan folders."""
    def run(log):
        r.module("assets", "foot", "scans", f"cache={cache}", f"out={r.layout.assets}", log=log)
    return run


def _module(r: Runner, stage: str, module: str, args: list[str]):
    def run(log):
        r.module(stage, module, *args, log=log)
    return run


def shipped_digest() -> str:
    """sha1 of the shipped checkpoint (predictions are redone when it changes)."""
    path = SHIPPED_PREDICTOR
    return hashlib.sha1(path.read_bytes()).hexdigest()[:16] if path.is_file() else "missing"


def _reconstruct(r: Runner, config):
    """Each input in turn; ``scene/recon/METHOD`` moves to ``recon/METHOD-INPUTS``. A failing
    input (e.g. predictions too poor to match) is recorded in ``recon/errors.json``."""
    def run(log):
        scene_recon, errors = r.layout.scene / "recon", {}
        r.layout.recon.mkdir(parents=True, exist_ok=True)
        for inputs in r.cfg.inputs:
            shutil.rmtree(scene_recon, ignore_errors=True)
            try:
                r.module("reconstruct", "reconstruct", *stage_args("reconstruct", replace(config, inputs=inputs)),
                         log=log)
            except CommandError as e:
                log(f"warning: reconstruction from {inputs} failed ({e.last}); see {r.layout.logs / 'reconstruct.log'}")
                errors[inputs] = e.last
                continue
            for d in sorted(p for p in scene_recon.iterdir() if p.is_dir() and not p.name.startswith(".")):
                replace_folder(d, r.layout.recon / f"{d.name}-{inputs}")  # replaces an old result
        shutil.rmtree(scene_recon, ignore_errors=True)
        (r.layout.recon / "errors.json").unlink(missing_ok=True)
        if errors:
            (r.layout.recon / "errors.json").write_text(json.dumps(errors, indent=1))
        if len(errors) == len(r.cfg.inputs):
            raise RuntimeError(f"every reconstruction failed: {errors}")
    return run


def _measure(r: Runner):
    """The true mesh and every reconstruction; a mesh that cannot be measured is logged."""
    def run(log):
        meshes = [("truth", r.layout.scene / "mesh.obj")]
        meshes += [(d.name, d / "mesh.ply") for d in sorted(r.layout.recon.glob("*-*")) if (d / "mesh.ply").is_file()]
        for name, mesh in meshes:
            try:
                r.module("measure", "reconstruct.measure", f"mesh={mesh}", f"out={r.layout.measure / name}", log=log)
            except CommandError as e:
                log(f"warning: could not measure {mesh} ({e.last}); see {r.layout.logs / 'measure.log'}")
    return run


def _report(r: Runner, ran: dict):
    def run(log):
        path = build_report(r.layout, r.cfg.report, ran)
        log(f"wrote {path}")
        if r.cfg.report.screenshot and chromium():
            log(f"wrote {screenshot(path, r.layout.screenshot, r.cfg.report.window)}")
        elif r.cfg.report.screenshot:
            log("warning: chromium not installed: no screenshot (`make browser` installs it)")
    return run


def demo_stages(cfg: DemoConfig, layout: DemoLayout, ran: dict, python: str = sys.executable) -> list[Stage]:
    """The demo's stages in order (see the module doc); ``ran`` is filled in as they run."""
    r, cache = Runner(cfg, layout, python), cache_dir(cfg)
    configs = stage_configs(cfg, layout)
    args = {name: stage_args(name, c) for name, c in configs.items()}
    held = {"held_out": cfg.held_out}
    scratch = cfg.from_scratch
    training = [
        Stage("dataset", _settings("dataset", args["dataset"]) | held, _module(r, "dataset", "synth.dataset",
              args["dataset"]), ("assets",), (layout.shards,), (layout.shards / "dataset.json",)),
        Stage("train", _settings("train", args["train"]), _module(r, "train", "train", args["train"]), ("dataset",),
              (layout.train,), (layout.train / "last.ckpt",)),
    ] if scratch else []
    predictor = {"trained": True} if scratch else {"shipped": shipped_digest()}
    recon = _settings("reconstruct", stage_args("reconstruct", configs["reconstruct"]))
    recon["inputs"] = list(cfg.inputs)
    return [
        Stage("assets", {"cache": str(cache.resolve())}, _assets(r, cache), outputs=(layout.assets,),
              required=(layout.assets,), always=True),
        *training,
        Stage("scene", _settings("scene", args["scene"]) | held, _module(r, "scene", "synth.scene", args["scene"]),
              ("assets",), (layout.scene,), (layout.scene / "cameras.json", layout.scene / "mesh.obj")),
        Stage("predict", predictor | _settings("predict", args["predict"]),
              _module(r, "predict", "train.predict", args["predict"]),
              ("train", "scene") if scratch else ("scene",), (layout.scene / "pred",)),
        Stage("reconstruct", recon, _reconstruct(r, configs["reconstruct"]), ("scene", "predict"), (layout.recon,)),
        Stage("measure", {}, _measure(r), ("scene", "reconstruct"), (layout.measure,)),
        Stage("report", _report_settings(cfg), _report(r, ran),
              (("dataset", "train") if scratch else ()) + ("scene", "predict", "reconstruct", "measure"),
              (layout.report, layout.screenshot), (layout.report,)),
    ]


def _report_settings(cfg: DemoConfig) -> dict:
    return {k: v for k, v in to_dict(cfg.report).items() if k not in NOT_HASHED}


def write_config(cfg: DemoConfig, layout: DemoLayout) -> None:
    """The resolved demo config as ``demo/config.json`` (atomically)."""
    write_json_atomic(layout.config, config_dict(cfg))


def run_demo(cfg: DemoConfig, log=print) -> list[StageResult]:
    """Run (or skip) every stage into ``cfg.out`` (:class:`pipeline.demo_config.DemoLayout`,
    ``config.json`` first); returns what happened to each. A failing stage raises."""
    layout = DemoLayout(Path(cfg.out))
    write_config(cfg, layout)
    ran: dict = {}
    t0 = time.perf_counter()
    results = run_pipeline(demo_stages(cfg, layout, ran), layout.root, layout.stamps, log, ran)
    log(f"demo finished in {time.perf_counter() - t0:.0f} s: open {layout.report}")
    return results
