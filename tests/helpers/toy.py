"""A small rigged scan folder made in a second, for tests, benchmarks and smoke runs.

It has the layout of :func:`foot.standins.scans.ensure_scans`' stand-ins (``mesh.obj`` + ``mesh.mtl``
+ ``texture.png`` + ``baked.npz`` + ``meta.json``) but skips the fit: the mesh is the mean FIND
foot on its coarse template (a left foot, ``level`` subdivisions), so its TOC, skinning weights
and skeleton are the model's own, exactly.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np


@dataclass(frozen=True)
class ToyScanConfig:
    """Attributes:
        level: subdivisions of FIND's 2000-face template (0: 2000 faces, 1: 8000).
        texture_size: texture side, pixels.
        seed: texture noise seed.
    """

    level: int = 1
    texture_size: int = 64
    seed: int = 0


def write_toy_scan(folder, cfg: ToyScanConfig = ToyScanConfig()) -> Path:
    """Write a toy scan folder (overwrites its files atomically) and return its path."""
    from PIL import Image  # noqa: PLC0415

    from foot.io.atomic import atomic_path  # noqa: PLC0415
    from foot.model.numpy_model import default_model  # noqa: PLC0415
    from foot.io.objfile import ObjMesh, write_obj  # noqa: PLC0415

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    model = default_model()
    v, f = model.posed(side=model.native_side, level=cfg.level)
    c = 0.5 * (v.min(0) + v.max(0))
    d = v - c
    uv = np.stack([(np.arctan2(d[:, 1], d[:, 0]) + np.pi) / (2 * np.pi),
                   1.0 - np.arccos(np.clip(d[:, 2] / np.linalg.norm(d, axis=1), -1, 1)) / np.pi], 1)
    rng = np.random.default_rng(cfg.seed)
    tex = np.clip(rng.normal((205, 150, 125), 18, (cfg.texture_size, cfg.texture_size, 3)), 0, 255)
    with atomic_path(folder / "texture.png", ".png") as tmp:
        Image.fromarray(tex.astype(np.uint8)).save(tmp)
    write_obj(folder / "mesh.obj", ObjMesh(v, f, uv, f, str(folder / "texture.png")))
    fit = {"z_s": model.shape.mean.tolist(), "z_p": model.pose.mean.tolist(), "r": [0.0] * 3, "s": 1.0,
           "t": [0.0] * 3, "side": model.native_side, "toy": asdict(cfg)}
    baked = {"toc": model.surface_toc(cfg.level), "weights": model.surface_weights(cfg.level),
             "joints": model.joints(), "parents": model.parents, "pose_map": model.pose_map,
             "pose_limits": model.pose_limits, "bone_names": np.array(model.bone_names),
             "fit_json": np.array(json.dumps(fit)), "model_digest": np.array(model.digest)}
    with atomic_path(folder / "baked.npz", ".npz") as tmp:
        np.savez(tmp, **baked)
    (folder / "meta.json").write_text(json.dumps({"side": model.native_side, "toy": True}))
    return folder
