"""Pure-Python sampling of render job specs (no ``bpy``).

A sample's randomness comes only from ``np.random.SeedSequence([seed, index])``; the result is
a JSON-ready dict that Blender merely applies (:mod:`synth.render`). Frames: world metres,
Z up, the sole on Z = 0; cameras in OpenCV (K, R, t). The foot is placed by
``placement`` (4, 4): scan frame -> world, a mirror y -> -y for a left foot rendered from a
right scan (and vice versa), then a shift that centres the posed foot over the origin with
its lowest point on the floor.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from foot.geometry.camera import Camera, intrinsics
from foot.board import SHEETS
from foot.standins.scans import pose_scan
from synth.assets import ScanAsset
from foot.config import to_dict
from synth.config import SynthConfig
from synth.leg import outside_leg, sample_leg
from synth.shaders.floor import FLOOR_KINDS

SPEC_VERSION = 3


def rng_for(seed: int, index: int, stream: int = 0) -> np.random.Generator:
    """The generator of scene (stream 0) or camera (stream 1) ``index`` of a run seeded
    ``seed`` (independent streams)."""
    key = [int(seed), int(index)] + ([int(stream)] if stream else [])
    return np.random.default_rng(np.random.SeedSequence(key))


def posed_vertices(scan: ScanAsset, z_p) -> np.ndarray:
    """(V, 3) scan-frame vertices (metres) at pose ``z_p`` (5,) radians (relative to the
    captured pose), by the core's LBS :func:`foot.standins.scans.pose_scan`."""
    return pose_scan(scan.verts, scan.baked(), z_p)


def placement_matrix(posed: np.ndarray, mirror: bool) -> np.ndarray:
    """(4, 4) scan frame -> world of ``posed`` (V, 3) metres: mirror y -> -y (optional), centre x/y, lowest z -> 0."""
    M = np.diag([1.0, -1.0 if mirror else 1.0, 1.0, 1.0])
    p = posed * M[:3, 0:3].diagonal()
    lo, hi = p.min(0), p.max(0)
    M[:3, 3] = (-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2])
    return M


def world_vertices(posed: np.ndarray, placement: np.ndarray) -> np.ndarray:
    """(V, 3) world vertices (metres) of ``posed`` (V, 3) scan-frame vertices under ``placement`` (4, 4)."""
    P = np.asarray(placement, dtype=np.float64)
    return posed @ P[:3, :3].T + P[:3, 3]


def _u(rng, lo_hi) -> float:
    lo, hi = lo_hi
    return float(rng.uniform(lo, hi)) if hi > lo else float(lo)


def sample_pose(rng, scan: ScanAsset, scale: float) -> list[float]:
    """5 angles (radians), uniform in ``scale * pose_limits`` (limits straddle 0)."""
    lim = np.asarray(scan.pose_limits, dtype=np.float64) * scale
    return [float(rng.uniform(lo, hi)) if hi > lo else float(lo) for lo, hi in lim]


def sample_world(rng, cfg: SynthConfig, hdris: Sequence[str]) -> tuple[dict, list[dict]]:
    """World spec (HDRI when any are given, else procedural sky; the keys of
    :func:`synth.shaders.world.world_from_spec`, angles in degrees) and extra lights (:func:`sample_lights`)."""
    a = cfg.appearance
    if hdris:
        w = float(rng.uniform(-a.white_balance, a.white_balance))
        world = {"kind": "hdri", "path": str(hdris[int(rng.integers(len(hdris)))]),
                 "rotation_deg": float(rng.uniform(0, 360)), "strength": _u(rng, a.hdri_strength),
                 "tint": [1.0 + w, 1.0, 1.0 - w]}
    else:
        types = a.sky_types
        world = {"kind": "sky", "sky_type": str(types[int(rng.integers(len(types)))]),
                 "sun_elevation_deg": _u(rng, a.sun_elevation_deg),
                 "sun_rotation_deg": float(rng.uniform(0, 360)), "turbidity": float(rng.uniform(2, 6)),
                 "strength": _u(rng, a.sky_strength)}
    return world, sample_lights(rng, cfg)


