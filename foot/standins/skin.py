"""Procedural skin-albedo textures for the stand-in scans (tone, mottling, veins, freckles, nails)."""
from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFilter

#: base skin tones (sRGB 0-255), light to dark
SKIN_TONES = np.array([[236, 200, 178], [224, 176, 146], [198, 146, 112], [170, 118, 86],
                       [132, 88, 62], [96, 62, 44]], float)


def _smooth_noise(rng: np.random.Generator, size: int, scale: int) -> np.ndarray:
    """(size, size) smooth noise in about [-1, 1], features about size/scale texels wide."""
    coarse = rng.standard_normal((scale, scale))
    img = Image.fromarray(((coarse - coarse.min()) / np.ptp(coarse) * 255).astype(np.uint8))
    img = img.resize((size, size), Image.BICUBIC).filter(ImageFilter.GaussianBlur(size / scale / 3))
    a = np.asarray(img, float) / 127.5 - 1.0
    return a / max(np.abs(a).max(), 1e-6)


def skin_texture(rng: np.random.Generator, nail_uvs: np.ndarray, size: int = 1024,
                 base: np.ndarray | None = None) -> Image.Image:
    """A skin albedo texture: a base colour with mottling, veins, freckles and toenails.

    ``nail_uvs`` (N, 2) are texture coordinates (OBJ convention, v up) of toenail centres;
    ``base`` (size, size, 3) sRGB 0-255 is the base colour (e.g. FIND's colour head), else a
    random tone of :data:`SKIN_TONES`.
    """
    if base is None:
        base = SKIN_TONES[rng.integers(len(SKIN_TONES))] * rng.uniform(0.92, 1.08, 3)
    tone = np.asarray(base, float).reshape(-1, 3).mean(0)
    mottle = _smooth_noise(rng, size, 24)[..., None] * rng.uniform(6, 14)
    redness = _smooth_noise(rng, size, 8)[..., None] * np.array([10.0, -3.0, -3.0])
    img = Image.fromarray(np.clip(base + mottle + redness, 0, 255).astype(np.uint8))
    draw = ImageDraw.Draw(img, "RGBA")
    _veins(draw, rng, size, tone)
    _freckles(draw, rng, size, tone)
    for u, v in np.asarray(nail_uvs).reshape(-1, 2):
        _nail(draw, (u % 1.0) * size, (1.0 - v % 1.0) * size, size, rng)
    return img.filter(ImageFilter.GaussianBlur(0.8))


def _veins(draw: ImageDraw.ImageDraw, rng, size: int, tone: np.ndarray) -> None:
    colour = tuple(int(c) for c in np.clip(tone * np.array([0.75, 0.8, 1.05]), 0, 255)) + (70,)
    for _ in range(rng.integers(4, 9)):
        # the dorsum: the top chart of the box projection (left third, lower half of the image)
        x, y = rng.uniform(0.05 * size, 0.30 * size), rng.uniform(0.6 * size, 0.9 * size)
        heading = rng.uniform(0, 2 * np.pi)
        pts = []
        for _ in range(30):
            heading += rng.normal(0, 0.25)
            x, y = x + np.cos(heading) * size / 90, y + np.sin(heading) * size / 90
            pts.append((x, y))
        draw.line(pts, fill=colour, width=int(rng.integers(2, 5)))


def _freckles(draw: ImageDraw.ImageDraw, rng, size: int, tone: np.ndarray) -> None:
    n = int(rng.integers(0, 400))
    for x, y, r, a in zip(rng.uniform(0, size, n), rng.uniform(0, size, n),
                          rng.uniform(1, 3.5, n), rng.uniform(40, 120, n)):
        c = tuple(int(v) for v in tone * 0.6) + (int(a),)
        draw.ellipse([x - r, y - r, x + r, y + r], fill=c)


def _nail(draw: ImageDraw.ImageDraw, x: float, y: float, size: int, rng) -> None:
    r = size * rng.uniform(0.006, 0.009)
    draw.ellipse([x - r, y - 0.8 * r, x + r, y + 0.8 * r], fill=(238, 205, 200, 230),
                 outline=(200, 150, 140, 255))
