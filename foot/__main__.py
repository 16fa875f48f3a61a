"""``python -m foot``: build the foot model and the stand-in scans, bake user scans.

  python -m foot model [--cache DIR] [--export-obj PATH] [--template OBJ --out NPZ]
  python -m foot scans [--cache DIR] [--ids 0 3 ...]
  python -m foot bake FOLDER [--side right|left] [--cache DIR]
  python -m foot preview MESH [--out PNG]
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path


def _model_cmd(args) -> None:
    from .model import default_model, model_from_template_obj
    from .objfile import ObjMesh, write_obj

    if args.template:
        model = model_from_template_obj(args.template)
        out = Path(args.out or Path(args.template).with_suffix(".npz"))
        model.save(out)
        print(f"model with TOC space of {args.template} -> {out}")
    else:
        model = default_model(args.cache)
        print(f"built-in model: {len(model.verts)} vertices, {len(model.faces)} faces, "
              f"{model.n_shape} shape dims, digest {model.meta.get('digest')}")
    if args.export_obj:
        write_obj(args.export_obj, ObjMesh(model.verts, model.faces))
        print(f"template mesh -> {args.export_obj}")


def _scans_cmd(args) -> None:
    from .scans import ensure_scans

    for folder in ensure_scans(args.cache, ids=args.ids):
        print(folder)


def _bake_cmd(args) -> None:
    import numpy as np

    from .model import default_model
    from .scans import bake

    out = bake(args.folder, default_model(args.cache), side=args.side)
    d = out["surface_dist"] * 1000
    print(f"baked {args.folder}: {len(d)} vertices, distance to the fitted model "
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
    m = sub.add_parser("model", help="build (or load) the built-in model; or build one on a user template OBJ")
    m.add_argument("--cache", default=None, help="cache folder (default $FOCUS_CACHE or ./cache)")
    m.add_argument("--export-obj", help="write the template mesh as OBJ")
    m.add_argument("--template", help="user template OBJ (right foot, metres) defining the TOC space")
    m.add_argument("--out", help="output .npz for --template")
    s = sub.add_parser("scans", help="generate and bake the 8 stand-in scans (cached)")
    s.add_argument("--cache", default=None)
    s.add_argument("--ids", type=int, nargs="*", default=None, help="only these scan numbers (0-7)")
    b = sub.add_parser("bake", help="fit the model to a scan folder (OBJ + texture) and bake TOC")
    b.add_argument("folder")
    b.add_argument("--side", choices=["right", "left"], default=None, help="default: meta.json or auto")
    b.add_argument("--cache", default=None)
    v = sub.add_parser("preview", help="PNG of a mesh from four sides")
    v.add_argument("mesh")
    v.add_argument("--out")
    args = p.parse_args(argv)
    try:
        {"model": _model_cmd, "scans": _scans_cmd, "bake": _bake_cmd, "preview": _preview_cmd}[args.cmd](args)
    except (FileNotFoundError, ValueError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