def sample_lights(rng, cfg: SynthConfig) -> list[dict]:
    """Extra area/point lights on a dome 0.8-3 m around the world origin (hard shadows on the floor),
    as :func:`synth.shaders.world.add_lights` takes them (energy in watts, scaled by distance squared)."""
    a = cfg.appearance
    lights = []
    for _ in range(int(rng.integers(a.n_lights[0], a.n_lights[1] + 1))):
        el, az, r = math.radians(rng.uniform(20, 85)), rng.uniform(0, 2 * math.pi), rng.uniform(0.8, 3)
        warm = rng.uniform(0.0, 0.3)
        lights.append({"type": "AREA" if rng.random() < 0.5 else "POINT",
                       "location": [r * math.cos(el) * math.cos(az), r * math.cos(el) * math.sin(az),
                                    r * math.sin(el)],
                       "energy": _u(rng, a.light_energy) * r * r,
                       "color": [1.0, 1.0 - 0.3 * warm, 1.0 - warm], "size": float(rng.uniform(0.05, 1.0))})
    return lights


def sample_floor(rng, cfg: SynthConfig, textures: Sequence[str]) -> dict:
    """Floor spec: a photo texture (with probability ``photo_floor_prob`` when any are
    given; its colour multiplied by ``c1``), else a procedural kind; the keys of
    :func:`synth.shaders.floor.floor_material` (``scale`` repeats per metre, ``rotation_deg``)."""
    a = cfg.appearance
    photo = bool(textures) and rng.random() < a.photo_floor_prob
    scale = _u(rng, a.photo_floor_scale if photo else a.floor_scale)
    params = {"scale": scale, "rotation_deg": float(rng.uniform(0, 360)),
              "c1": rng.uniform(0.02, 0.9, 3).tolist(), "c2": rng.uniform(0.02, 0.9, 3).tolist(),
              "c3": rng.uniform(0.02, 0.9, 3).tolist(), "roughness": float(rng.uniform(0.2, 0.95)),
              "bump": float(rng.uniform(0.0, 0.3)), "aux": float(rng.random())}
    if photo:
        params["c1"] = (0.55 + 0.45 * rng.uniform(0.3, 1.0, 3)).tolist()  # a mild colour cast
        return {"kind": "image", "path": str(textures[int(rng.integers(len(textures)))]), "params": params}
    return {"kind": FLOOR_KINDS[int(rng.integers(len(FLOOR_KINDS)))], "params": params}


def sample_distractors(rng, cfg: SynthConfig, bbox) -> list[dict]:
    """Clutter on the floor outside the foot's ``bbox`` (lo (3,), hi (3,) world metres; +3 cm):
    ``{"shape": box|ball|cylinder, "location" (3,) world centre m, "size" (3,) half-extents m,
    "yaw_deg", "color" (3,) linear RGB, "roughness"}``."""
    lo, hi = np.asarray(bbox[0]), np.asarray(bbox[1])
    centre, radius = (lo + hi) / 2, 0.5 * np.linalg.norm((hi - lo)[:2]) + 0.03
    out = []
    for _ in range(int(rng.integers(cfg.appearance.n_distractors[0], cfg.appearance.n_distractors[1] + 1))):
        size = rng.uniform(0.015, 0.08, 3)
        shape = ("box", "ball", "cylinder")[int(rng.integers(3))]
        if shape == "ball":
            size[:] = size[0]
        elif shape == "cylinder":
            size[1] = size[0]
        ang, dist = rng.uniform(0, 2 * math.pi), radius + np.max(size[:2]) + rng.uniform(0.0, 0.25)
        loc = [centre[0] + dist * math.cos(ang), centre[1] + dist * math.sin(ang), float(size[2])]
        out.append({"shape": shape, "location": loc, "size": size.tolist(),
                    "yaw_deg": float(rng.uniform(0, 360)), "color": rng.uniform(0.02, 0.9, 3).tolist(),
                    "roughness": float(rng.uniform(0.2, 0.9))})
    return out


def sample_skin(rng, cfg: SynthConfig, scan: ScanAsset) -> dict:
    """The skin of a sample: the scan's texture, a multiplicative RGB ``tint`` (3,) (tone times
    hue shift), ``roughness`` and ``subsurface`` weight, from ``cfg.appearance``'s ranges."""
    a = cfg.appearance
    tint = _u(rng, a.skin_brightness) * np.clip(1.0 + rng.uniform(-a.skin_tint, a.skin_tint, 3), 0.0, 2.0)
    return {"texture": scan.texture, "tint": tint.tolist(), "roughness": _u(rng, a.skin_roughness),
            "subsurface": _u(rng, a.skin_subsurface)}


