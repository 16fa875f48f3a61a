"""``make demo``: the whole pipeline on the built-in data, ending in ``demo/report.html``.

``python -m pipeline.demo [config=conf/demo.yaml] [key=value ...]`` runs, each stage as
the command a user would type (``sys.executable -m ...``), its output in ``OUT/logs/``:

1. assets       foot model and the 8 stand-in scans (cached in the cache folder)
2. dataset      ``python -m synth.dataset``: training shards from every scan but the held-out
                one (only with ``from_scratch=true``; else the shipped checkpoint predicts)
3. train        ``python -m train``: the TOC / normal / mask predictor (idem)
4. scene        ``python -m synth.scene``: an eval scene of the held-out scan
5. predict      ``python -m train.predict``: predictions on the eval images
6. reconstruct  ``python -m reconstruct``: every method from predictions and from oracle labels,
                scored against the true mesh (``OUT/recon/METHOD-INPUTS/``)
7. measure      ``python -m reconstruct.measure``: foot measurements of the truth and each mesh
8. report       ``OUT/report.html`` (self-contained) and ``OUT/screenshot.png`` (headless Chromium)

A stage whose stamp (``OUT/stamps/STAGE.json``) matches its settings and inputs and whose
outputs are intact is skipped, so a second run is quick; changing a setting redoes that
stage and the stages that read its outputs (:mod:`pipeline.stages`).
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

from pipeline.demo_config import OWNED, DemoConfig, DemoLayout, check_moved, config_dict, demo_yaml
from pipeline.runcmd import CommandError, run_command, stage_env
from pipeline.stages import Stage, StageResult, run_pipeline
from foot.config import cli_args, from_cli, to_dict
from foot.errors import cli_errors
from foot.io.atomic import replace_folder, write_json_atomic

DEFAULT_CONFIG = Path(__file__).resolve().parents[1] / "conf" / "demo.yaml"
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
    from foot.model.numpy_model import default_cache_dir  # noqa: PLC0415  (torch: +2 s on --help)

    return Path(cfg.cache_dir) if cfg.cache_dir else default_cache_dir()


def prepare_assets(cache: str, out: str) -> None:
    """Load the foot model and build (or load) the 8 stand-in scans in ``cache``; write ``out``
    (JSON: the model digest and the scan folders), atomically."""
    from foot.model.numpy_model import default_model  # noqa: PLC0415  (torch: +2 s on --help; runs in its own step)
    from foot.standins.scans import ensure_scans  # noqa: PLC0415  (torch: +2 s on --help; runs in its own step)

    model = default_model()
    folders = [str(getattr(f, "folder", f)) for f in ensure_scans(cache, model)]
    write_json_atomic(out, {"model_digest": model.digest, "scans": folders})
    print(f"model {model.digest}: {len(folders)} scans in {Path(folders[0]).parent}")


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
    code = f"from pipeline.demo import prepare_assets; prepare_assets({str(cache)!r}, {str(r.layout.assets)!r})"

    def run(log):
        run_command([r.python, "-c", code], r.layout.logs / "assets.log", log, r.cfg.progress_s, r.env)
    return run


def _module(r: Runner, stage: str, module: str, args: list[str]):
    def run(log):
        r.module(stage, module, *args, log=log)
    return run


def shipped_digest() -> str:
    """sha1 of the shipped checkpoint (predictions are redone when it changes)."""
    from foot.resources import SHIPPED_PREDICTOR as path  # noqa: PLC0415  (numpy, via foot.board: +0.07 s on --help)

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
        from pipeline.report import build_report, chromium, screenshot  # noqa: PLC0415  (trimesh, scipy: +0.7 s on --help)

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


USAGE = f"""usage: python -m pipeline.demo [config=PATH] [key=value ...]

Run the whole pipeline on the built-in data (see `make demo`), skipping every stage whose
outputs are present and up to date, and write OUT/report.html. Settings come from
config=PATH (default {DEFAULT_CONFIG}; the keys are DemoConfig's in pipeline/demo_config.py) and key=value overrides,
e.g.  out=/tmp/demo data.n=16 train.steps=50 scene.views=5 scene.width=240 scene.height=320
The groups data, train, scene, predict and recon are the stages' own configs (any key of a
stage's command is GROUP.KEY); each stage's paths, held-out scan, threads and cache folder
are the demo's (out=, held_out=, threads=, cache_dir=; setting them in a group is refused).
Stage outputs: OUT/data/shards, OUT/train, OUT/scene, OUT/recon, OUT/measure, OUT/logs,
OUT/stamps; the report embeds everything and opens offline.
"""


def main(argv=None) -> int:
    """The demo command: ``config=PATH`` picks the YAML file, every other argument is a
    ``key=value`` of DemoConfig read over it by :func:`foot.config.from_cli` (see USAGE)."""
    argv = list(sys.argv[1:] if argv is None else argv)
    path = next((a.split("=", 1)[1] for a in argv if a.startswith("config=")), None)
    overrides = [a for a in argv if not a.startswith("config=")]
    with cli_errors(RuntimeError):
        check_moved(overrides)
        yaml_path = Path(path) if path else (DEFAULT_CONFIG if DEFAULT_CONFIG.is_file() else None)
        run_demo(from_cli(DemoConfig, overrides, USAGE, base=demo_yaml(yaml_path)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
