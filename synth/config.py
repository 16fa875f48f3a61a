"""Frozen hyperparameters of the synthetic renderer (saved with every sample's label): the
camera shell, the look, the Cycles settings. The settings of its two commands, built on
these, are :mod:`synth.command_config`.

Angles are in degrees in these configs (they are user-facing); the spec stores radians
where it feeds the foot model (pose) and degrees for camera/world descriptions, with the
unit in the key name. Distances are metres.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional


#: how label maps are made (synth.render): ray-cast from the posed geometry, a Blender label
#: pass, or taken from the beauty render
LABEL_MODES = ("raster", "pass", "single")


def _check_range(name: str, lo_hi, lo_bound=None, hi_bound=None) -> None:
    lo, hi = lo_hi
    if not (lo <= hi):
        raise ValueError(f"impossible range {name}=[{lo}, {hi}]: min > max")
    if lo_bound is not None and lo < lo_bound:
        raise ValueError(f"impossible range {name}=[{lo}, {hi}]: must be >= {lo_bound}")
    if hi_bound is not None and hi > hi_bound:
        raise ValueError(f"impossible range {name}=[{lo}, {hi}]: must be <= {hi_bound}")


@dataclass(frozen=True)
class CameraShell:
    """Phone-like cameras on a shell around the foot (training samples)."""

    distance: tuple[float, float] = (0.25, 0.55)
    """(min, max) camera-to-target distance, metres (used when ``framing`` is None)."""
    elevation_deg: tuple[float, float] = (5.0, 89.0)
    """(min, max) elevation above the floor plane, degrees; ~5 = low side view, 90 = top."""
    azimuth_deg: tuple[float, float] = (0.0, 360.0)
    """(min, max) azimuth about world Z, degrees (0 = looking from +X, toes side)."""
    roll_deg: tuple[float, float] = (-180.0, 180.0)
    """(min, max) roll about the optical axis, degrees: the whole circle, as people hold a
    phone (portrait, landscape, upside down and tilted between)."""
    roll_quarter_prob: float = 0.6
    """Probability that the roll is a quarter turn (0, 90, 180 or 270 deg, a phone held
    square) plus a jitter uniform in +-``roll_jitter_deg``, instead of uniform in ``roll_deg``."""
    roll_jitter_deg: float = 12.0
    """That jitter, degrees."""
    standing_prob: float = 0.2
    """Probability of a view from a standing person looking down at their own foot: the
    camera's direction from the foot is that of an eye ``standing_height`` above the floor,
    ``standing_ahead`` ahead of the foot's centre along the toes (+X) and within
    +-``standing_side`` across, image-up towards the toes (then rolled as above)."""
    standing_height: tuple[float, float] = (0.9, 1.5)
    """(min, max) height of that eye above the floor, metres."""
    standing_ahead: tuple[float, float] = (-0.05, 0.25)
    """(min, max) offset of that eye along +X from the foot's centre, metres."""
    standing_side: float = 0.2
    """Max offset of that eye across the foot (Y), metres."""
    away_prob: float = 0.05
    """Probability that the camera looks at the floor ``away_m`` beside the foot instead
    (samples with little or no foot: a floor is no foot)."""
    away_m: tuple[float, float] = (0.35, 1.0)
    """(min, max) horizontal offset of that look-at point from the foot, metres."""
    lookat_jitter: float = 0.03
    """Max offset of the look-at point from the foot's centre, metres (per axis)."""
    focal_ratio: tuple[float, float] = (0.8, 1.3)
    """(min, max) of fx / image width (a phone's main camera is ~0.8-1.3)."""
    min_height: float = 0.02
    """The camera centre is kept at least this high above the floor, metres."""
    framing: Optional[tuple[float, float]] = (0.45, 1.0)
    """(min, max) fraction of the image's shorter side that the foot's bounding sphere
    spans; the distance follows from it and the focal length (the foot framed as training
    crops it). None: use ``distance`` instead."""
    views_per_scene: int = 4
    """Consecutive samples that share one scene (foot, pose, world, floor, skin, leg) and
    differ in the camera only: Blender's per-scene cost is paid once."""

    def validate(self) -> None:
        """Raise ValueError naming the first impossible value."""
        _check_range("camera.distance", self.distance, 0.05)
        if self.framing is not None:
            _check_range("camera.framing", self.framing, 0.05, 3.0)
        if self.views_per_scene < 1:
            raise ValueError(f"camera.views_per_scene must be >= 1, got {self.views_per_scene}")
        _check_range("camera.elevation_deg", self.elevation_deg, -10.0, 90.0)
        _check_range("camera.azimuth_deg", self.azimuth_deg)
        _check_range("camera.roll_deg", self.roll_deg, -180.0, 180.0)
        _check_range("camera.focal_ratio", self.focal_ratio, 0.05)
        for name in ("roll_quarter_prob", "standing_prob", "away_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"camera.{name} must be in [0, 1], got {getattr(self, name)}")
        _check_range("camera.standing_height", self.standing_height, 0.05)
        _check_range("camera.standing_ahead", self.standing_ahead)
        _check_range("camera.away_m", self.away_m, 0.0)
        if self.roll_jitter_deg < 0 or self.standing_side < 0:
            raise ValueError("camera.roll_jitter_deg and camera.standing_side must be >= 0")
        if self.lookat_jitter < 0:
            raise ValueError(f"camera.lookat_jitter must be >= 0, got {self.lookat_jitter}")


@dataclass(frozen=True)
class Appearance:
    """Ranges of the random look of a sample."""

    left_prob: float = 0.5
    """Probability of rendering a left foot (the mirrored scan)."""
    pose_scale: float = 1.0
    """Fraction of the model's pose_limits sampled (0 = rest pose, 1 = full range)."""
    hdri_strength: tuple[float, float] = (0.4, 1.3)
    """(min, max) environment strength of an HDRI world."""
    white_balance: float = 0.15
    """Max shift of the HDRI's colour temperature (the world colour is multiplied by
    (1 + w, 1, 1 - w), w uniform in +-this)."""
    sky_strength: tuple[float, float] = (0.2, 0.8)
    """(min, max) strength of the procedural sky."""
    sun_elevation_deg: tuple[float, float] = (10.0, 80.0)
    """(min, max) sun elevation of the procedural sky, degrees."""
    sky_types: tuple[str, ...] = ("PREETHAM", "HOSEK_WILKIE")
    """Blender 5.0 sky models to draw from (PREETHAM, HOSEK_WILKIE are cheap;
    SINGLE_SCATTERING, MULTIPLE_SCATTERING cost ~1 CPU-s more per render)."""
    n_lights: tuple[int, int] = (0, 2)
    """(min, max) number of extra random area/point lights (hard shadows)."""
    light_energy: tuple[float, float] = (2.0, 25.0)
    """(min, max) watts of an extra light at 1 m: a light r metres from the world origin (under
    the foot) gets this times r**2 (the same light on the foot at any distance)."""
    skin_tint: float = 0.08
    """Max per-channel deviation of the multiplicative skin tint (hue shift)."""
    skin_brightness: tuple[float, float] = (0.5, 1.25)
    """(min, max) overall multiplier of the skin texture (skin tone)."""
    skin_roughness: tuple[float, float] = (0.45, 0.8)
    """(min, max) skin roughness."""
    skin_subsurface: tuple[float, float] = (0.0, 0.3)
    """(min, max) subsurface weight."""
    floor_scale: tuple[float, float] = (1.0, 8.0)
    """(min, max) texture scale (repeats per metre) of a procedural floor."""
    photo_floor_prob: float = 0.5
    """Probability of a photo floor texture (when any are available) instead of a procedural kind."""
    photo_floor_scale: tuple[float, float] = (1.0, 4.0)
    """(min, max) repeats per metre of a photo floor."""
    leg_prob: float = 0.9
    """Probability of a lower leg above the template's cut (synth.leg)."""
    leg_length: tuple[float, float] = (0.2, 0.7)
    """(min, max) length of the leg, metres (it goes on out of the frame)."""
    trouser_prob: float = 0.4
    """Probability that the leg wears a trouser hem."""
    n_distractors: tuple[int, int] = (0, 2)
    """(min, max) number of clutter objects (boxes, balls, cylinders) on the floor around the
    foot; they may occlude it (labels stay exact: mask 0 there)."""
    sheet_prob: float = 0.3
    """Probability of a sheet under the foot (A4, US Letter or the printed marker frame, at
    random), as the photos command's photos have; drawn from its own random stream, so the
    rest of a sample does not change with it."""

    def validate(self) -> None:
        """Raise ValueError naming the first impossible value."""
        if not 0.0 <= self.left_prob <= 1.0:
            raise ValueError(f"appearance.left_prob must be in [0, 1], got {self.left_prob}")
        if not 0.0 <= self.pose_scale <= 1.0:
            raise ValueError(f"appearance.pose_scale must be in [0, 1], got {self.pose_scale}")
        for name in ("photo_floor_prob", "leg_prob", "trouser_prob", "sheet_prob"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"appearance.{name} must be in [0, 1], got {getattr(self, name)}")
        _check_range("appearance.leg_length", self.leg_length, 0.01)
        _check_range("appearance.photo_floor_scale", self.photo_floor_scale, 0.01)
        if not 0.0 <= self.white_balance < 1.0:
            raise ValueError(f"appearance.white_balance must be in [0, 1), got {self.white_balance}")
        for name in ("hdri_strength", "sky_strength", "light_energy", "skin_roughness",
                     "skin_subsurface", "floor_scale", "n_lights", "n_distractors", "skin_brightness"):  # (min, max) pairs
            _check_range(f"appearance.{name}", getattr(self, name), 0.0)
        _check_range("appearance.sun_elevation_deg", self.sun_elevation_deg, -10.0, 90.0)
        known = ("SINGLE_SCATTERING", "MULTIPLE_SCATTERING", "PREETHAM", "HOSEK_WILKIE")
        bad = [t for t in self.sky_types if t not in known]
        if bad or not self.sky_types:
            raise ValueError(f"appearance.sky_types {list(self.sky_types)}: need one or more of {known}")


@dataclass(frozen=True)
class CyclesSettings:
    """The Cycles settings the commands take in their ``render`` group (the image size, spp,
    device and threads they take at their top level: :class:`RenderSettings`)."""

    adaptive_threshold: float = 0.05
    """Cycles adaptive-sampling noise threshold (0 disables)."""
    denoise: bool = True
    """OpenImageDenoise on the RGB (labels are never denoised)."""
    max_bounces: int = 4
    """Total light bounces."""
    filter_width: float = 1.5
    """Pixel filter width in pixels (Blackman-Harris)."""

    def validate(self) -> None:
        """Raise ValueError naming the first impossible value."""
        if self.filter_width <= 0:
            raise ValueError(f"filter_width must be > 0, got {self.filter_width}")


@dataclass(frozen=True)
class RenderSettings(CyclesSettings):
    """Cycles settings of one render: the ``render`` group's plus the image size, samples,
    device and threads."""

    width: int = 480
    """Image width in pixels (portrait 480x640 by default)."""
    height: int = 640
    """Image height in pixels."""
    spp: int = 4
    """Cycles samples per pixel."""
    device: str = "auto"
    """'cpu', 'gpu' or 'auto' (GPU when a CUDA/OptiX device is present)."""
    threads: int = 0
    """Cycles CPU threads (0 = all cores)."""

    def validate(self) -> None:
        """Raise ValueError naming the first impossible value."""
        super().validate()
        if self.width < 8 or self.height < 8:
            raise ValueError(f"image size {self.width}x{self.height} is too small (>= 8x8)")
        if self.spp < 1:
            raise ValueError(f"spp must be >= 1, got {self.spp}")
        if self.device not in ("cpu", "gpu", "auto"):
            raise ValueError(f"device must be cpu, gpu or auto, got {self.device!r}")


@dataclass(frozen=True)
class SynthConfig:
    """Everything the spec sampler needs besides the assets."""

    camera: CameraShell = field(default_factory=CameraShell)
    appearance: Appearance = field(default_factory=Appearance)
    render: RenderSettings = field(default_factory=RenderSettings)

    def validate(self) -> None:
        """Raise ValueError naming the first impossible value."""
        self.camera.validate()
        self.appearance.validate()
        self.render.validate()