def sample_roll(rng, c) -> float:
    """A camera roll (radians): with ``c.roll_quarter_prob`` a quarter turn inside
    ``c.roll_deg`` plus a jitter of +-``c.roll_jitter_deg`` (clipped to the range), else
    uniform in ``c.roll_deg``."""
    lo, hi = c.roll_deg
    quarters = [q for q in (-180.0, -90.0, 0.0, 90.0, 180.0) if lo <= q <= hi]
    if quarters and rng.random() < c.roll_quarter_prob:
        q = quarters[int(rng.integers(len(quarters)))]
        return math.radians(float(np.clip(q + rng.uniform(-c.roll_jitter_deg, c.roll_jitter_deg), lo, hi)))
    return math.radians(_u(rng, c.roll_deg))


def view_direction(rng, c, centre: np.ndarray) -> tuple[str, np.ndarray, np.ndarray, np.ndarray]:
    """(kind, look-at target (3,), unit direction target -> eye (3,), world ``up`` that image-up
    follows) of one random view: ``standing`` (a person looking down at their own foot,
    toes up the image), ``away`` (the floor beside the foot) or ``shell`` (elevation and
    azimuth drawn from their ranges); see :class:`~synth.config.CameraShell`."""
    target = centre + rng.uniform(-c.lookat_jitter, c.lookat_jitter, 3)
    draw = rng.random()
    if draw < c.standing_prob:
        eye = np.array([centre[0] + _u(rng, c.standing_ahead), centre[1] + rng.uniform(-1, 1) * c.standing_side,
                        _u(rng, c.standing_height)])
        d = eye - target
        return "standing", target, d / np.linalg.norm(d), np.array([1.0, 0.0, 0.0])
    kind = "shell"
    if draw < c.standing_prob + c.away_prob:
        ang, off = rng.uniform(0, 2 * math.pi), _u(rng, c.away_m)
        target = np.array([centre[0] + off * math.cos(ang), centre[1] + off * math.sin(ang), 0.0])
        kind = "away"
    el, az = math.radians(_u(rng, c.elevation_deg)), math.radians(_u(rng, c.azimuth_deg))
    d = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    return kind, target, d, np.array([0.0, 0.0, 1.0])


def shell_camera(rng, cfg: SynthConfig, centre: np.ndarray, width: int, height: int,
                 name: str = "", radius: float = 0.15, leg: dict | None = None) -> tuple[Camera, dict]:
    """A random phone-like camera (``width`` x ``height`` pixels) around ``centre`` (3,) world
    metres, and its description (distance m, elevation/azimuth/roll degrees, target (3,)).

    With ``camera.framing`` the distance makes the foot's bounding sphere (``radius`` m)
    span the drawn fraction of the image's shorter side. The eye is kept above
    ``camera.min_height`` and outside ``leg`` (a leg spec, :func:`synth.leg.outside_leg`)."""
    c = cfg.camera
    f = _u(rng, c.focal_ratio) * width
    if c.framing is not None:
        dist = 2.0 * radius * f / (_u(rng, c.framing) * min(width, height))
    else:
        dist = _u(rng, c.distance)
    kind, target, d, up = view_direction(rng, c, centre)
    roll = sample_roll(rng, c)
    eye = target + dist * d
    eye[2] = max(eye[2], c.min_height)
    drawn = eye.copy()
    if leg is not None:
        eye = outside_leg(eye, leg)
    cam = Camera.look_at(eye, target, intrinsics(f, width, height), width, height, up=up, roll=roll, name=name)
    el = math.degrees(math.asin(float(np.clip((eye - target)[2] / np.linalg.norm(eye - target), -1, 1))))
    desc = {"view": kind, "distance": float(np.linalg.norm(eye - target)), "elevation_deg": el,
            "azimuth_deg": math.degrees(math.atan2(*(eye - target)[1::-1])), "roll_deg": math.degrees(roll),
            "target": target.tolist(), "moved_off_leg": bool(np.any(eye != drawn))}
    return cam, desc


