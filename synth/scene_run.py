"""The work of ``python -m synth.scene`` (:mod:`synth.scene`: its keys, ``--help`` and the
folder it writes): the scene's job spec, its ground-truth mesh and the render of its views."""
from __future__ import annotations

import json
import os
import shutil
from pathlib import Path

import numpy as np
from tqdm import tqdm

from foot.config import to_dict
from foot.geometry.camera import Camera
from foot.io.atomic import check_writable, replace_folder
from foot.io.exr import write_maps
from foot.io.mesh_io import save_mesh
from foot.scene.cameras import write_cameras
from foot.standins.scans import load_baked
from synth.assets import load_scan, scan_folders, world_and_floor_files
from synth.assets import resolve_path as _path
from synth.blender import require_bpy  # no bpy at import: require_bpy imports it when called
from synth.command_config import SceneConfig
from synth.config import CameraShell, SynthConfig
from synth.labels import display_srgb
from synth.render import Renderer
from synth.spec import posed_vertices, sample_scene_spec, world_vertices

LABEL_MAPS = ("mask", "toc", "normal", "depth")


def scene_spec(cfg) -> dict:
    """The eval scene's job spec from a :class:`synth.command_config.SceneConfig` (validates inputs
    first: ValueError for an unknown scan, views < 1, an impossible distance range or focal_px <= 0)."""
    sc = SynthConfig(camera=CameraShell(), appearance=cfg.appearance, render=cfg.render_settings())
    folders = scan_folders(_path(cfg.scans), _path(cfg.cache_dir))
    by_id = {Path(f).name: f for f in folders}
    scan_id = cfg.scan if cfg.scan is not None else sorted(by_id)[-1]
    if str(scan_id) not in by_id:
        raise ValueError(f"unknown scan {scan_id!r}; available: {sorted(by_id)}")
    scan = load_scan(by_id[str(scan_id)])
    hdris, textures = world_and_floor_files(cfg.hdri_dir, cfg.texture_dir)
    if int(cfg.views) < 1:
        raise ValueError(f"views must be >= 1, got {cfg.views}")
    lo, hi = cfg.distance
    if not 0.05 <= lo <= hi:
        raise ValueError(f"impossible distance range [{lo}, {hi}] (0.05 <= min <= max)")
    focal = 500.0 * int(cfg.width) / 480.0 if cfg.focal_px is None else float(cfg.focal_px)
    if focal <= 0:
        raise ValueError(f"focal_px must be > 0, got {cfg.focal_px}")
    spec = sample_scene_spec(sc, scan, hdris, textures, int(cfg.seed), int(cfg.views),
                             list(cfg.elevations_deg), (float(lo), float(hi)), focal,
                             side=str(cfg.side), pose_scale=float(cfg.pose_scale), sheet=cfg.sheet)
    # the TOC space the labels live in: reconstruction checks it against its own model
    spec["foot"]["model_digest"] = str(load_baked(by_id[str(scan_id)]).get("model_digest", ""))
    return spec


def ground_truth_mesh(spec: dict, scan) -> tuple[np.ndarray, np.ndarray]:
    """World-frame posed mesh of a spec: (V, 3) metres, (F, 3) outward winding."""
    P = np.asarray(spec["foot"]["placement"])
    verts = world_vertices(posed_vertices(scan, spec["foot"]["z_p"]), P)
    faces = scan.faces[:, ::-1] if np.linalg.det(P[:3, :3]) < 0 else scan.faces
    return verts, np.ascontiguousarray(faces)


def render_scene(spec: dict, out: Path, quiet: bool = True) -> Path:
    """Render every view of ``spec`` into the scene folder ``out`` (the layout of the module doc;
    built beside it and swapped in whole); returns ``out``."""
    out = Path(out)
    tmp = out.with_name(f".{out.name}.tmp{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    (tmp / "oracle").mkdir(parents=True)
    try:
        cams, images = [], []
        with Renderer(labels="pass", reset_every=10**9, quiet=quiet) as R:
            R.prepare(spec)
            scan = R.scan(spec["foot"]["scan_folder"])
            for view in tqdm(spec["cameras"], desc=f"scene -> {out}", unit="view"):
                maps = R.render_view(view, spec)
                cams.append(Camera.from_dict(view))
                images.append(display_srgb(maps["rgb"]))
                write_maps(tmp / "oracle" / f"{view['name']}.exr", {k: maps[k] for k in LABEL_MAPS},
                           float_normals=True)
        write_cameras(tmp, cams, images)
        save_mesh(tmp / "mesh.obj", *ground_truth_mesh(spec, scan))
        (tmp / "scene.json").write_text(json.dumps(spec, indent=1))
        replace_folder(tmp, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out


def is_complete(out: Path, spec: dict) -> bool:
    """Whether ``out`` already holds this exact scene (spec, cameras, mesh and every view)."""
    p = Path(out) / "scene.json"
    if not p.is_file():
        return False
    try:
        if json.loads(p.read_text()) != json.loads(json.dumps(spec)):
            return False
    except json.JSONDecodeError:
        return False
    names = [c["name"] for c in spec["cameras"]]
    return ((Path(out) / "cameras.json").is_file() and (Path(out) / "mesh.obj").is_file()
            and all((Path(out) / "rgb" / f"{n}.png").is_file() and (Path(out) / "oracle" / f"{n}.exr").is_file()
                    for n in names))


def make_scene(cfg: SceneConfig) -> str:
    """Render (or keep) the eval scene of ``cfg`` into ``cfg.out`` (the layout of
    :mod:`synth.scene`); the line that says what was done."""
    require_bpy()  # before the stand-ins' mesh processing (bpy/pymeshlab Embree clash)
    check_writable(Path(_path(cfg.out)).parent)  # before any work
    spec = scene_spec(cfg)
    spec["config"] = to_dict(cfg)  # the resolved SceneConfig tree
    out = Path(_path(cfg.out))
    if is_complete(out, spec):
        return f"scene {out} is up to date ({len(spec['cameras'])} views)"
    render_scene(spec, out)
    return f"done: {len(spec['cameras'])} views of {spec['foot']['scan']} in {out}"
