"""Frozen settings of ``make demo`` (``conf/demo.yaml``, overridable as ``key=value``).

Every stage of the demo reads one group below; the group (plus what its inputs were) is
hashed into the stage's stamp, so changing a value redoes that stage and what follows it.
Sizes are pixels, lengths metres unless named ``*_mm``.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from foot.config import from_dict, to_dict


@dataclass(frozen=True)
class DataSettings:
    """Training shards (``python -m synth.dataset``), rendered from every scan but the held-out one."""

    n: int = 160
    """Number of training samples."""
    shard_size: int = 20
    """Samples per shard (one render job each; keep shards >= train workers)."""
    width: int = 240
    height: int = 320
    spp: int = 4
    """Cycles samples per pixel (OpenImageDenoise on top)."""
    seed: int = 0
    workers: int = 1
    """Render processes (two single-thread processes are no faster than one on 2 cores)."""


@dataclass(frozen=True)
class TrainSettings:
    """The predictor: the shipped checkpoint, or a training run (``python -m train``)."""

    from_scratch: bool = False
    """False: predict with the shipped ``models/foot_predictor.ckpt`` (no dataset or training
    stage); True: render ``data.n`` samples and train on them first (``make demo-train``)."""
    steps: int = 2000
    width: int = 96
    height: int = 128
    batch_size: int = 8
    seed: int = 0
    workers: int = 1
    """DataLoader worker processes."""
    device: str = "auto"
    val_scans: tuple = ()
    """Scan ids validated on during training; () = none (the held-out eval scene is the test)."""
    turns: int = 1
    """Test-time quarter turns of predict (``train.predict turns=``). The demo's ring views
    stand upright, where keeping the surest of 4 turns (predict's default, for photos in
    any orientation) measured worse: FOCUS-SfM 3.48 against 3.24 mm, hybrid 3.35 against
    3.22, FOCUS-O 3.58 against 3.57 (shipped checkpoint, 2026-12-17)."""


@dataclass(frozen=True)
class SceneSettings:
    """The eval scene of the held-out scan (``python -m synth.scene``)."""

    views: int = 15
    width: int = 480
    height: int = 640
    spp: int = 16
    seed: int = 0


@dataclass(frozen=True)
class ReconSettings:
    """Reconstructions (``python -m reconstruct``), one per method and input."""

    method: str = "all"
    """``method=``: sfm (FOCUS-SfM), o (FOCUS-O), sfm+o (the hybrid) or all three."""
    inputs: tuple = ("pred", "oracle")
    """``inputs=``: the network's predictions and the ground-truth labels (an upper bound)."""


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
    data: DataSettings = field(default_factory=DataSettings)
    train: TrainSettings = field(default_factory=TrainSettings)
    scene: SceneSettings = field(default_factory=SceneSettings)
    recon: ReconSettings = field(default_factory=ReconSettings)
    report: ReportSettings = field(default_factory=ReportSettings)

    def validate(self) -> "DemoConfig":
        """Raise ValueError naming the first impossible value; returns self."""
        checks = [
            (self.data.n >= 1, f"data.n must be >= 1, got {self.data.n}"),
            (self.data.shard_size >= 1, f"data.shard_size must be >= 1, got {self.data.shard_size}"),
            (self.train.steps >= 1, f"train.steps must be >= 1, got {self.train.steps}"),
            (self.scene.views >= 2, f"scene.views must be >= 2, got {self.scene.views}"),
            (self.recon.method in ("sfm", "o", "sfm+o", "all"),
             f"recon.method must be sfm, o, sfm+o or all, got {self.recon.method!r}"),
            (set(self.recon.inputs) <= {"pred", "oracle"} and self.recon.inputs,
             f"recon.inputs must be among pred, oracle, got {list(self.recon.inputs)}"),
            (self.report.error_max_mm > 0, "report.error_max_mm must be > 0"),
            (self.threads >= 1, f"threads must be >= 1, got {self.threads}"),
        ]
        for ok, msg in checks:
            if not ok:
                raise ValueError(msg)
        return self


def load_config(yaml_path: Optional[Path], overrides: list[str]) -> DemoConfig:
    """``conf/demo.yaml`` (or defaults when None) merged with ``key=value`` overrides, as the
    demo command reads them (:func:`foot.config.from_cli` over :func:`demo_yaml`).

    Overrides use dotted keys (``train.steps=50``, ``recon.inputs=[oracle]``); unknown keys
    and malformed overrides raise ValueError naming them.
    """
    from foot.config import from_cli  # noqa: PLC0415

    return from_cli(DemoConfig, overrides, "python -m pipeline.demo", base=demo_yaml(yaml_path))


def demo_yaml(yaml_path: Optional[Path]) -> Optional[dict]:
    """The values of a demo YAML file (None for no file); FileNotFoundError naming a missing one."""
    from omegaconf import OmegaConf  # noqa: PLC0415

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
        return self.root / "data" / "shards"

    @property
    def train(self) -> Path:
        return self.root / "train"

    @property
    def scene(self) -> Path:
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
        return self.root / "stamps"

    @property
    def logs(self) -> Path:
        return self.root / "logs"

    @property
    def report(self) -> Path:
        return self.root / "report.html"

    @property
    def screenshot(self) -> Path:
        return self.root / "screenshot.png"

    @property
    def config(self) -> Path:
        return self.root / "config.json"