def ring_camera(target, dist, el, az, roll, f, width, height, min_height=0.02, name="", leg=None):
    """(Camera, the drawn ring values in m and degrees) at ``dist`` (m), elevation/azimuth/roll (radians)
    around ``target`` (3,), fx = fy = ``f`` pixels, above ``min_height`` (m), outside ``leg`` (outside_leg)."""
    target = np.asarray(target, dtype=np.float64)
    eye = target + dist * np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    eye[2] = max(eye[2], min_height)
    if leg is not None:
        eye = outside_leg(eye, leg)
    cam = Camera.look_at(eye, target, intrinsics(f, width, height), width, height, roll=roll, name=name)
    desc = {"distance": float(dist), "elevation_deg": math.degrees(el), "azimuth_deg": math.degrees(az),
            "roll_deg": math.degrees(roll), "target": target.tolist()}
    return cam, desc


def _foot_spec(rng, cfg: SynthConfig, scan: ScanAsset, side: str, pose_scale: float) -> tuple[dict, np.ndarray]:
    """The foot's spec (pose, placement, bbox, optional leg) and its bbox centre (3,)."""
    a = cfg.appearance
    z_p = sample_pose(rng, scan, pose_scale)
    mirror = side != scan.side
    posed = posed_vertices(scan, z_p)
    M = placement_matrix(posed, mirror)
    wv = world_vertices(posed, M)
    lo, hi = wv.min(0), wv.max(0)
    leg = None
    if rng.random() < a.leg_prob:
        rest = world_vertices(posed_vertices(scan, np.zeros(5)), M)
        leg = sample_leg(rng, wv, rest, scan.toc, a.leg_length, a.trouser_prob, scan.faces, scan.uv, scan.face_uv)
    foot = {"scan": scan.id, "scan_folder": scan.folder, "side": side, "mirror": bool(mirror),
            "pose": dict(zip(("pitch", "yaw", "roll", "toe_flex", "toe_abd"), z_p)),
            "z_p": z_p, "z_s": scan.z_s.tolist(), "fit": scan.fit, "placement": M.tolist(),
            "bbox": [lo.tolist(), hi.tolist()], "leg": leg}
    return foot, (lo + hi) / 2


def sample_spec(cfg: SynthConfig, scans: Sequence[ScanAsset], hdris: Sequence[str],
                textures: Sequence[str], seed: int, index: int) -> dict:
    """The full job spec of training sample ``index`` of a run seeded ``seed``.

    Samples ``k * V .. k * V + V - 1`` (V = ``camera.views_per_scene``) share scene ``k``
    (drawn from stream 0 of index k) and differ in their camera (stream 1 of their index).
    ValueError when ``scans`` is empty.
    """
    if not scans:
        raise ValueError("no scans to sample from")
    scene = int(index) // cfg.camera.views_per_scene
    rng = rng_for(seed, scene)
    scan = scans[int(rng.integers(len(scans)))]
    side = "left" if rng.random() < cfg.appearance.left_prob else "right"
    foot, centre = _foot_spec(rng, cfg, scan, side, cfg.appearance.pose_scale)
    r = cfg.render
    world, lights = sample_world(rng, cfg, hdris)
    floor, skin = sample_floor(rng, cfg, textures), sample_skin(rng, cfg, scan)
    distractors = sample_distractors(rng, cfg, foot["bbox"])
    sheet = sample_sheet(rng_for(seed, scene, stream=2), cfg.appearance.sheet_prob, foot["bbox"])
    cam_rng = rng_for(seed, index, stream=1)
    radius = 0.5 * float(np.linalg.norm(np.subtract(*foot["bbox"][::-1])))
    cam, desc = shell_camera(cam_rng, cfg, centre, r.width, r.height, name=f"{index:08d}", radius=radius,
                             leg=foot["leg"])
    return {"version": SPEC_VERSION, "key": f"{index:08d}", "seed": int(seed), "index": int(index),
            "scene": scene, "foot": foot, "camera": {**cam.to_dict(), **desc}, "world": world,
            "lights": lights, "floor": floor, "skin": skin, "distractors": distractors, "sheet": sheet,
            "render": {**to_dict(r), "cycles_seed": int(cam_rng.integers(2**31))},
            "config": {"camera": to_dict(cfg.camera), "appearance": to_dict(cfg.appearance)}}


