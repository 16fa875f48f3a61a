"""Draw a foot's measurement landmarks on a PNG: a top view and a side view (Pillow only).

The mesh is drawn by painter's algorithm (triangles facing the viewer, far to near, grey
by the cosine to the viewer; the inside of the leg, seen
through the cut, in brown) in the foot frame of :func:`reconstruct.measure.measure`:
top view u (heel to toe, left to right) by w (medial up for a right foot), side view u by
height, seen from the medial side (the arch).
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from foot.geometry.mesh import cut_below, face_normals
from foot.io.atomic import atomic_path


@dataclass(frozen=True)
class DrawSettings:
    """Layout of the landmark image."""

    px_per_mm: float = 2.5
    margin: int = 30
    legend_height: int = 70


def draw_landmarks(verts, faces, m, path, settings: DrawSettings = DrawSettings()) -> Path:
    """Write the landmark PNG of mesh ``verts (V, 3)``, ``faces (F, 3)`` (metres) for the
    :class:`~reconstruct.measure.Measurements` ``m``; atomic; returns the path."""
    v, f = cut_below(np.asarray(verts, float), np.asarray(faces), m.settings.cut)
    axis = np.asarray(m.axis[:2])
    left = np.array([-axis[1], axis[0]])
    heel = np.asarray(m.landmarks["heel"])
    to_uwz = lambda p: np.stack([(p[:, :2] - heel[:2]) @ axis, (p[:, :2] - heel[:2]) @ left,  # noqa: E731
                                 p[:, 2]], axis=1)
    uwz = to_uwz(v)
    lms = {k: to_uwz(np.asarray([p]))[0] for k, p in m.landmarks.items()}
    s, mg = settings.px_per_mm * 1000.0, settings.margin
    lo, hi = uwz.min(axis=0), uwz.max(axis=0)
    width = int((hi[0] - lo[0]) * s) + 2 * mg
    top_h, side_h = int((hi[1] - lo[1]) * s) + 2 * mg, int(hi[2] * s) + 2 * mg
    img = Image.new("RGB", (width, top_h + side_h + settings.legend_height), "white")
    draw = ImageDraw.Draw(img)
    top = lambda p: (mg + (p[0] - lo[0]) * s, mg + (hi[1] - p[1]) * s)  # noqa: E731
    side = lambda p: (mg + (p[0] - lo[0]) * s, top_h + mg + (hi[2] - p[2]) * s)  # noqa: E731
    normals = face_normals(v, f)
    n_uwz = np.stack([normals[:, :2] @ axis, normals[:, :2] @ left, normals[:, 2]], axis=1)
    medial = np.array([1.0, 1.0 if m.side == "right" else -1.0, 1.0])  # side view: medial side
    _draw_mesh(draw, uwz, f, n_uwz, view=2, to_px=top)
    _draw_mesh(draw, uwz * medial, f, n_uwz * medial, view=1,
               to_px=lambda p: side(p * medial))
    _draw_top_landmarks(draw, lms, top)
    _draw_side_landmarks(draw, lms, side, lo, hi)
    _draw_legend(draw, m, top_h + side_h + 5)
    return _save_atomic(img, Path(path))


def _draw_mesh(draw, uwz, f, n_uwz, view: int, to_px) -> None:
    """Triangles seen along -axis ``view`` (1: w, 2: z), far to near, grey by the cosine;
    inner sides (seen through the cut at the top) darker and brown."""
    depth = uwz[f][:, :, view].mean(axis=1)
    for k in np.argsort(depth):
        c = n_uwz[k, view]
        fill = (int(90 + 150 * c),) * 3 if c > 0 else (int(90 - 50 * c), 70, 50)
        draw.polygon([to_px(uwz[i]) for i in f[k]], fill=fill)


def _dot(draw, xy, colour, r: int = 5) -> None:
    draw.ellipse([xy[0] - r, xy[1] - r, xy[0] + r, xy[1] + r], fill=colour, outline="black")


def _draw_top_landmarks(draw, lms: dict, top) -> None:
    heel, toe = lms["heel"], lms["toe"]
    y = top(np.array([0.0, min(p[1] for p in lms.values()), 0.0]))[1] + 12
    draw.line([(top(heel)[0], y), (top(toe)[0], y)], fill=(200, 0, 0), width=3)
    for name, colour in (("ball", (0, 90, 220)), ("heel", (0, 160, 60))):
        a, b = top(lms[f"{name}_medial"]), top(lms[f"{name}_lateral"])
        draw.line([a, b], fill=colour, width=3)
        _dot(draw, a, colour)
        _dot(draw, b, colour)
    _dot(draw, top(heel), (200, 0, 0))
    _dot(draw, top(toe), (200, 0, 0))
    _dot(draw, top(lms["instep"]), (230, 140, 0))
    _dot(draw, top(lms["arch"]), (150, 0, 180))


def _draw_side_landmarks(draw, lms: dict, side, lo, hi) -> None:
    draw.line([side(np.array([lo[0], 0.0, 0.0])), side(np.array([hi[0], 0.0, 0.0]))],
              fill="black", width=2)  # the floor
    for name, colour in (("instep", (230, 140, 0)), ("arch", (150, 0, 180))):
        p = lms[name]
        draw.line([side(p), side(np.array([p[0], p[1], 0.0]))], fill=colour, width=3)
        _dot(draw, side(p), colour)
    _dot(draw, side(lms["heel"]), (200, 0, 0))
    _dot(draw, side(lms["toe"]), (200, 0, 0))


def _draw_legend(draw, m, y0: int) -> None:
    rows = [(f"length {m.length_mm:.1f} mm", (200, 0, 0)),
            (f"ball width {m.ball_width_mm:.1f} mm, girth {m.ball_girth_mm:.1f} mm", (0, 90, 220)),
            (f"heel width {m.heel_width_mm:.1f} mm", (0, 160, 60)),
            (f"instep height {m.instep_height_mm:.1f} mm", (230, 140, 0)),
            (f"arch height {m.arch_height_mm:.1f} mm   ({m.side} foot, {m.side_source})",
             (150, 0, 180))]
    for k, (text, colour) in enumerate(rows):
        col, row = divmod(k, 3)
        draw.text((10 + 330 * col, y0 + 20 * row), text, fill=colour)


def _save_atomic(img: Image.Image, path: Path) -> Path:
    with atomic_path(path, ".png") as tmp:
        img.save(tmp, format="PNG")
    return path
