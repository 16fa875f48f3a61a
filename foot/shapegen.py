"""The project's own foot-shape generator, and the PCA shape space learned from it.

A shape is a smooth, anatomically named warp of the template's vertices: overall length and
width, ball and heel width, arch height, instep height, toe length, the big toe's length
relative to the second toe, hallux valgus angle, ankle girth, heel prominence. Each factor is
a standard normal number; :func:`warp` turns factors into vertex positions. Sampling many
warps and running PCA over the vertex displacements gives the model's shape basis, so
z_s ~ N(0, I) are plausible feet and z_s = 0 is the mean foot.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .template import TOES

FACTORS = ("length", "width", "ball_width", "heel_width", "arch", "instep", "toe_length",
           "hallux_length", "hallux_angle", "ankle_girth", "heel_back", "toe_spread")


@dataclass(frozen=True)
class ShapeSpaceConfig:
    """How the shape space is learned."""

    n_samples: int = 400
    """Number of generated feet the PCA sees."""
    n_components: int = 10
    """Dimension K of z_s (>= 8)."""
    seed: int = 20250301
    """Seed of the generator's samples (the space is deterministic given this)."""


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


def sample_factors(rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, len(FACTORS)) standard normal shape factors, clipped to +-3."""
    return np.clip(rng.standard_normal((n, len(FACTORS))), -3, 3)


def learn_shape_space(verts: np.ndarray, cfg: ShapeSpaceConfig = ShapeSpaceConfig()
                      ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """PCA over generated feet.

    Returns (mean (V, 3), basis (K, V, 3) scaled so z_s ~ N(0, I), explained variance ratio (K,)).
    """
    rng = np.random.default_rng(cfg.seed)
    feet = np.stack([warp(verts, f) for f in sample_factors(rng, cfg.n_samples)])
    disp = (feet - verts[None]).reshape(cfg.n_samples, -1)
    mean = disp.mean(0)
    _, s, vt = np.linalg.svd(disp - mean, full_matrices=False)
    std = s / np.sqrt(cfg.n_samples - 1)
    k = cfg.n_components
    basis = (vt[:k] * std[:k, None]).reshape(k, -1, 3)
    ratio = (s[:k] ** 2) / np.sum(s ** 2)
    return verts + mean.reshape(-1, 3), basis, ratio
