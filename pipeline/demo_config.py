"""Frozen settings of ``make demo`` (``conf/demo.yaml``, overridable as ``key=value``).

The stages' groups are the stages' own config dataclasses (``data``: synth.dataset's
DatasetConfig, ``train``: TrainConfig, ``scene``: synth.scene's SceneConfig, ``predict``:
PredictConfig, ``recon``: reconstruct's ReconCommandConfig), with the demo's sizes as their
defaults; the demo runs each stage as its command with the group's keys as ``key=value``
arguments (:func:`foot.config.cli_args`), and the arguments (less paths and the keys that
change only speed) are hashed into the stage's stamp, so changing a value redoes that stage
and what follows it. Sizes are pixels, lengths metres unless named ``*_mm``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from omegaconf import OmegaConf

from foot.config import from_cli, to_dict
from reconstruct.config import ReconCommandConfig
from synth.command_config import DatasetConfig, SceneConfig
from train.config import PredictConfig, TrainConfig


@dataclass(frozen=True)
class ReportSettings:
    """What ``demo/report.html`` shows."""

    train_samples: int = 4
    """Training samples shown (RGB, TOC, normal, mask)."""
    eval_views: int = 3
    """Eval views shown with predictions beside ground truth."""
    tile_px: int = 160
    """Width of one image tile (pixels)."""
    mesh_px: int = 260
    """Size of one mesh view (pixels)."""
    error_max_mm: float = 10.0
    """Top of the per-vertex error colour map (mm); larger errors saturate."""
    screenshot: bool = True
    """Save ``screenshot.png`` of the report with headless Chromium (when installed)."""
    window: tuple = (1280, 2400)
    """Chromium window (width, height) of the screenshot, pixels."""


#: keys of the stage groups that the demo sets itself (from ``out``, ``held_out``, ``threads``,
#: ``cache_dir``, ``from_scratch`` and ``inputs``): setting one is refused
OWNED = {"data": ("out", "exclude", "threads", "cache_dir"), "train": ("data", "out"),
         "scene": ("out", "scan", "threads", "cache_dir"), "predict": ("ckpt", "scene", "images", "video", "out"),
         "recon": ("scene", "inputs")}
#: demo keys that moved (old spelling -> new)
MOVED = {"train.from_scratch": "from_scratch", "train.turns": "predict.turns", "recon.inputs": "inputs"}


def _demo_data() -> DatasetConfig:
    return DatasetConfig(n=160, shard_size=20, width=240, height=320, spp=4)


def _demo_train() -> TrainConfig:
    return TrainConfig(workers=1, val_scans=())


def _demo_scene() -> SceneConfig:
    return SceneConfig(views=15)


def _demo_predict() -> PredictConfig:
    return PredictConfig(turns=1)


@dataclass(frozen=True)
class DemoConfig:
    """The whole demo (``python -m pipeline.demo [key=value ...]``)."""

    out: str = "demo"
    """Folder of everything the demo writes."""
    cache_dir: Optional[str] = None
    """Foot model and stand-in scans cache (None: $FOCUS_CACHE or ./cache)."""
    held_out: str = "scan_07"
    """Scan id left out of training and used for the eval scene."""
    threads: int = 2
    """OMP/torch threads of every stage (2 = this machine's cores)."""
    progress_s: float = 30.0
    """Seconds between progress lines of a running stage (0 = none)."""
    from_scratch: bool = False
    """False: predict with the shipped ``models/foot_predictor.ckpt`` (no dataset or training
    stage); True: render ``data.n`` samples and train on them first (``make demo-train``)."""
    data: DatasetConfig = field(default_factory=_demo_data)
    """The dataset stage (``python -m synth.dataset``, with ``from_scratch``), from every scan
    but ``held_out``: 160 samples of 240x320 at 4 spp in shards of 20, one render process
    (two single-thread processes are no faster than one on 2 cores). The demo sets its
    ``out``, ``exclude``, ``threads`` and ``cache_dir``."""
    train: TrainConfig = field(default_factory=_demo_train)
    """The train stage (``python -m train``, with ``from_scratch``): one DataLoader worker,
    no validation scans (the held-out eval scene is the test). The demo sets its ``data``
    and ``out``."""
    scene: SceneConfig = field(default_factory=_demo_scene)
    """The eval scene of the held-out scan (``python -m synth.scene``), 15 views. The demo
    sets its ``out``, ``scan``, ``threads`` and ``cache_dir``."""
    predict: PredictConfig = field(default_factory=_demo_predict)
    """Predictions on the eval views (``python -m train.predict``) with the shipped
    checkpoint or the trained one. ``turns`` 1: the demo's ring views stand upright, where
    keeping the surest of 4 turns (predict's default, for photos in any orientation)
    measured worse: FOCUS-SfM 3.48 against 3.24 mm, hybrid 3.35 against 3.22, FOCUS-O 3.58
    against 3.57 (shipped checkpoint, 2026-12-17). The demo sets its ``ckpt`` and ``scene``."""
    recon: ReconCommandConfig = field(default_factory=ReconCommandConfig)
    """The reconstructions (``python -m reconstruct``), one run per input of ``inputs``; the
    demo sets their ``scene`` and ``inputs``."""
    inputs: tuple[str, ...] = ("pred", "oracle")
    """The inputs reconstructed: the network's predictions and the ground-truth labels (an
    upper bound)."""
    report: ReportSettings = field(default_factory=ReportSettings)
    """What ``demo/report.html`` shows."""

    def validate(self) -> "DemoConfig":
        """Raise ValueError naming the first impossible value; returns self."""
        for group, keys in OWNED.items():
            cfg = getattr(self, group)
            for key in keys:
                if getattr(cfg, key) != getattr(type(cfg)(), key):
                    raise ValueError(f"{group}.{key} is set by the demo (from out=, held_out=, threads=, "
                                     f"cache_dir=, from_scratch= or inputs=): leave it out")
        checks = [
            (self.data.n >= 1, f"data.n must be >= 1, got {self.data.n}"),
            (self.data.shard_size >= 1, f"data.shard_size must be >= 1, got {self.data.shard_size}"),
            (self.train.steps >= 1, f"train.steps must be >= 1, got {self.train.steps}"),
            (self.scene.views >= 2, f"scene.views must be >= 2, got {self.scene.views}"),
            (self.recon.method in ("sfm", "o", "sfm+o", "all"),
             f"recon.method must be sfm, o, sfm+o or all, got {self.recon.method!r}"),
            (set(self.inputs) <= {"pred", "oracle"} and self.inputs,
             f"inputs must be among pred, oracle, got {list(self.inputs)}"),
            (self.report.error_max_mm > 0, "report.error_max_mm must be > 0"),
            (self.threads >= 1, f"threads must be >= 1, got {self.threads}"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ValueError(msg)
        return self


def check_moved(args) -> None:
    """ValueError naming a demo key of an argument that moved (``train.from_scratch=true``:
    now ``from_scratch=true``)."""
    for a in args:
        key = str(a).split("=", 1)[0]
        if key in MOVED:
            raise ValueError(f"{key} is now {MOVED[key]} (in {a!r})")


def load_config(yaml_path: Optional[Path], overrides: list[str]) -> DemoConfig:
    """``conf/demo.yaml`` (or defaults when None) merged with ``key=value`` overrides, as the
    demo command reads them (:func:`foot.config.from_cli` over :func:`demo_yaml`).

    Overrides use dotted keys (``train.steps=50``, ``inputs=[oracle]``); unknown keys
    and malformed overrides raise ValueError naming them.
    """
    check_moved(overrides)
    return from_cli(DemoConfig, overrides, "python -m pipeline.demo", base=demo_yaml(yaml_path))


def demo_yaml(yaml_path: Optional[Path]) -> Optional[dict]:
    """The values of a demo YAML file (None for no file); FileNotFoundError naming a missing one."""
    if yaml_path is None:
        return None
    if not Path(yaml_path).is_file():
        raise FileNotFoundError(f"demo config not found: {yaml_path}")
    return OmegaConf.to_container(OmegaConf.load(yaml_path), resolve=True) or None


def config_dict(cfg: DemoConfig) -> dict:
    """JSON-ready dict of a config (saved with the demo's results)."""
    return to_dict(cfg)


@dataclass(frozen=True)
class DemoLayout:
    """Where the demo keeps each stage's results, under ``root``."""

    root: Path

    def __post_init__(self):
        object.__setattr__(self, "root", Path(self.root))

    @property
    def assets(self) -> Path:
        """JSON naming the foot model digest and the stand-in scan folders used."""
        return self.root / "assets.json"

    @property
    def shards(self) -> Path:
        """``data/shards/``: the dataset stage's shards (``shard-XXXXXX.tar``, ``dataset.json``)."""
        return self.root / "data" / "shards"

    @property
    def train(self) -> Path:
        """``train/``: the train stage's output (``last.ckpt``)."""
        return self.root / "train"

    @property
    def scene(self) -> Path:
        """``scene/``: the eval scene (``rgb/``, ``cameras.json``, ``mesh.obj``, ``oracle/``, ``pred/``)."""
        return self.root / "scene"

    @property
    def recon(self) -> Path:
        """``recon/METHOD-INPUTS/`` (mesh.ply, metrics.json, timing.json, ...)."""
        return self.root / "recon"

    @property
    def measure(self) -> Path:
        """``measure/truth/`` and ``measure/METHOD-INPUTS/`` (measurements.json, landmarks.png)."""
        return self.root / "measure"

    @property
    def stamps(self) -> Path:
        """``stamps/``: one ``STAGE.json`` per stage (:mod:`pipeline.stages`)."""
        return self.root / "stamps"

    @property
    def logs(self) -> Path:
        """``logs/``: one ``STAGE.log`` per stage's commands."""
        return self.root / "logs"

    @property
    def report(self) -> Path:
        """``report.html``: the self-contained report (:mod:`pipeline.report`)."""
        return self.root / "report.html"

    @property
    def screenshot(self) -> Path:
        """``screenshot.png``: the report in headless Chromium."""
        return self.root / "screenshot.png"

    @property
    def config(self) -> Path:
        """``config.json``: the resolved :class:`DemoConfig` of the last run."""
        return self.root / "config.json"
