"""Tiny synthetic shards for the train tests (ellipsoid 'feet' ray-cast by foot.raster).

Each scan is an ellipsoid of its own proportions standing on the floor; its per-vertex TOC
is the vertex position normalised to the mesh's bounding box. A sample is one random view:
exact labels from :func:`foot.raster.render_labels`, a Lambert-shaded linear RGB foot on a
striped background. Also tests that these shards decode through the training stream.
"""
from __future__ import annotations

import json

import numpy as np
import torch
import trimesh

from foot.camera import Camera, intrinsics
from foot.exr import encode_maps
from foot.raster import render_labels
from foot.shards import shard_urls, write_shard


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


def test_shards_decode_through_the_val_stream(tmp_path):
    from train.config import AugConfig
    from train.data import StreamSpec, ValStream, list_scans
    urls = make_shards(tmp_path, n_per_scan=2, corrupt=1)
    assert list_scans(urls) == {"scan_00": 3, "scan_01": 2, "scan_02": 2}
    spec = StreamSpec(tuple(urls), (64, 48), AugConfig(), 2, 0)
    batches = list(ValStream(spec, 100))
    n = sum(b["image"].shape[0] for b in batches)
    assert n == 6 and sum(b["skipped"] for b in batches) == 1
    b = batches[0]
    assert b["image"].shape == (2, 3, 64, 48) and b["toc"].shape == (2, 3, 64, 48)
    v = b["valid"][:, 0]
    assert v.any() and torch.allclose(b["normal"].norm(dim=1)[v], torch.ones(()), atol=1e-4)
    assert float(b["toc"].permute(0, 2, 3, 1)[v].min()) >= 0 and float(b["toc"].max()) <= 1
    assert json.loads(json.dumps(b["key"]))  # keys are plain strings
