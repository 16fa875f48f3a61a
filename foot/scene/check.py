"""Checking a scene folder: ``python -m foot.scene folder=DIR`` reads every camera, image,
oracle/pred EXR and the mesh of a scene (:class:`foot.scene.folder.Scene`) and lists the problems."""
from __future__ import annotations

import sys
from dataclasses import dataclass
from typing import Optional

from foot.config import from_cli
from foot.errors import cli_errors, error_line
from foot.scene.folder import Scene


def check_scene(scene: Scene) -> list[str]:
    """Every problem found reading all of a scene's views (empty list: the scene is sound)."""
    try:
        names = scene.names()
    except (ValueError, OSError) as e:
        return [str(e)]
    problems = []
    for name in names:
        for read in (scene.image, *[getattr(scene, k) for k in ("oracle", "pred") if scene.has(k, name)]):
            try:
                read(name)
            except (ValueError, OSError) as e:
                problems.append(str(e))
    try:
        scene.gt_mesh()
    except (ValueError, OSError) as e:
        problems.append(str(e))
    return problems


@dataclass(frozen=True)
class CheckArgs:
    """folder: the scene folder (cameras.json, Foot3D colmap.json or a COLMAP model);
    rescale_to_images: scale cameras to uniformly resized images instead of reporting it."""
    folder: Optional[str] = None
    rescale_to_images: bool = False

    def validate(self) -> None:
        if not self.folder:
            raise ValueError("folder=DIR is required (python -m foot.scene --help)")


def main(argv: list[str] | None = None) -> int:
    """CLI ``python -m foot.scene folder=DIR``: validate a scene folder (every camera, image,
    oracle/pred EXR and mesh.obj); exit status 1 when anything is wrong."""
    with cli_errors():
        args = from_cli(CheckArgs, sys.argv[1:] if argv is None else argv, main.__doc__)
    try:
        sc = Scene(args.folder, rescale_to_images=args.rescale_to_images)
    except (OSError, ValueError) as e:
        print(error_line(e))
        return 1
    problems = check_scene(sc)
    try:
        names = sc.names()
    except (ValueError, OSError):
        names = []
    counts = {k: sum(sc.has(k, v) for v in names) for k in ("oracle", "pred")}
    mesh = any((sc.folder / f).is_file() for f in ("mesh.obj", "mesh.ply"))
    print(f"{sc.folder}: layout {sc.layout}, {len(names)} views, {counts['oracle']} oracle, "
          f"{counts['pred']} pred, mesh {'yes' if mesh else 'no'}")
    for p in problems:
        print(f"  problem: {p}")
    return 1 if problems else 0
