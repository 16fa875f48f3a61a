"""Pictures for the demo report: label maps as images, meshes with error colours, a colour bar.

Every function returns a Pillow image; :func:`png_data_uri` embeds one in HTML. Maps follow
:mod:`foot.io.exr` (``toc`` (H, W, 3) in [0, 1], ``normal`` (H, W, 3) unit OpenCV camera frame,
``mask`` (H, W) 0..1, ``rgb`` (H, W, 3) linear).
"""
from __future__ import annotations

import base64
import io

import numpy as np
from PIL import Image, ImageDraw

from foot.preview import colormap, view_camera
from foot.geometry.raster import render_labels
from foot.geometry.toc import SurfaceQuery


def png_data_uri(img: Image.Image) -> str:
    """``data:image/png;base64,...`` of a picture (PNG, optimised)."""
    buf = io.BytesIO()
    img.save(buf, format="PNG", optimize=True)
    return "data:image/png;base64," + base64.b64encode(buf.getvalue()).decode("ascii")


def fit_width(img: Image.Image, width: int) -> Image.Image:
    """Scale a picture to ``width`` pixels wide, keeping its aspect."""
    if img.width == width:
        return img
    h = max(1, round(img.height * width / img.width))
    return img.resize((width, h), Image.BILINEAR)


def linear_to_srgb(rgb: np.ndarray) -> np.ndarray:
    """Linear RGB (H, W, 3) float -> sRGB uint8 (the standard transfer curve, clipped)."""
    x = np.clip(np.nan_to_num(np.asarray(rgb, float)), 0.0, 1.0)
    s = np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055)
    return (s * 255 + 0.5).astype(np.uint8)


def toc_image(toc: np.ndarray) -> Image.Image:
    """TOC (H, W, 3) in [0, 1] shown as RGB (x red, y green, z blue); background black."""
    return Image.fromarray((np.clip(np.nan_to_num(toc), 0, 1) * 255 + 0.5).astype(np.uint8))


def normal_image(normal: np.ndarray, mask: np.ndarray | None = None) -> Image.Image:
    """Unit normals (H, W, 3) in the OpenCV camera frame as the usual normal-map colours.

    Shown as ``(n_x, -n_y, -n_z) / 2 + 1/2`` (right red, up green, towards the camera
    blue); pixels with ``mask < 0.5`` (or zero normals) are black.
    """
    n = np.nan_to_num(np.asarray(normal, float)) * np.array([1.0, -1.0, -1.0])
    img = np.clip(n * 0.5 + 0.5, 0, 1)
    off = np.linalg.norm(normal, axis=-1) < 1e-6
    if mask is not None:
        off |= np.asarray(mask) < 0.5
    img[off] = 0.0
    return Image.fromarray((img * 255 + 0.5).astype(np.uint8))


def gray_image(values: np.ndarray, vmax: float = 1.0) -> Image.Image:
    """(H, W) values in [0, vmax] as grey levels (clipped), an RGB picture W x H pixels."""
    v = np.clip(np.nan_to_num(np.asarray(values, float)) / max(vmax, 1e-12), 0, 1)
    return Image.fromarray((v * 255 + 0.5).astype(np.uint8), mode="L").convert("RGB")


def heat_image(values: np.ndarray, vmax: float, mask: np.ndarray | None = None) -> Image.Image:
    """(H, W) values on :func:`foot.preview.colormap`'s ramp over [0, vmax]; off-mask black."""
    v = np.nan_to_num(np.asarray(values, float))
    rgb = colormap(v.ravel(), vmax).reshape(*v.shape, 3)
    if mask is not None:
        rgb[np.asarray(mask) < 0.5] = 0
    return Image.fromarray(rgb)


def vertex_errors_mm(verts: np.ndarray, gt_verts: np.ndarray, gt_faces: np.ndarray) -> np.ndarray:
    """Distance (V,) in mm from each vertex (V, 3) metres to the ground-truth surface."""
    return SurfaceQuery(gt_verts, gt_faces).closest(np.asarray(verts, float))[3] * 1000.0


def shaded_view(verts: np.ndarray, faces: np.ndarray, camera, colors: np.ndarray | None = None,
                supersample: int = 2, background=(255, 255, 255)) -> Image.Image:
    """A mesh (verts (V, 3) world metres, faces (F, 3)) seen by ``camera`` (a
    :class:`foot.geometry.camera.Camera`), exact ray casts (:mod:`foot.geometry.raster`),
    smooth-shaded by a headlight; ``colors`` (V, 3) uint8 per vertex (grey when None);
    ``background`` RGB 0-255. An RGB picture of the camera's width x height pixels.

    Rendered at ``supersample`` times the camera's size and averaged down (anti-aliasing).
    """
    base = np.full((len(verts), 3), 200.0) if colors is None else np.asarray(colors, float)
    cam = camera.scaled(supersample) if supersample > 1 else camera
    m = render_labels(verts, faces, base / 255.0, cam)
    shade = np.abs(m["normal"][..., 2:3]) * 0.75 + 0.25  # |cos| to the viewing axis
    img = np.where(m["mask"][..., None] > 0.5, m["toc"] * shade * 255.0, np.asarray(background, float))
    pic = Image.fromarray(np.clip(img + 0.5, 0, 255).astype(np.uint8))
    return pic.resize((camera.width, camera.height), Image.BOX) if supersample > 1 else pic


def mesh_views(verts: np.ndarray, faces: np.ndarray, errors_mm: np.ndarray | None,
               vmax_mm: float, size: int, views=("top", "medial", "lateral")) -> Image.Image:
    """The mesh (verts (V, 3) metres, faces (F, 3)) from three sides (:data:`foot.preview.VIEWS`)
    side by side, coloured by ``errors_mm`` (V,) on [0, vmax_mm] (grey when None): an RGB
    picture ``size * len(views)`` x ``size`` pixels."""
    colors = None if errors_mm is None else colormap(errors_mm, vmax_mm)
    out = Image.new("RGB", (size * len(views), size), (255, 255, 255))
    for i, view in enumerate(views):
        out.paste(shaded_view(verts, faces, view_camera(verts, view, (size, size)), colors), (i * size, 0))
    return out


def colorbar(vmax: float, unit: str = "mm", width: int = 420, height: int = 46,
             ticks: int = 5) -> Image.Image:
    """A horizontal colour bar of :func:`foot.preview.colormap` over [0, vmax] with ``ticks``
    labels (the last with ``unit``), a ``width`` x ``height`` pixel RGB picture."""
    bar_h = height - 18
    ramp = colormap(np.linspace(0, vmax, width - 20), vmax)
    img = Image.new("RGB", (width, height), (255, 255, 255))
    img.paste(Image.fromarray(np.repeat(ramp[None], bar_h, axis=0)), (10, 0))
    draw = ImageDraw.Draw(img)
    for i in range(ticks):
        x = 10 + round(i * (width - 21) / (ticks - 1))
        draw.line([(x, bar_h), (x, bar_h + 3)], fill=(0, 0, 0))
        label = f"{vmax * i / (ticks - 1):g}" + (f" {unit}" if i == ticks - 1 else "")
        tw = draw.textlength(label)
        draw.text((min(max(0, x - tw / 2), width - tw), bar_h + 4), label, fill=(0, 0, 0))
    return img
