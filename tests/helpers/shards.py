"""Tiny synthetic shards for the train tests (ellipsoid 'feet' ray-cast by foot.geometry.raster).

Each scan is an ellipsoid of its own proportions standing on the floor; its per-vertex TOC
is the vertex position normalised to the mesh's bounding box. A sample is one random view:
exact labels from :func:`foot.geometry.raster.render_labels`, a Lambert-shaded linear RGB foot on a
striped background (tests/test_train_loop.py checks that they decode through the training stream).
"""
from __future__ import annotations

import json

import numpy as np
import trimesh

from foot.geometry.camera import Camera, intrinsics
from foot.io.exr import encode_maps
from foot.geometry.raster import render_labels
from foot.io.shards import shard_urls, write_shard


def ellipsoid(radii) -> tuple[np.ndarray, np.ndarray]:
    """(V, 3) verts, (F, 3) faces of an ellipsoid resting on z = 0, metres."""
    m = trimesh.creation.icosphere(subdivisions=3)
    v = m.vertices * np.asarray(radii)
    v[:, 2] += radii[2]
    return v, np.asarray(m.faces)


def render_sample(verts, faces, rng: np.random.Generator, width: int, height: int) -> dict:
    """Maps (rgb, mask, toc, normal, depth) and the camera of one random view."""
    lo, hi = verts.min(0), verts.max(0)
    toc = (verts - lo) / (hi - lo)
    az, el = rng.uniform(0, 2 * np.pi), rng.uniform(0.3, 1.2)
    dist = rng.uniform(0.45, 0.6)
    target = (lo + hi) / 2
    eye = target + dist * np.array([np.cos(az) * np.cos(el), np.sin(az) * np.cos(el), np.sin(el)])
    cam = Camera.look_at(eye, target, intrinsics(1.4 * width, width, height), width, height)
    lab = render_labels(verts, faces, toc, cam)
    light = np.array([0.3, -0.5, -0.8]) / np.linalg.norm([0.3, -0.5, -0.8])
    shade = np.clip(-(lab["normal"] @ light), 0, 1)[..., None] * 0.7 + 0.15
    skin = np.array([0.8, 0.55, 0.45]) * shade
    jj = np.arange(width)[None, :, None]
    bg = 0.1 + 0.3 * ((jj // 6 + rng.integers(2)) % 2) * np.array([[[0.4, 0.6, 0.9]]])
    m = lab["mask"][..., None]
    rgb = m * skin + (1 - m) * np.broadcast_to(bg, skin.shape)
    maps = {"rgb": rgb.astype(np.float32), "mask": lab["mask"], "toc": lab["toc"],
            "normal": lab["normal"], "depth": lab["depth"]}
    return {"maps": maps, "camera": cam}


SCANS = {"scan_00": (0.12, 0.05, 0.045), "scan_01": (0.13, 0.045, 0.05), "scan_02": (0.11, 0.055, 0.04)}


def make_shards(out_dir, n_per_scan: int = 4, width: int = 60, height: int = 80, seed: int = 0,
                samples_per_shard: int = 4, corrupt: int = 0) -> list[str]:
    """Write shards of ``n_per_scan`` views of each of :data:`SCANS`; ``corrupt`` extra samples
    carry garbage EXR bytes. Returns the shard paths."""
    rng = np.random.default_rng(seed)
    samples = []
    for scan, radii in SCANS.items():
        v, f = ellipsoid(radii)
        for k in range(n_per_scan):
            s = render_sample(v, f, rng, width, height)
            cam = s["camera"]
            label = {"id": f"{scan}_{k:03d}", "scan_id": scan, "footedness": "right",
                     "K": cam.K.tolist(), "R": cam.R.tolist(), "t": cam.t.tolist(),
                     "width": width, "height": height}
            samples.append({"__key__": label["id"], "exr": encode_maps(s["maps"]), "json": label})
    for k in range(corrupt):
        pos = int(rng.integers(len(samples)))
        samples.insert(pos, {"__key__": f"bad_{k:03d}", "exr": b"not an exr at all",
                             "json": {"id": f"bad_{k}", "scan_id": "scan_00"}})
    for i in range(0, len(samples), samples_per_shard):
        write_shard(out_dir, i // samples_per_shard, samples[i:i + samples_per_shard])
    return shard_urls(out_dir)


def tiny_checkpoint(root) -> str:
    """A predictor trained 2 steps on tiny shards under ``root``: the path of its last.ckpt."""
    from train.loop import train_from_dict

    make_shards(root / "shards", n_per_scan=2)
    train_from_dict({"data": str(root / "shards"), "out": str(root / "run"), "steps": 2,
                     "width": 48, "height": 64, "batch_size": 2, "workers": 0, "device": "cpu",
                     "model": {"widths": [8, 16, 32]}, "toc_box_m": [0.27, 0.11, 0.15]})
    return str(root / "run" / "last.ckpt")
