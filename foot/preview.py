"""Quick shaded mesh pictures (PNG) for reports and for looking at results, no GPU needed.

Faces are drawn back to front with Pillow (painter's algorithm) under a headlight, coloured
by an optional per-vertex colour (for example an error colour map).
"""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from foot.geometry.camera import Camera, intrinsics

#: named views: (eye direction from the target, up)
VIEWS = {
    "top": ((0.0, 0.0, 1.0), (1.0, 0.0, 0.0)),
    "medial": ((0.0, 1.0, 0.25), (0.0, 0.0, 1.0)),
    "lateral": ((0.0, -1.0, 0.25), (0.0, 0.0, 1.0)),
    "front": ((1.0, -0.3, 0.5), (0.0, 0.0, 1.0)),
    "back": ((-1.0, 0.3, 0.5), (0.0, 0.0, 1.0)),
    "bottom": ((0.0, 0.0, -1.0), (1.0, 0.0, 0.0)),
}


def view_camera(verts: np.ndarray, view: str, size: tuple[int, int] = (320, 320)) -> Camera:
    """A camera that frames ``verts`` (N, 3) from one of :data:`VIEWS`."""
    direction, up = (np.asarray(a, dtype=float) for a in VIEWS[view])
    centre = 0.5 * (verts.min(0) + verts.max(0))
    radius = np.linalg.norm(verts - centre, axis=1).max()
    eye = centre + direction / np.linalg.norm(direction) * radius * 4.0
    w, h = size
    f = 0.5 * min(w, h) / (radius * 1.1 / (radius * 4.0))
    return Camera.look_at(eye, centre, intrinsics(f, w, h), w, h, up=up)


def colormap(values: np.ndarray, vmax: float, vmin: float = 0.0) -> np.ndarray:
    """Values (N,) -> (N, 3) uint8 on a blue-green-yellow-red ramp over [vmin, vmax]."""
    x = np.clip((np.asarray(values, float) - vmin) / max(vmax - vmin, 1e-12), 0, 1)
    stops = np.array([[48, 18, 160], [30, 150, 200], [90, 200, 90], [250, 220, 40], [220, 40, 30]], float)
    pos = x * (len(stops) - 1)
    i = np.minimum(pos.astype(int), len(stops) - 2)
    frac = (pos - i)[:, None]
    return (stops[i] * (1 - frac) + stops[i + 1] * frac).astype(np.uint8)


def render_mesh(verts: np.ndarray, faces: np.ndarray, camera: Camera,
                vertex_colors: np.ndarray | None = None,
                background=(255, 255, 255)) -> Image.Image:
    """Shaded picture of a mesh (verts (V, 3) metres, faces (F, 3)) seen by ``camera``."""
    uv, z = camera.project(verts)
    tri = verts[faces]
    n = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    n /= np.linalg.norm(n, axis=1, keepdims=True) + 1e-20
    view = camera.center - tri.mean(1)
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    shade = np.abs(np.sum(n * view, axis=1)) * 0.75 + 0.25
    base = np.full((len(faces), 3), 200.0) if vertex_colors is None else \
        np.asarray(vertex_colors, float)[faces].mean(1)
    colors = np.clip(base * shade[:, None], 0, 255).astype(np.uint8)
    order = np.argsort(-z[faces].mean(1))
    img = Image.new("RGB", (camera.width, camera.height), background)
    draw = ImageDraw.Draw(img)
    pix = uv[faces]
    for k in order:
        if np.all(z[faces[k]] > 0):
            draw.polygon([tuple(p) for p in pix[k]], fill=tuple(int(c) for c in colors[k]))
    return img


def render_views(verts: np.ndarray, faces: np.ndarray, views=("top", "medial", "lateral"),
                 vertex_colors: np.ndarray | None = None, size=(320, 320)) -> Image.Image:
    """Side-by-side pictures of a mesh from several named views."""
    tiles = [render_mesh(verts, faces, view_camera(verts, v, size), vertex_colors) for v in views]
    out = Image.new("RGB", (size[0] * len(tiles), size[1]), (255, 255, 255))
    for i, tile in enumerate(tiles):
        out.paste(tile, (i * size[0], 0))
    return out


def texture_vertex_colours(mesh, texture) -> np.ndarray:
    """(V, 3) uint8 colour of each vertex of an OBJ mesh (:class:`foot.io.objfile.ObjMesh` with
    UVs) looked up in its texture image (path), for previews."""
    tex = np.asarray(Image.open(texture).convert("RGB"))
    h, w = tex.shape[:2]
    uv = np.asarray(mesh.uv)[np.asarray(mesh.face_uv)]          # (F, 3, 2), v up
    col = np.zeros((len(mesh.verts), 3), np.uint8)
    rows = np.clip(((1.0 - uv[..., 1]) * h).astype(int), 0, h - 1)
    cols = np.clip((uv[..., 0] * w).astype(int), 0, w - 1)
    col[np.asarray(mesh.faces)] = tex[rows, cols]
    return col
