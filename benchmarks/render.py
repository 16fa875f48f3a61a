"""Rendering cost of synth: s/image, CPU-s/image, overhead outside Cycles, RSS over many samples.

    python -m benchmarks.render                  # 200 samples as synth.dataset renders them by default
    python -m benchmarks.render n=20 spp=4 labels=single
    python -m benchmarks.render toy=true n=50    # a 1.5k-vertex toy scan instead of the stand-ins
    python -m benchmarks.render grid_from=DIR grid=docs/synth_samples.png   # a grid of shards, no render

"Cycles" time is the time spent inside Blender's render operator (scene sync, path tracing,
denoising, EXR write) for the beauty and the label pass; "overhead" is everything else per
image (spec sampling, scene edits, EXR decode, label conversion, EXR encode for the shard).
RSS is the resident memory of this process (Blender runs in it) after each sample.
"""
from __future__ import annotations

import functools
import resource
import statistics
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

from foot.config import from_cli, from_dict
from foot.config_hydra import compose
from foot.errors import cli_errors
from synth.command_config import cli_defaults
from synth.config import Appearance, CameraShell, RenderSettings, SynthConfig


@functools.lru_cache(maxsize=1)
def dataset_defaults() -> dict:
    """What ``python -m synth.dataset`` renders with no arguments (dataclasses + YAML)."""
    return compose("dataset", cli_defaults())


def rss_mb() -> float:
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def cpu_s() -> float:
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def _dataset(key: str):
    """A default that is ``python -m synth.dataset``'s own."""
    return field(default_factory=lambda: dataset_defaults()[key])


