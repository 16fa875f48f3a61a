"""FIND in the project: the published shape directions at +-2 std, and the 8 stand-in scans.

Prints a table of foot length / width / height along each direction and writes two PNGs:
``docs/find_directions.png`` (FIND at -2, 0, +2 std along each published shape direction,
top and medial views) and ``docs/standins.png`` (the 8 textured stand-in scans side by side).

    python -m benchmarks.find_model [out=docs]
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from foot.config import from_cli
from foot.errors import cli_errors
from foot.model.numpy_model import default_model
from foot.io.objfile import read_obj
from foot.preview import render_views, texture_vertex_colours
from foot.standins.scans import ensure_scans, load_scan


def _label(img: Image.Image, text: str) -> Image.Image:
    ImageDraw.Draw(img).text((8, 6), text, fill=(0, 0, 0))
    return img


def _grid(tiles: list[Image.Image], cols: int) -> Image.Image:
    w, h = tiles[0].size
    rows = (len(tiles) + cols - 1) // cols
    out = Image.new("RGB", (w * cols, h * rows), (255, 255, 255))
    for k, t in enumerate(tiles):
        out.paste(t, ((k % cols) * w, (k // cols) * h))
    return out


def directions(model, out: Path) -> None:
    print("| direction | c (std) | length mm | width mm | height mm |")
    print("|---|---|---|---|---|")
    tiles = []
    for d in range(3):
        for c in (-2.0, 0.0, 2.0):
            coef = np.zeros(3)
            coef[d] = c
            v, f = model.posed(model.shape.latent(coef), side="right")
            ext = np.ptp(v, axis=0) * 1000
            print(f"| shape {d + 1} | {c:+.0f} | {ext[0]:.1f} | {ext[1]:.1f} | {ext[2]:.1f} |")
            tiles.append(_label(render_views(v, f, views=("top", "medial"), size=(220, 220)),
                                f"shape dir {d + 1}, {c:+.0f} std"))
    _grid(tiles, 3).save(out / "find_directions.png")


def standins(model, out: Path) -> None:
    print("\n| scan | side | length mm | faces | FIND shape coefficients |")
    print("|---|---|---|---|---|")
    tiles = []
    for folder in ensure_scans(model=model):
        scan = load_scan(folder)
        v, f = scan.mesh.verts, scan.mesh.faces
        meta = __import__("json").loads((folder / "meta.json").read_text())
        print(f"| {folder.name} | {scan.side} | {np.ptp(v[:, 0]) * 1000:.1f} | {len(f)} | "
              f"{np.round(meta['find']['c_shape'], 2).tolist()} |")
        col = texture_vertex_colours(read_obj(folder / "mesh.obj"), scan.texture)
        tiles.append(_label(render_views(v, f, views=("top", "medial"), vertex_colors=col, size=(200, 200)),
                            f"{folder.name} ({scan.side})"))
    _grid(tiles, 4).save(out / "standins.png")


@dataclass(frozen=True)
class FindModelArgs:
    """The benchmark's arguments."""

    out: str = "docs"
    """Folder the two PNGs (find_directions.png, standins.png) are written to."""


def main(argv=None) -> None:
    with cli_errors():
        out = Path(from_cli(FindModelArgs, sys.argv[1:] if argv is None else argv, __doc__).out)
    out.mkdir(parents=True, exist_ok=True)
    model = default_model()
    directions(model, out)
    standins(model, out)
    print(f"\nwrote {out / 'find_directions.png'} and {out / 'standins.png'}")


if __name__ == "__main__":
    main()
