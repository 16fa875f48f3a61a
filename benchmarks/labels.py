"""Accuracy of Blender's labels against the CPU reference rasteriser (foot.geometry.raster).

    python -m benchmarks.labels                       # 4 samples, 160x120, both label modes
    python -m benchmarks.labels n=8 width=480 height=640 spp=4 toy=true

For each sample the posed foot (Blender's own deformed vertices) is ray cast at pixel
centres by :func:`foot.geometry.raster.render_labels` with the same camera; the table gives the
mask IoU, the fraction of interior pixels (mask eroded by 1 px) whose TOC error is
<= 0.002, the 99th percentile TOC error, and the median / 99th percentile normal error.
"""
from __future__ import annotations

import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.ndimage import binary_erosion

from foot.config import from_cli
from foot.errors import cli_errors
from foot.geometry.camera import Camera
from synth.blender import require_bpy  # no bpy at import: require_bpy imports it when called
from synth.config import RenderSettings, SynthConfig
from tests.helpers.toy import write_toy_scan


def metrics(maps, ref) -> dict:
    mb, mr = maps["mask"] > 0.5, ref["mask"] > 0.5
    both = mb & mr
    interior = binary_erosion(both, iterations=1)
    err = np.abs(maps["toc"] - ref["toc"]).max(-1)[interior]
    ang = np.degrees(np.arccos(np.clip((maps["normal"] * ref["normal"]).sum(-1)[both], -1, 1)))
    return {"iou": (both.sum() / max((mb | mr).sum(), 1)), "toc_ok": (err <= 0.002).mean(),
            "toc_p99": np.percentile(err, 99), "n_med": np.median(ang), "n_p99": np.percentile(ang, 99),
            "depth_max_mm": 1000 * np.abs(maps["depth"] - ref["depth"])[both].max()}


@dataclass(frozen=True)
class LabelsArgs:
    """The benchmark's arguments."""

    n: int = 4
    """Samples rendered per label mode."""
    width: int = 160
    """Image width, pixels."""
    height: int = 120
    """Image height, pixels."""
    spp: int = 4
    """Cycles samples per pixel."""
    toy: bool = False
    """Render a toy scan instead of the built-in stand-in scans."""
    seed: int = 0
    """Seed of the sampled scene specs."""


def main(argv=None) -> None:
    with cli_errors():
        args = from_cli(LabelsArgs, sys.argv[1:] if argv is None else argv, __doc__)

    require_bpy()  # first: bpy before anything loads pymeshlab (both bundle Embree)
    from foot.geometry.raster import render_labels  # noqa: PLC0415  (dispatch: trimesh, +0.5 s on --help)
    from synth.assets import load_scan, scan_folders  # noqa: PLC0415  (dispatch: PIL, OpenEXR, +0.06 s on --help)
    from synth.render import Renderer  # noqa: PLC0415  (dispatch: trimesh, +0.5 s on --help)
    from synth.spec import sample_spec  # noqa: PLC0415  (dispatch: torch, +2 s on --help)

    tmp = tempfile.TemporaryDirectory()
    folders = [str(write_toy_scan(Path(tmp.name) / "toy"))] if args.toy else scan_folders(None)
    scans = [load_scan(f) for f in folders]
    cfg = SynthConfig(render=RenderSettings(width=args.width, height=args.height, spp=args.spp, device="cpu"))
    print(f"Blender labels vs foot.geometry.raster, {args.width}x{args.height}, {args.spp} spp, n={args.n}")
    print(f"{'labels':8s} {'IoU':>7s} {'TOC<=.002':>10s} {'TOC p99':>9s} {'n med°':>7s} {'n p99°':>7s} {'depth mm':>9s}")
    for mode in ("pass", "single"):
        rows = []
        with Renderer(labels=mode) as r:
            for i in range(args.n):
                spec = sample_spec(cfg, scans, [], [], args.seed, i)
                maps = r.render(spec)
                verts, faces = r.foot_mesh(spec)
                scan = r.scan(spec["foot"]["scan_folder"])
                rows.append(metrics(maps, render_labels(verts, faces, scan.toc, Camera.from_dict(spec["camera"]))))
        m = {k: np.mean([row[k] for row in rows]) for k in rows[0]}
        worst_iou = min(row["iou"] for row in rows)
        print(f"{mode:8s} {m['iou']:7.4f} {m['toc_ok']:10.4f} {m['toc_p99']:9.5f} {m['n_med']:7.3f} "
              f"{m['n_p99']:7.2f} {m['depth_max_mm']:9.4f}   (worst IoU {worst_iou:.4f})")


if __name__ == "__main__":
    main()
