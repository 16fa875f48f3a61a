"""benchmarks.render's grid of samples (a PNG a person can judge): from the maps it renders
or from the shards of a dataset. ``benchmarks.render`` imports this module once its
arguments are parsed (numpy, Pillow, OpenEXR: +0.1 s on its ``--help``)."""
from __future__ import annotations

import numpy as np
from PIL import Image

from foot.io.shards import iter_shard, shard_urls
from synth.labels import display_srgb


def write_grid(maps: list[dict], path: str) -> None:
    """RGB of each sample above its mask-tinted TOC, in rows of 8 (a PNG a person can judge)."""
    tiles = []
    for m in maps:
        toc = (np.clip(m["toc"], 0, 1) * 255 * m["mask"][..., None]).astype(np.uint8)
        tiles.append(np.concatenate([display_srgb(m["rgb"]), toc], axis=0))
    rows = [np.concatenate(tiles[i:i + 8], axis=1) for i in range(0, len(tiles) - len(tiles) % 8 or 1, 8)]
    Image.fromarray(np.concatenate(rows, axis=0)).save(path)
    print(f"wrote {path}")


def grid_from_shards(folder: str, path: str, n: int = 16) -> None:
    """``write_grid`` of the first sample of each of the first ``n`` shards in ``folder``."""
    maps = []
    for url in shard_urls(folder)[:n]:
        _, m, _ = next(iter(iter_shard(url)))
        maps.append(m)
    write_grid(maps, path)
