"""Time foot.geometry.raster.render_labels at 480x640 on foot-sized ellipsoids of growing face count.

Usage: python -m benchmarks.raster [repeats=3]
Prints a table: faces, hit pixels, median seconds per image, million rays per second.
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass

import numpy as np
import trimesh

from foot.config import from_cli
from foot.errors import cli_errors
from foot.geometry.camera import Camera, intrinsics
from foot.geometry.raster import render_labels


def foot_ellipsoid(count: int) -> trimesh.Trimesh:
    """A 26 x 10 x 7 cm ellipsoid standing on Z = 0 with about 2 * count^2 faces."""
    m = trimesh.creation.uv_sphere(radius=1.0, count=[count, count])
    v = m.vertices * [0.13, 0.05, 0.035] + [0.13, 0.0, 0.035]
    return trimesh.Trimesh(v, m.faces, process=False)


def time_render(mesh: trimesh.Trimesh, cam: Camera, repeats: int) -> tuple[float, int]:
    times, hits = [], 0
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = render_labels(mesh.vertices, mesh.faces, mesh.vertices, cam)
        times.append(time.perf_counter() - t0)
        hits = int(out["mask"].sum())
    return float(np.median(times)), hits


@dataclass(frozen=True)
class RasterArgs:
    """The benchmark's arguments."""

    repeats: int = 3
    """Timed calls per mesh (the table shows their median)."""


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(RasterArgs, sys.argv[1:] if argv is None else argv, __doc__)
    w, h = 480, 640
    cam = Camera.look_at((0.30, -0.25, 0.30), (0.13, 0.0, 0.03), intrinsics(600.0, w, h), w, h)
    print(f"render_labels {w}x{h}, median of {args.repeats}")
    print(f"{'faces':>8} {'hit px':>8} {'s/image':>8} {'Mrays/s':>8}")
    for count in (50, 100, 158, 250):
        mesh = foot_ellipsoid(count)
        sec, hits = time_render(mesh, cam, args.repeats)
        print(f"{len(mesh.faces):>8} {hits:>8} {sec:>8.3f} {w * h / sec / 1e6:>8.2f}")


if __name__ == "__main__":
    main()
