"""Blender pass channels -> the project's label maps (numpy only, no ``bpy``).

Blender 5.0 writes one multi-part EXR per render, read with :func:`foot.io.exr.read_exr` into
flat channels named ``ViewLayer.<pass>.<channel>``. Conversions:

* ``mask``: Object Index pass == foot index (binary, a pixel-centre test);
* ``toc``: the COLOR AOV's RGB divided by its alpha (the foot coverage of the pixel
  footprint), so silhouette pixels hold foot values only; exact pixel-centre values in the
  label pass (1 spp, point filter), a footprint average in a filtered render;
* ``normal``: world-space Normal pass -> OpenCV camera frame
  (:func:`foot.geometry.camera.normals_cv_from_blender_world`), renormalised;
* ``depth``: planar depth (+Z of the camera, metres), 0 off the foot (Blender writes 1e10);
* ``rgb``: the Combined pass, linear scene RGB.
"""
from __future__ import annotations

import numpy as np

from foot.geometry.camera import normals_cv_from_blender_world

LAYER = "ViewLayer"


def _get(ch: dict, name: str, source: str) -> np.ndarray:
    key = f"{LAYER}.{name}"
    if key not in ch:
        raise ValueError(f"{source}: Blender output lacks channel {key!r}; has {sorted(ch)[:12]}")
    return np.asarray(ch[key], dtype=np.float32)


def _stack(ch: dict, pass_name: str, comps: str, source: str) -> np.ndarray:
    return np.stack([_get(ch, f"{pass_name}.{c}", source) for c in comps], axis=-1)


def rgb_from_channels(ch: dict, source: str = "render") -> np.ndarray:
    """(H, W, 3) float32 linear RGB of the Combined pass; ValueError naming ``source`` when
    a channel is missing."""
    return _stack(ch, "Combined", "RGB", source)


def labels_from_channels(ch: dict, R: np.ndarray, foot_index: int = 1, aov: str = "TOC",
                         source: str = "render") -> dict[str, np.ndarray]:
    """Label maps from Blender channels.

    Args:
        ch: flat channels of one render (``foot.io.exr.read_exr`` of Blender's EXR).
        R: (3, 3) world-to-camera rotation (OpenCV) of the rendered camera.
        foot_index: Object Index of the foot.
        aov: name of the TOC AOV (RGBA: TOC times coverage, coverage).
        source: what the channels came from, for error messages.
    Returns:
        ``mask (H, W)`` 0/1, ``toc (H, W, 3)``, ``normal (H, W, 3)`` unit OpenCV camera frame,
        ``depth (H, W)`` metres; all float32 and 0 off the foot.
    Raises:
        ValueError naming ``source`` when a pass is missing.
    """
    index = _get(ch, "Object Index.X", source)
    toc_rgba = _stack(ch, aov, "RGBA", source)
    alpha = toc_rgba[..., 3]
    mask = (np.abs(index - foot_index) < 0.5) & (alpha > 1e-6)
    toc = np.where(mask[..., None], toc_rgba[..., :3] / np.maximum(alpha, 1e-6)[..., None], 0.0)
    n = normals_cv_from_blender_world(_stack(ch, "Normal", "XYZ", source), R)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    mask &= norm[..., 0] > 1e-6
    normal = np.where(mask[..., None], n / np.maximum(norm, 1e-12), 0.0)
    z = _get(ch, "Depth.Z", source)
    depth = np.where(mask & (z < 1e9), z, 0.0)
    return {"mask": mask.astype(np.float32), "toc": toc.astype(np.float32),
            "normal": normal.astype(np.float32), "depth": depth.astype(np.float32)}


def display_srgb(rgb_linear: np.ndarray) -> np.ndarray:
    """(H, W, 3) linear RGB -> uint8 display sRGB (Blender's 'Standard' view transform)."""
    x = np.clip(np.asarray(rgb_linear, dtype=np.float64), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return np.round(s * 255.0).astype(np.uint8)
