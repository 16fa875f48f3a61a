"""Exact synthetic inputs for tests and benchmarks: ring cameras and ray-cast label views.

Labels are rendered with :func:`foot.geometry.raster.render_labels` (exact ray casts at pixel
centres, barycentric TOC and smooth normals).
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np

from foot.geometry.camera import Camera, intrinsics

from reconstruct.views import View


def ring_cameras(n: int, target=(0.12, 0.0, 0.04), radius: float = 0.45,
                 elevations=(25.0, 50.0), f: float = 560.0, width: int = 480,
                 height: int = 640, phase: float = 0.0) -> list[Camera]:
    """``n`` cameras on a ring around ``target`` (metres), azimuths evenly spread, elevations
    (degrees) alternating through ``elevations``; portrait phone-like intrinsics (pixels)."""
    K = intrinsics(f, width, height)
    cams = []
    for k in range(n):
        az = 2 * np.pi * k / n + phase
        el = np.deg2rad(elevations[k % len(elevations)])
        eye = np.asarray(target) + radius * np.array([np.cos(az) * np.cos(el),
                                                      np.sin(az) * np.cos(el), np.sin(el)])
        cams.append(Camera.look_at(eye, target, K, width, height, name=f"{k:04d}"))
    return cams


def ellipsoid(radii=(0.12, 0.045, 0.04), subdivisions: int = 5):
    """A foot-sized ellipsoid standing on Z = 0: verts (V, 3), faces (F, 3), TOC (V, 3).

    The TOC is the bounding-box-normalised position, so it is injective on the surface.
    """
    import trimesh

    s = trimesh.creation.icosphere(subdivisions=subdivisions)
    v = np.asarray(s.vertices) * np.asarray(radii) + np.array([radii[0], 0.0, radii[2]])
    lo, hi = v.min(0), v.max(0)
    return v, np.asarray(s.faces), (v - lo) / (hi - lo)


def label_views(verts: np.ndarray, faces: np.ndarray, vertex_toc: np.ndarray,
                cameras: list[Camera]) -> list[View]:
    """Exact per-pixel labels of a mesh (world frame, metres) in every camera."""
    from foot.geometry.raster import render_labels

    views = []
    for cam in cameras:
        m = render_labels(verts, faces, vertex_toc, cam)
        views.append(View(camera=cam, mask=np.asarray(m["mask"]) > 0.5,
                          toc=np.asarray(m["toc"], np.float32),
                          normal=np.asarray(m["normal"], np.float32)))
    return views


def label_maps(verts, faces, vertex_toc, cameras: list[Camera]) -> list[dict]:
    """As :func:`label_views` but the raw EXR maps (mask, toc, normal, depth) per camera."""
    from foot.geometry.raster import render_labels

    out = []
    for cam in cameras:
        m = render_labels(verts, faces, vertex_toc, cam)
        out.append({k: np.asarray(m[k], np.float32) for k in ("mask", "toc", "normal", "depth")})
    return out


def write_scene(folder, verts, faces, vertex_toc, cameras: list[Camera], gt_mesh: bool = True):
    """A project-layout scene folder from exact labels: cameras.json, oracle/NAME.exr
    (mask, toc, normal, depth) and, with ``gt_mesh``, mesh.obj. Returns the folder."""
    from pathlib import Path

    from foot.io import mesh_io
    from foot.scene.folder import Scene
    from foot.scene.cameras import write_cameras

    folder = Path(folder)
    write_cameras(folder, cameras)
    scene = Scene(folder)
    for cam, maps in zip(cameras, label_maps(verts, faces, vertex_toc, cameras)):
        scene.write_maps("oracle", cam.name, maps, float_normals=True)
    if gt_mesh:
        mesh_io.save_mesh(folder / "mesh.obj", verts, faces)
    return folder


def add_noise(views, rng, toc_std=(0.0005, 0.004), normal_deg: float = 4.0):
    """Heteroscedastic TOC noise: per-pixel std drawn log-uniformly in ``toc_std`` (TOC units),
    larger towards the silhouette; the true std is supplied as ``toc_std``. Normals get
    isotropic noise of about ``normal_deg`` degrees."""
    out = []
    lo, hi = np.log(toc_std[0]), np.log(toc_std[1])
    for v in views:
        grazing = 1.0 - np.abs(v.normal[..., 2])
        u = np.clip(0.5 * rng.random(v.mask.shape) + 0.5 * grazing, 0, 1)
        std = np.exp(lo + (hi - lo) * u)[..., None].repeat(3, -1).astype(np.float32)
        toc = np.clip(v.toc + rng.normal(size=v.toc.shape) * std, 0, 1) * v.mask[..., None]
        n = v.normal + rng.normal(0, np.deg2rad(normal_deg) / np.sqrt(2), v.normal.shape)
        n /= np.linalg.norm(n, axis=-1, keepdims=True)
        out.append(replace(v, toc=toc.astype(np.float32), normal=n.astype(np.float32),
                           toc_std=np.where(v.mask[..., None], std, 0).astype(np.float32)))
    return out


def rotation_deg(Ra, Rb) -> float:
    """Angle (degrees) of the rotation between ``Ra`` and ``Rb``."""
    return float(np.degrees(np.arccos(np.clip((np.trace(Ra @ Rb.T) - 1) / 2, -1, 1))))


def write_coarse_predictions(folder, cameras, rng, std: float = 0.06, offset: float = 0.04) -> dict:
    """``pred/NAME.exr`` of a :func:`write_scene` folder: its oracle maps with the TOC made
    coarse (per-pixel noise ``std`` plus one offset per view of ``offset``, TOC units, as
    today's predictions are). Returns name -> the (H, W) bool foot mask."""
    from pathlib import Path

    from foot.io.exr import read_maps
    from foot.scene.folder import Scene

    scene, masks = Scene(folder), {}
    for c in cameras:
        maps = read_maps(Path(folder) / "oracle" / f"{c.name}.exr")
        coarse = maps["toc"] + rng.normal(0, std, maps["toc"].shape) + rng.normal(0, offset, 3)
        scene.write_maps("pred", c.name, {**maps, "toc": np.clip(coarse, 0, 1).astype(np.float32)},
                         float_normals=True)
        m = maps["mask"]
        masks[c.name] = (m[..., 0] if m.ndim == 3 else m) > 0.5
    return masks


def floor_frame_errors(got: dict, truth: list) -> dict:
    """Metric-frame errors of recovered cameras ``got`` (name -> Camera) against ``truth``,
    without any alignment: ``pair`` (max relative error of camera-to-camera distances),
    ``height_m`` (max camera height error) and ``tilt_deg`` (max angle between the floor
    normals each camera sees, blind to the heading about Z)."""
    C = np.array([got[c.name].center for c in truth])
    T = np.array([c.center for c in truth])
    pair = lambda X: np.linalg.norm(X[:, None] - X[None], axis=-1)[np.triu_indices(len(X), 1)]  # noqa: E731
    tilt = [np.degrees(np.arccos(np.clip(got[c.name].R[:, 2] @ c.R[:, 2], -1, 1))) for c in truth]
    return {"pair": float(np.abs(pair(C) / pair(T) - 1).max()),
            "height_m": float(np.abs(C[:, 2] - T[:, 2]).max()), "tilt_deg": float(max(tilt))}
