"""The settings of the synthetic renderer's two commands, ``python -m synth.dataset``
(:class:`DatasetConfig`) and ``python -m synth.scene`` (:class:`SceneConfig`): every key and
default of both commands is here (their ``conf/*.yaml`` hold hydra's settings only), built on
the renderer's own hyperparameters (:mod:`synth.config`). Distances are metres, angles degrees.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Optional

from foot.config import to_dict
from synth.config import Appearance, CameraShell, CyclesSettings, LABEL_MODES, RenderSettings


#: RenderSettings keys that the commands take at their top level (``width=``, ``spp=``...)
TOP_LEVEL_RENDER_KEYS = ("width", "height", "spp", "device", "threads")


@dataclass(frozen=True)
class RenderCommand:
    """The keys ``synth.dataset`` and ``synth.scene`` share: the image, the Cycles settings,
    the look and the input folders."""

    width: int = RenderSettings.width
    """Image width, pixels."""
    height: int = RenderSettings.height
    """Image height, pixels."""
    spp: int = RenderSettings.spp
    """Cycles samples per pixel (OpenImageDenoise on top unless ``render.denoise=false``)."""
    device: str = RenderSettings.device
    """'cpu', 'gpu' or 'auto' (GPU when a CUDA/OptiX device is present)."""
    threads: int = RenderSettings.threads
    """Cycles CPU threads (0 = all cores)."""
    seed: int = 0
    """Run seed: a dataset draws scene k from ``SeedSequence([seed, k])`` and camera i from
    ``SeedSequence([seed, i, 1])``; an eval scene draws everything from it."""
    scans: Optional[str] = None
    """Folder of scan folders (mesh.obj + texture + baked.npz); None = the built-in stand-ins."""
    cache_dir: Optional[str] = None
    """Where the built-in foot model and stand-in scans are cached (None: $FOCUS_CACHE or ./cache)."""
    hdri_dir: Optional[str] = None
    """Folder of .hdr/.exr environment maps; None = the 8 CC0 HDRIs of the bpy wheel; 'sky'
    = the procedural sky only."""
    texture_dir: Optional[str] = None
    """Folder of floor photos; None = the CC0 photos of scikit-image (brick, grass, gravel)."""
    appearance: Appearance = field(default_factory=Appearance)
    """The random look (world, floor, skin, leg, clutter)."""
    render: CyclesSettings = field(default_factory=CyclesSettings)
    """The other Cycles settings."""

    def validate(self) -> None:
        """Raise ValueError naming the first impossible value."""
        self.render_settings().validate()

    def render_settings(self) -> RenderSettings:
        """The :class:`RenderSettings` of the ``render`` group and the top-level render keys."""
        return RenderSettings(**asdict(self.render), **{k: getattr(self, k) for k in TOP_LEVEL_RENDER_KEYS})


@dataclass(frozen=True)
class DatasetConfig(RenderCommand):
    """``python -m synth.dataset``: training shards. What it sets differently from a single
    render: training samples at 192x256, 2 spp + denoising, four cameras per scene (about
    0.8 CPU-s per sample: benchmarks/render.py)."""

    out: str = "data/shards"
    """Output folder: shard-XXXXXX.tar + .json index, dataset.json."""
    n: int = 48
    """Number of samples."""
    shard_size: int = 12
    """Samples per shard (= per render job; keep shards >= train workers)."""
    width: int = 192
    """Training image width, pixels (portrait; the foot framed as training crops it)."""
    height: int = 256
    """Training image height, pixels."""
    spp: int = 2
    """Cycles samples per pixel (OpenImageDenoise on top)."""
    scan_ids: Optional[tuple[str, ...]] = None
    """Keep only these scan ids (None: all)."""
    exclude: Optional[tuple[str, ...]] = None
    """Drop these scan ids (e.g. a held-out eval scan)."""
    workers: int = 1
    """Spawned render processes (0 = render in this process)."""
    shards: Optional[tuple[int, ...]] = None
    """Render only these shard indices (an index or a list; cluster jobs); None = all."""
    labels: str = "raster"
    """How label maps are made: 'raster' (exact labels ray-cast from the posed geometry),
    'pass' (a Blender label pass, 1 spp, point filter) or 'single' (from the beauty render)."""
    retries: int = 2
    """Extra attempts before a sample is recorded as failed."""
    reset_every: int = 50
    """Reset Blender every this many samples (flat memory)."""
    camera: CameraShell = field(default_factory=CameraShell)
    """The cameras of training samples."""

    def validate(self) -> None:
        """Raise ValueError naming the first impossible value."""
        super().validate()
        if self.labels not in LABEL_MODES:
            raise ValueError(f"labels must be one of {', '.join(LABEL_MODES)}, got {self.labels!r}")


def _eval_look() -> Appearance:
    return Appearance(n_distractors=(0, 0), leg_prob=1.0, leg_length=(0.7, 0.9))


@dataclass(frozen=True)
class SceneConfig(RenderCommand):
    """``python -m synth.scene``: a calibrated eval scene of one foot. What it sets
    differently from a training sample: 16 spp, ring cameras, no clutter, always the shin up
    past every camera, half the pose range."""

    out: str = "data/scene"
    """Scene folder (replaced atomically; kept as is when already rendered with this config)."""
    views: int = 30
    """Number of views (ring cameras)."""
    spp: int = 16
    """Cycles samples per pixel (OpenImageDenoise on top)."""
    scan: Optional[str] = None
    """Scan id; None = the last scan of the set (held out of the default training set)."""
    side: str = "right"
    """'right' or 'left' (a left foot is the mirrored scan)."""
    sheet: Optional[str] = None
    """'a4', 'letter' or 'aruco_a3' (printed marker frame): a sheet under the foot (metric
    scale for photos without calibration); None = none."""
    pose_scale: float = 0.5
    """Fraction of the pose limits of the random articulation (0 = the captured pose)."""
    elevations_deg: tuple[float, ...] = (20.0, 45.0, 70.0)
    """One camera ring per elevation, degrees above the floor."""
    distance: tuple[float, float] = (0.35, 0.45)
    """Camera distance range, metres."""
    focal_px: Optional[float] = None
    """fx = fy in pixels; None = 500 * width / 480 (Foot3D-like: 500 px at 480x640)."""
    appearance: Appearance = field(default_factory=_eval_look)
    """The random look; an eval scene has no clutter (``n_distractors`` [0, 0]) and always
    the shin above the cut, as in a photo (``leg_prob`` 1), long enough to pass every camera
    (``leg_length`` 0.7-0.9 m: no view looks down into the top of the tube)."""


def cli_defaults(camera: bool = True) -> dict:
    """Every default of ``synth.dataset`` (``camera=True``: :class:`DatasetConfig`) or
    ``synth.scene`` (:class:`SceneConfig`) as a plain dict."""
    return to_dict(DatasetConfig() if camera else SceneConfig())
