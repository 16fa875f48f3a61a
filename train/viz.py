"""PNG previews of predictions and labels (8-bit pictures for people; never data).

Colour codes: TOC xyz -> RGB; normal -> (n + 1) / 2 (black off the foot); TOC std and
normal uncertainty -> grey on a log scale from ``1e-3`` to ``0.3`` TOC units / 1..60 degrees;
mask -> grey.
"""
from __future__ import annotations


import numpy as np
from PIL import Image
from foot.io.atomic import atomic_path


def to_u8(x: np.ndarray) -> np.ndarray:
    """Float picture in [0, 1], (H, W) or (H, W, 3) -> uint8 (H, W, 3)."""
    x = np.clip(np.nan_to_num(np.asarray(x, dtype=np.float32)), 0, 1)
    if x.ndim == 2:
        x = np.repeat(x[..., None], 3, axis=2)
    return (x * 255 + 0.5).astype(np.uint8)


def log_grey(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """Positive values (H, W) -> [0, 1] on a log scale between lo and hi."""
    x = np.log(np.clip(x, lo, hi))
    return (x - np.log(lo)) / (np.log(hi) - np.log(lo))


def panels(image: np.ndarray, maps: dict[str, np.ndarray], mask: np.ndarray) -> list[np.ndarray]:
    """Preview panels of one view. image (H, W, 3) [0, 1]; maps with ``toc`` (H, W, 3),
    optional ``toc_std`` (H, W, 3), ``normal`` (H, W, 3), optional ``normal_unc`` (H, W)
    degrees; mask (H, W) 0..1 (values outside are drawn black)."""
    fg = (mask > 0.5)[..., None]
    out = [to_u8(image), to_u8(maps["toc"] * fg)]
    if "toc_std" in maps:
        out.append(to_u8(log_grey(maps["toc_std"].mean(-1), 1e-3, 0.3)))
    out.append(to_u8((maps["normal"] + 1) / 2 * fg))
    if "normal_unc" in maps:
        out.append(to_u8(log_grey(maps["normal_unc"], 1.0, 60.0)))
    out.append(to_u8(mask))
    return out


def grid(rows: list[list[np.ndarray]], pad: int = 2) -> np.ndarray:
    """Tile equally sized uint8 panels (H, W, 3): rows of columns -> one uint8 image."""
    h, w = rows[0][0].shape[:2]
    ncol = max(len(r) for r in rows)
    out = np.full((len(rows) * (h + pad) + pad, ncol * (w + pad) + pad, 3), 255, np.uint8)
    for i, r in enumerate(rows):
        for j, p in enumerate(r):
            y, x = pad + i * (h + pad), pad + j * (w + pad)
            out[y:y + h, x:x + w] = p
    return out


def save_png(path, img: np.ndarray) -> None:
    """Write a uint8 (H, W, 3) picture atomically."""
    with atomic_path(path) as tmp:
        Image.fromarray(img).save(tmp, format="PNG")
