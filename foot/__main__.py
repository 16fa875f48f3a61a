"""``python -m foot``: the foot model (FIND), the stand-in scans, baking user scans.

  python -m foot model [--export-obj PATH] [--shape C1 C2 C3] [--side right|left]
  python -m foot scans [--cache DIR] [--ids 0 3 ...]
  python -m foot bake FOLDER [--side right|left]
  python -m foot preview MESH [--out PNG]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .errors import cli_errors


def _model_cmd(args) -> None:
    from .mesh_io import save_mesh
    from .model import default_model

    model = default_model()
    print(f"FIND: template {len(model.verts)} vertices, {len(model.faces)} faces; latents "
          f"{len(model.shape.mean)}-d shape, pose, texture; digest {model.digest}")
    if args.export_obj:
        v, f = model.posed(model.shape.latent(args.shape), side=args.side)
        save_mesh(args.export_obj, v, f)
        print(f"{args.side} foot at shape coefficients {args.shape} -> {args.export_obj}")


def _scans_cmd(args) -> None:
    from .scans import ensure_scans

    for folder in ensure_scans(args.cache, ids=args.ids):
        print(folder)


def _bake_cmd(args) -> None:
    import numpy as np

    from .model import default_model
    from .scans import bake

    out = bake(args.folder, default_model(), side=args.side)
    d = out["surface_dist"] * 1000
    print(f"baked {args.folder}: {len(d)} vertices, distance to the fitted FIND surface "
          f"median {np.median(d):.2f} mm, 95% {np.percentile(d, 95):.2f} mm")


def _preview_cmd(args) -> None:
    from .mesh_io import load_mesh
    from .preview import render_views

    v, f = load_mesh(args.mesh)
    out = args.out or str(Path(args.mesh).with_suffix(".png"))
    render_views(v, f, views=("top", "medial", "lateral", "front")).save(out)
    print(out)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m foot", description=__doc__.split("\n")[0])
    sub = p.add_subparsers(dest="cmd", required=True)
    m = sub.add_parser("model", help="describe the foot model (FIND); optionally export a foot mesh")
    m.add_argument("--export-obj", help="write a FIND foot (world frame, metres) to this OBJ/PLY")
    m.add_argument("--shape", type=float, nargs=3, default=[0.0, 0.0, 0.0],
                   help="shape coefficients along FIND's 3 published directions, in std (default 0 0 0)")
    m.add_argument("--side", choices=["right", "left"], default="right")
    s = sub.add_parser("scans", help="generate and bake the 8 stand-in scans (cached)")
    s.add_argument("--cache", default=None)
    s.add_argument("--ids", type=int, nargs="*", default=None, help="only these scan numbers (0-7)")
    b = sub.add_parser("bake", help="fit FIND to a scan folder (OBJ + texture) and bake TOC and skinning")
    b.add_argument("folder")
    b.add_argument("--side", choices=["right", "left"], default=None, help="default: meta.json or both")
    v = sub.add_parser("preview", help="PNG of a mesh from four sides")
    v.add_argument("mesh")
    v.add_argument("--out")
    args = p.parse_args(argv)
    with cli_errors():
        {"model": _model_cmd, "scans": _scans_cmd, "bake": _bake_cmd, "preview": _preview_cmd}[args.cmd](args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
