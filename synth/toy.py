"""A small rigged scan folder made in a second, for tests, benchmarks and smoke runs.

It has the layout of :func:`foot.scans.ensure_scans`' stand-ins (``mesh.obj`` + ``mesh.mtl``
+ ``texture.png`` + ``baked.npz`` + ``meta.json``) but skips the model fit: the mesh is a
coarse procedural template (:func:`foot.template.build_template`), its TOC is the normalised
template box, and its skeleton/weights are the model's own (:mod:`foot.skeleton`).
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class ToyScanConfig:
    """Attributes:
        voxel: marching-cubes voxel, metres (coarse = fast).
        faces: face count after decimation.
        texture_size: texture side, pixels.
        seed: texture noise seed.
    """

    voxel: float = 0.004
    faces: int = 3000
    texture_size: int = 64
    seed: int = 0


def write_toy_scan(folder, cfg: ToyScanConfig = ToyScanConfig()) -> Path:
    """Write a toy scan folder (overwrites its files atomically) and return its path."""
    from PIL import Image  # noqa: PLC0415

    from foot import skeleton as sk  # noqa: PLC0415
    from foot.objfile import ObjMesh, write_obj  # noqa: PLC0415
    from foot.template import TemplateConfig, build_template  # noqa: PLC0415

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    v, f = build_template(TemplateConfig(voxel=cfg.voxel, faces=cfg.faces))
    c = 0.5 * (v.min(0) + v.max(0))
    d = v - c
    uv = np.stack([(np.arctan2(d[:, 1], d[:, 0]) + np.pi) / (2 * np.pi),
                   1.0 - np.arccos(np.clip(d[:, 2] / np.linalg.norm(d, axis=1), -1, 1)) / np.pi], 1)
    rng = np.random.default_rng(cfg.seed)
    tex = np.clip(rng.normal((205, 150, 125), 18, (cfg.texture_size, cfg.texture_size, 3)), 0, 255)
    tmp = folder / f".texture.tmp{os.getpid()}.png"
    Image.fromarray(tex.astype(np.uint8)).save(tmp)
    os.replace(tmp, folder / "texture.png")
    write_obj(folder / "mesh.obj", ObjMesh(v, f, uv, f, str(folder / "texture.png")))
    lo, hi = v.min(0), v.max(0)
    fit = {"z_s": [], "z_p": [0.0] * 5, "r": [0.0] * 3, "s": 1.0, "t": [0.0] * 3, "side": "right",
           "toy": asdict(cfg)}
    baked = {"toc": (v - lo) / (hi - lo), "weights": sk.skinning_weights(v), "joints": sk.rest_joints(),
             "parents": sk.PARENTS, "pose_map": sk.pose_map(), "pose_limits": sk.POSE_LIMITS,
             "bone_names": np.array(sk.BONE_NAMES), "fit_json": np.array(json.dumps(fit))}
    tmp = folder / f".baked.tmp{os.getpid()}.npz"
    np.savez(tmp, **baked)
    os.replace(tmp, folder / "baked.npz")
    (folder / "meta.json").write_text(json.dumps({"side": "right", "toy": True}))
    return folder
