"""Out-of-model test feet: the procedural template (:mod:`foot.standins.template`) under named warps.

These feet are not FIND's: they test fits, baking and reconstruction on shapes the model did
not generate. A shape is a smooth, anatomically named warp of the procedural template's
vertices: overall length and width, ball and heel width, arch height, instep height, toe
length, the big toe's length relative to the second toe, hallux valgus angle, ankle girth,
heel prominence. Each factor is a standard normal number; :func:`warp` turns factors into
vertex positions. The procedural foot is a right foot (big toe at +y), heel near x = 0.
"""
from __future__ import annotations

import numpy as np

from foot.standins.template import TOES, TemplateConfig, build_template

FACTORS = ("length", "width", "ball_width", "heel_width", "arch", "instep", "toe_length",
           "hallux_length", "hallux_angle", "ankle_girth", "heel_back", "toe_spread")


def _bump(x: np.ndarray, centre: float, width: float) -> np.ndarray:
    return np.exp(-((x - centre) / width) ** 2)


def _sig(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-x))


def _rotate_z(p: np.ndarray, pivot: np.ndarray, angle: np.ndarray) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    d = p - pivot
    return np.stack([pivot[0] + c * d[:, 0] - s * d[:, 1], pivot[1] + s * d[:, 0] + c * d[:, 1], p[:, 2]], 1)


def warp(verts: np.ndarray, f: np.ndarray) -> np.ndarray:
    """Warp template vertices (V, 3) by shape factors f (len(FACTORS),); returns (V, 3)."""
    f = dict(zip(FACTORS, np.asarray(f, float)))
    p = verts.copy()
    x, y, z = p.T
    toe_zone = _sig((x - 0.19) / 0.008)
    # toes first, while they still sit at their template positions
    hallux = _bump(y, 0.03, 0.012) * toe_zone
    p = _rotate_z(p, np.array(TOES[0][1]), 0.06 * f["hallux_angle"] * hallux) * hallux[:, None] \
        + p * (1 - hallux[:, None])
    p[:, 0] += (0.006 * f["toe_length"] + 0.004 * f["hallux_length"] * hallux) * toe_zone * (x - 0.19) / 0.05
    p[:, 1] *= 1 + 0.12 * f["toe_spread"] * toe_zone * np.clip((x - 0.19) / 0.06, 0, 1)
    # widths
    p[:, 1] *= 1 + 0.06 * f["width"] + 0.05 * f["ball_width"] * _bump(x, 0.175, 0.035) \
        + 0.06 * f["heel_width"] * _bump(x, 0.045, 0.035) * (1 - _sig((z - 0.07) / 0.01))
    # heights (scaling z about the floor keeps the sole down)
    arch = _bump(x, 0.11, 0.035) * _sig((y - 0.02) / 0.006) * _bump(z, 0.0, 0.02)
    p[:, 2] += 0.0045 * f["arch"] * arch * (z > 1e-4)
    p[:, 2] *= 1 + 0.07 * f["instep"] * _bump(x, 0.12, 0.05) * (1 - _sig((z - 0.09) / 0.01))
    # ankle and leg girth about the leg axis
    leg = _sig((z - 0.075) / 0.01)
    axis = np.array([0.057, 0.0])
    p[:, :2] = axis + (p[:, :2] - axis) * (1 + 0.07 * f["ankle_girth"] * leg)[:, None]
    p[:, 0] -= 0.004 * f["heel_back"] * _sig((0.035 - x) / 0.01) * (1 - leg)
    # overall length last (about the heel)
    p[:, 0] *= 1 + 0.055 * f["length"]
    return p


def raise_arch(verts: np.ndarray, lift: float, centre: float = 0.115, length: float = 0.035,
               height: float = 0.05) -> np.ndarray:
    """A high medial arch (pes cavus) on template vertices (V, 3), metres, heel near x = 0,
    big toe at +y: the underside of the midfoot is pushed up by
    ``lift * exp(-((x - centre) / length)^2) * sigmoid((y - 0.004) / 0.006) * (1 - z / height)^2``
    (zero above ``height``), so the medial edge lifts by up to about ``0.85 lift`` while the
    lateral column, heel and ball stay on the floor and the dorsum does not move. Monotonic in
    z (no folds) for ``lift < height / 2``. Returns (V, 3)."""
    if not 0.0 <= lift < height / 2:
        raise ValueError(f"raise_arch: lift must be in [0, {height / 2}) m, got {lift}")
    p = verts.copy()
    x, y, z = p.T
    fall = np.clip(1.0 - z / height, 0.0, 1.0) ** 2
    p[:, 2] += lift * _bump(x, centre, length) * _sig((y - 0.004) / 0.006) * fall
    return p


def sample_factors(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, len(FACTORS)) standard normal shape factors, clipped to +-3."""
    return np.clip(rng.standard_normal((n, len(FACTORS))), -3, 3)


def out_of_model_foot(factors=None, side: str = "right", voxel: float = 0.002,
                      faces: int = 20000, arch_lift: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """A procedural (non-FIND) foot: (verts (V, 3) metres, world frame, sole on z = 0;
    faces (F, 3) outward). ``factors`` (len(FACTORS),) standard normal, None = the template;
    ``arch_lift`` > 0 (metres) raises the medial arch further (:func:`raise_arch`)."""
    v, f = build_template(TemplateConfig(voxel=voxel, faces=faces))
    if factors is not None:
        v = warp(v, np.asarray(factors, float))
    if arch_lift > 0:
        v = raise_arch(v, arch_lift)
    v[:, 2] -= v[:, 2].min()
    if side == "left":
        return v * np.array([1.0, -1.0, 1.0]), f[:, ::-1].copy()
    if side != "right":
        raise ValueError(f"side must be 'right' or 'left', got {side!r}")
    return v, f