def ring_views(n: int, elevations_deg: Sequence[float], distance: tuple[float, float],
               rng) -> list[tuple[float, float, float]]:
    """``n`` (distance, elevation, azimuth) triples (metres, radians) on rings at the given
    elevations (degrees), evenly spread in azimuth, each ring offset by half a step; ``distance``
    the (min, max) metres. ValueError for ``n < 1`` or no elevation."""
    if n < 1 or not elevations_deg:
        raise ValueError(f"need views >= 1 and at least one elevation, got {n}, {list(elevations_deg)}")
    counts = [n // len(elevations_deg) + (i < n % len(elevations_deg)) for i in range(len(elevations_deg))]
    out = []
    for k, (el, m) in enumerate(zip(elevations_deg, counts)):
        for j in range(m):
            az = 2 * math.pi * (j + 0.5 * (k % 2)) / max(m, 1)
            out.append((_u(rng, distance), math.radians(el), az))
    return out




def sample_sheet(rng, prob: float, bbox) -> dict | None:
    """With probability ``prob`` a sheet of a random kind (``foot.board.SHEETS``) under the
    foot of bounding box ``bbox`` (lo (3,), hi (3,) world metres; :func:`sheet_spec`), else None."""
    if rng.random() >= prob:
        return None
    kinds = sorted(SHEETS)
    return sheet_spec(kinds[int(rng.integers(len(kinds)))], bbox, rng)


def sheet_spec(sheet: str | None, bbox, rng) -> dict | None:
    """A sheet under the foot of ``bbox`` (lo, hi (3,) world m): ``{"kind", "size" (2,) (long, short) m,
    "corners" (4, 3) world m at z = 0: the sheet's (-X, -Y), (+X, -Y), (+X, +Y), (-X, +Y)}``, its long side
    along the foot (+- 8 deg), centred within 1 cm; None for none, ValueError for a kind not in SHEETS."""
    if sheet is None:
        return None
    if sheet not in SHEETS:
        raise ValueError(f"sheet must be one of {sorted(SHEETS)} or null, got {sheet!r}")
    lo, hi = np.asarray(bbox[0]), np.asarray(bbox[1])
    centre = (lo + hi)[:2] / 2 + rng.uniform(-0.01, 0.01, 2)
    yaw = math.radians(rng.uniform(-8, 8))
    L, W = SHEETS[sheet]
    u, v = np.array([math.cos(yaw), math.sin(yaw)]), np.array([-math.sin(yaw), math.cos(yaw)])
    corners = [centre + a * L / 2 * u + b * W / 2 * v for a, b in ((-1, -1), (1, -1), (1, 1), (-1, 1))]
    return {"kind": sheet, "size": [L, W], "corners": [[float(x), float(y), 0.0] for x, y in corners]}


def sample_scene_spec(cfg: SynthConfig, scan: ScanAsset, hdris: Sequence[str], textures: Sequence[str],
                      seed: int, views: int, elevations_deg: Sequence[float], distance: tuple[float, float],
                      focal_px: float, *, side: str, pose_scale: float, sheet: str | None) -> dict:
    """An eval scene: one posed foot, one world/floor/skin, ``views`` calibrated ring cameras
    and, with ``sheet`` (a4 | letter | aruco_a3), a sheet under the foot. The arguments are
    :class:`synth.command_config.SceneConfig`'s keys (its defaults: the command's; ``distance``
    metres, ``elevations_deg`` degrees, ``focal_px`` pixels). ValueError for a bad side or sheet."""
    if side not in ("left", "right"):
        raise ValueError(f"side must be left or right, got {side!r}")
    rng = rng_for(seed, 0)
    foot, centre = _foot_spec(rng, cfg, scan, side, pose_scale)
    r = cfg.render
    cams = []
    for i, (d, el, az) in enumerate(ring_views(views, elevations_deg, distance, rng)):
        target = centre + rng.uniform(-0.01, 0.01, 3)
        cam, desc = ring_camera(target, d, el, az, math.radians(rng.uniform(-3, 3)), focal_px,
                                r.width, r.height, cfg.camera.min_height, name=f"{i:04d}", leg=foot["leg"])
        cams.append({**cam.to_dict(), **desc})
    world, lights = sample_world(rng, cfg, hdris)
    return {"version": SPEC_VERSION, "seed": int(seed), "foot": foot, "cameras": cams, "world": world,
            "lights": lights, "floor": sample_floor(rng, cfg, textures), "skin": sample_skin(rng, cfg, scan),
            "distractors": sample_distractors(rng, cfg, foot["bbox"]),
            "render": {**to_dict(r), "cycles_seed": int(rng.integers(2**31))},
            "sheet": sheet_spec(sheet, foot["bbox"], np.random.default_rng([int(seed), 7]))}
