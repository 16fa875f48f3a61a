"""The number-of-views plot of benchmarks.reconstruction (Pillow, no matplotlib needed)."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from foot.io.atomic import atomic_path


def plot(xs, curves, path: Path, size=(640, 420)) -> Path:
    """Line plot of chamfer (mm, log scale) against views, written atomically with Pillow."""
    W, H = size
    L, R, T, B = 70, 20, 30, 50
    img = Image.new("RGB", size, "white")
    d = ImageDraw.Draw(img)
    ys = np.log10(np.maximum(np.concatenate([np.asarray(c) for c in curves.values()]), 1e-4))
    y0, y1 = np.floor(ys.min()), np.ceil(ys.max()) + (ys.max() == np.ceil(ys.max()))
    px = lambda x: L + (x - min(xs)) / (max(xs) - min(xs)) * (W - L - R)
    py = lambda y: H - B - (np.log10(max(y, 1e-4)) - y0) / (y1 - y0) * (H - T - B)
    d.rectangle([L, T, W - R, H - B], outline="black")
    for e in np.arange(y0, y1 + 1):
        yy = H - B - (e - y0) / (y1 - y0) * (H - T - B)
        d.line([L, yy, W - R, yy], fill=(220, 220, 220))
        d.text((5, yy - 6), f"{10 ** e:g} mm", fill="black")
    for x in xs:
        d.text((px(x) - 6, H - B + 8), str(x), fill="black")
    d.text((W // 2 - 40, H - 20), "number of views", fill="black")
    d.text((L, 8), "chamfer mean (mm) vs views, oracle labels", fill="black")
    for (name, c), col in zip(curves.items(), [(200, 40, 40), (40, 80, 200)]):
        name = {"sfm": "FOCUS-SfM", "o": "FOCUS-O"}.get(name, name)
        pts = [(px(x), py(y)) for x, y in zip(xs, c)]
        d.line(pts, fill=col, width=3)
        for p in pts:
            d.ellipse([p[0] - 3, p[1] - 3, p[0] + 3, p[1] + 3], fill=col)
        d.text((pts[-1][0] - 60, pts[-1][1] - 16), name, fill=col)
    with atomic_path(path, ".png") as tmp:
        img.save(tmp, format="PNG")
    return path
