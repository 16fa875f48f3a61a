"""Add the ``paper`` label to shards rendered before the renderer made it:
``python -m synth.relabel folder=data/v5``.

For every sample whose label lists no ``paper`` map, the sheet of its spec (none: all 0) is
ray-cast with the leg, trouser and clutter of the spec as occluders
(:func:`foot.geometry.raster.sheet_seen`), and the foot's own label mask is taken away (the
foot stands on the paper; above the template's cut the leg is an occluder already). The
result is what the renderer's raster labels give today, from the spec alone (no Blender, no
posing). Each shard is rewritten whole and atomically (tar, then its index, the same keys);
a shard whose samples all have the map is left as it is, so a stopped run resumes.
"""
from __future__ import annotations

import json
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from foot.config import from_cli
from foot.errors import cli_errors
from foot.geometry.raster import sheet_seen
from foot.io.exr import encode_maps, read_maps
from foot.io.shards import complete_shards, iter_members, read_index, shard_name, write_shard
from synth.props import occluder_meshes, sheet_corners

USAGE = "python -m synth.relabel folder=DIR: add the paper label to the shards of DIR that lack it"


@dataclass(frozen=True)
class RelabelArgs:
    """folder: a ``synth.dataset`` output folder (its complete shards are relabelled)."""

    folder: str = ""

    def validate(self) -> None:
        """Raise ValueError naming ``folder`` when it is not a folder; returns None."""
        if not self.folder or not Path(self.folder).is_dir():
            raise ValueError(f"folder={self.folder!r}: not a folder of shards")


def paper_of(label: dict, mask: np.ndarray) -> np.ndarray:
    """(H, W) float32 paper label of one sample from its ``label`` (the spec with its
    ``camera``) and its foot ``mask`` (H, W) coverage: where the sheet is seen first, less
    the foot."""
    corners = sheet_corners(label.get("sheet"))
    if corners is None:
        return np.zeros(mask.shape, np.float32)
    return sheet_seen(label["camera"], corners, occluder_meshes(label)) * (mask < 0.5)


def relabel_shard(tar_path: Path) -> int:
    """Rewrite one shard with the paper label on every sample that lacks it; returns how
    many samples gained it (0: the shard is left untouched)."""
    samples, added = [], 0
    for key, m in iter_members(tar_path):
        label = json.loads(m["json"])
        if "paper" not in label.get("maps", []):
            maps = read_maps(m["exr"])
            maps["paper"] = paper_of(label, maps["mask"])
            m["exr"] = encode_maps(maps)
            label["maps"] = [*label.get("maps", []), "paper"]
            added += 1
        samples.append({"__key__": key, "exr": m["exr"], "json": label})
    if added:
        index = read_index(tar_path)
        write_shard(tar_path.parent, index["index"], samples, index.get("failed", []))
    return added


def run_relabel(args: RelabelArgs) -> dict:
    """Relabel every complete shard of ``args.folder``; returns ``{"shards": n, "samples": n}``
    (samples that gained the label)."""
    shards = complete_shards(args.folder)
    added = 0
    for index in tqdm(sorted(shards), desc=f"relabel {args.folder}", unit="shard"):
        added += relabel_shard(Path(args.folder) / shard_name(index))
    return {"shards": len(shards), "samples": added}


def main(argv: list[str] | None = None) -> None:
    """``python -m synth.relabel folder=DIR``."""
    with cli_errors():
        args = from_cli(RelabelArgs, sys.argv[1:] if argv is None else argv, USAGE)
        done = run_relabel(args)
    print(f"{args.folder}: {done['samples']} samples of {done['shards']} shards given the paper label")


if __name__ == "__main__":
    main()