@dataclass(frozen=True)
class RenderBenchArgs:
    """The benchmark's arguments (width, height, spp, labels, reset_every default to what
    ``python -m synth.dataset`` renders with)."""

    n: int = 200
    """Samples to render (RSS is tracked over them)."""
    width: int = _dataset("width")
    """Image width, pixels."""
    height: int = _dataset("height")
    """Image height, pixels."""
    spp: int = _dataset("spp")
    """Cycles samples per pixel."""
    labels: str = _dataset("labels")
    """How the label maps are made: raster (ray-cast from the posed geometry), pass (a
    Blender label pass) or single (from the beauty render)."""
    threads: int = 0
    """Cycles threads (0 = all cores)."""
    device: str = "cpu"
    """Cycles device: cpu, gpu or auto."""
    reset_every: int = _dataset("reset_every")
    """Reset Blender every this many samples (flat memory)."""
    scans: Optional[str] = None
    """Folder of scan folders (None: the built-in stand-in scans)."""
    toy: bool = False
    """Render a toy scan (fast, no stand-in build)."""
    seed: int = 0
    """Seed of the sampled scene specs."""
    views_per_scene: Optional[int] = None
    """Cameras per scene setup (None: synth.dataset's camera config)."""
    sky: bool = False
    """Procedural sky instead of the built-in HDRIs."""
    grid: Optional[str] = None
    """Write a PNG grid of the first 16 samples here."""
    grid_from: Optional[str] = None
    """Shard folder: write the grid (grid=, default docs/synth_samples.png) from 16 of its
    samples (one per shard) and stop, rendering nothing."""

    def validate(self) -> None:
        if self.labels not in ("raster", "pass", "single"):
            raise ValueError(f"labels must be raster, pass or single, got {self.labels!r}")
        if self.device not in ("cpu", "gpu", "auto"):
            raise ValueError(f"device must be cpu, gpu or auto, got {self.device!r}")


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(RenderBenchArgs, sys.argv[1:] if argv is None else argv, __doc__)
    from ._render_grid import grid_from_shards, write_grid  # noqa: PLC0415  (dispatch: numpy, PIL, OpenEXR, +0.1 s on --help)

    if args.grid_from:
        return grid_from_shards(args.grid_from, args.grid or "docs/synth_samples.png")
    from synth.blender import require_bpy  # noqa: PLC0415  (dispatch: numpy, +0.1 s on --help)

    require_bpy()  # first: bpy before anything loads pymeshlab (both bundle Embree)
    from foot.io.exr import encode_maps  # noqa: PLC0415  (dispatch: numpy, OpenEXR, +0.1 s on --help)
    from synth.assets import load_scan, scan_folders, world_and_floor_files  # noqa: PLC0415  (dispatch: numpy, PIL, +0.1 s on --help)
    from synth.jobs import LABEL_MAPS  # noqa: PLC0415  (dispatch: numpy, tqdm, +0.1 s on --help)
    from synth.render import Renderer  # noqa: PLC0415  (dispatch: trimesh, +0.5 s on --help)
    from synth.spec import sample_spec  # noqa: PLC0415  (dispatch: torch, +2 s on --help)
    from tests.helpers.toy import write_toy_scan  # noqa: PLC0415  (dispatch: numpy, +0.1 s on --help)

    d = dataset_defaults()
    render = from_dict(RenderSettings, {**d["render"], "width": args.width, "height": args.height,
                                           "spp": args.spp, "device": args.device, "threads": args.threads})
    camera = dict(d["camera"])
    if args.views_per_scene is not None:
        camera["views_per_scene"] = args.views_per_scene
    cfg = SynthConfig(camera=from_dict(CameraShell, camera), appearance=from_dict(Appearance, d["appearance"]),
                      render=render)
    hdris, textures = world_and_floor_files("sky" if args.sky else None, None)
    tmp = tempfile.TemporaryDirectory()
    folders = [str(write_toy_scan(Path(tmp.name) / "toy"))] if args.toy else scan_folders(args.scans)
    scans = [load_scan(f) for f in folders]
    rows, rss, grid = [], [], []
    with Renderer(labels=args.labels, reset_every=args.reset_every) as r:
        for i in range(args.n):
            w0, c0 = time.perf_counter(), cpu_s()
            spec = sample_spec(cfg, scans, hdris, textures, args.seed, i)
            maps = r.render(spec)
            encode_maps({k: maps[k] for k in LABEL_MAPS})
            wall, cpu = time.perf_counter() - w0, cpu_s() - c0
            cyc = r.timings["beauty_s"] + r.timings.get("label_s", 0.0)
            rows.append((wall, cpu, cyc, r.timings.get("label_s", 0.0)))
            rss.append(rss_mb())
            if args.grid and len(grid) < 16:
                grid.append(maps)
            print(f"\r{i + 1}/{args.n}  {wall:.2f} s  {cpu:.2f} CPU-s  RSS {rss[-1]:.0f} MB", end="", flush=True)
    print()
    if args.grid:
        write_grid(grid, args.grid)
    steady = rows[1:] if len(rows) > 1 else rows  # the first sample pays for scene/rig setup
    med = lambda k: statistics.median(x[k] for x in steady)  # noqa: E731
    wall, cpu, cyc, lab = med(0), med(1), med(2), med(3)
    warm = rss[min(len(rss) - 1, 4)]
    print(f"\nsynth render benchmark: {args.width}x{args.height}, {args.spp} spp, labels={args.labels}, "
          f"{len(scans)} scan(s), device={r.device}, n={args.n}")
    print(f"{'metric':44s} {'value':>12s}")
    for name, val in [("wall s / image (median)", f"{wall:.2f}"),
                      ("CPU s / image (median, all threads)", f"{cpu:.2f}"),
                      ("CPU s / image (mean, scene setups included)", f"{statistics.mean(x[1] for x in steady):.2f}"),
                      ("first image s (scene + rig setup)", f"{rows[0][0]:.2f}"),
                      ("Cycles render operator s / image", f"{cyc:.2f}"),
                      ("  of which label pass s / image", f"{lab:.2f}"),
                      ("overhead outside Cycles s / image", f"{wall - cyc:.3f}"),
                      ("overhead outside Cycles %", f"{100 * (wall - cyc) / wall:.1f}"),
                      ("label pass % of wall", f"{100 * lab / wall:.1f}"),
                      ("RSS MB after 5 samples", f"{warm:.0f}"),
                      (f"RSS MB after {args.n} samples", f"{rss[-1]:.0f}"),
                      ("RSS MB max", f"{max(rss):.0f}"),
                      ("RSS growth after warm-up %", f"{100 * (rss[-1] - warm) / warm:+.1f}")]:
        print(f"{name:44s} {val:>12s}")


if __name__ == "__main__":
    main()
