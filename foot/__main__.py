"""``python -m foot COMMAND [key=value ...]``: the foot model (FIND), the stand-in scans, baking.

  python -m foot model [export_obj=PATH] [shape=[C1,C2,C3]] [side=right|left]
  python -m foot scans [cache=DIR] [ids=[0,3]] [out=JSON]
  python -m foot bake folder=DIR [side=right|left]
  python -m foot preview mesh=PATH [out=PNG]

``python -m foot COMMAND --help`` lists a command's keys and defaults.
"""
from __future__ import annotations

import statistics
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

from .config import from_cli
from .errors import cli_errors
from .io.atomic import write_json_atomic


@dataclass(frozen=True)
class ModelArgs:
    """export_obj: write a FIND foot (world frame, metres) to this OBJ/PLY; shape: coefficients
    along FIND's 3 published directions, in std; side: right | left."""
    export_obj: Optional[str] = None
    shape: tuple[float, float, float] = (0.0, 0.0, 0.0)
    side: str = "right"


@dataclass(frozen=True)
class ScansArgs:
    """cache: the cache folder (None: $FOCUS_CACHE or ./cache); ids: only these scan numbers (0-7);
    out: also write the model digest and the scan folders to this JSON file (the demo's assets)."""
    cache: Optional[str] = None
    ids: Optional[tuple[int, ...]] = None
    out: Optional[str] = None


@dataclass(frozen=True)
class BakeArgs:
    """folder: a scan folder (OBJ + texture); side: right | left (None: meta.json, else both tried)."""
    folder: Optional[str] = None
    side: Optional[str] = None

    def validate(self) -> None:
        if not self.folder:
            raise ValueError("folder=DIR is required (python -m foot bake --help)")


@dataclass(frozen=True)
class PreviewArgs:
    """mesh: an OBJ/PLY; out: the PNG (None: beside the mesh)."""
    mesh: Optional[str] = None
    out: Optional[str] = None

    def validate(self) -> None:
        if not self.mesh:
            raise ValueError("mesh=PATH is required (python -m foot preview --help)")


def _model_cmd(args: ModelArgs) -> None:
    from foot.io.mesh_io import save_mesh  # noqa: PLC0415  (dispatch: trimesh, +0.6 s on --help)
    from foot.model.numpy_model import default_model  # noqa: PLC0415  (dispatch: torch, +2 s on --help)

    model = default_model()
    print(f"FIND: template {len(model.verts)} vertices, {len(model.faces)} faces; latents "
          f"{len(model.shape.mean)}-d shape, pose, texture; digest {model.digest}")
    if args.export_obj:
        v, f = model.posed(model.shape.latent(list(args.shape)), side=args.side)
        save_mesh(args.export_obj, v, f)
        print(f"{args.side} foot at shape coefficients {list(args.shape)} -> {args.export_obj}")


def _scans_cmd(args: ScansArgs) -> None:
    from foot.model.numpy_model import default_model  # noqa: PLC0415  (dispatch: torch, +2 s on --help)
    from foot.standins.scans import ensure_scans  # noqa: PLC0415  (dispatch: torch, +2 s on --help)

    model = default_model()
    folders = [str(f) for f in ensure_scans(args.cache, model, ids=list(args.ids) if args.ids is not None else None)]
    for folder in folders:
        print(folder)
    if args.out:
        write_json_atomic(args.out, {"model_digest": model.digest, "scans": folders})
        print(f"model {model.digest}: {len(folders)} scans -> {args.out}")


def _bake_cmd(args: BakeArgs) -> None:
    from foot.model.numpy_model import default_model  # noqa: PLC0415  (dispatch: torch, +2 s on --help)
    from foot.standins.scans import bake  # noqa: PLC0415  (dispatch: torch, +2 s on --help)

    out = bake(args.folder, default_model(), side=args.side)
    d = [float(x) * 1000 for x in out["surface_dist"]]
    p95 = statistics.quantiles(d, n=20, method="inclusive")[-1] if len(d) > 1 else d[0]  # numpy's percentile
    print(f"baked {args.folder}: {len(d)} vertices, distance to the fitted FIND surface "
          f"median {statistics.median(d):.2f} mm, 95% {p95:.2f} mm")


def _preview_cmd(args: PreviewArgs) -> None:
    from foot.io.mesh_io import load_mesh  # noqa: PLC0415  (dispatch: trimesh, +0.6 s on --help)
    from .preview import render_views  # noqa: PLC0415  (dispatch: numpy, PIL, +0.09 s on --help)

    v, f = load_mesh(args.mesh)
    out = args.out or str(Path(args.mesh).with_suffix(".png"))
    render_views(v, f, views=("top", "medial", "lateral", "front")).save(out)
    print(out)


COMMANDS = {"model": (ModelArgs, _model_cmd), "scans": (ScansArgs, _scans_cmd),
            "bake": (BakeArgs, _bake_cmd), "preview": (PreviewArgs, _preview_cmd)}


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in COMMANDS:
        print(__doc__)
        return 0 if argv and argv[0] in ("-h", "--help") else 2
    cls, run = COMMANDS[argv[0]]
    with cli_errors():
        run(from_cli(cls, argv[1:], f"usage: python -m foot {argv[0]} [key=value ...]\n\n{cls.__doc__}"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
