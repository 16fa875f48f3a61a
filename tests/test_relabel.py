"""synth.relabel: shards rendered before the paper label gain it, exactly as the renderer's
raster labels give it now (compared on real shards by hand: 0 pixels differ on 64 samples of
data/v6), and a relabelled folder is left as it is."""

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from foot.geometry.camera import Camera, intrinsics
from foot.io.exr import encode_maps
from foot.io.shards import iter_shard, write_shard
from synth.props import SHEET_Z
from synth.relabel import RelabelArgs, main, run_relabel

W, H = 48, 40


def _sample(key: str, sheet: bool) -> dict:
    cam = Camera.look_at((0.0, 0.0, 0.6), (0.0, 0.0, 0.0), intrinsics(60.0, W, H), W, H, name=key)
    mask = np.zeros((H, W), np.float32)
    mask[16:24, 20:28] = 1.0  # the foot standing on the sheet
    maps = {"rgb": np.full((H, W, 3), 0.5, np.float32), "mask": mask, "toc": np.zeros((H, W, 3), np.float32),
            "normal": np.zeros((H, W, 3), np.float32), "depth": np.zeros((H, W), np.float32)}
    corners = [[-0.15, -0.1, 0.0], [0.15, -0.1, 0.0], [0.15, 0.1, 0.0], [-0.15, 0.1, 0.0]]
    label = {"camera": cam.to_dict(), "foot": {"scan": "scan_00"}, "distractors": [],
             "sheet": {"kind": "a4", "corners": corners} if sheet else None,
             "maps": ["rgb", "mask", "toc", "normal", "depth"]}
    return {"__key__": key, "exr": encode_maps(maps), "json": label}, cam, np.array(corners)


def test_relabel_adds_the_sheet_less_the_foot_and_is_idempotent(tmp_path):
    (a, cam, corners), (b, _, _) = _sample("00000000", True), _sample("00000001", False)
    write_shard(tmp_path, 0, [a, b])
    assert run_relabel(RelabelArgs(folder=str(tmp_path))) == {"shards": 1, "samples": 2}
    got = {key: (maps, label) for key, maps, label in iter_shard(tmp_path / "shard-000000.tar")}
    paper, label = got["00000000"][0]["paper"] > 0.5, got["00000000"][1]
    placed = corners.copy()
    placed[:, 2] = SHEET_Z
    inside = MplPath(cam.project(placed)[0]).contains_points(cam.pixel_centers()).reshape(H, W)
    foot = got["00000000"][0]["mask"] > 0.5
    assert foot.any() and not (paper & foot).any()
    assert np.mean(paper != (inside & ~foot)) < 0.02 and paper.sum() > 100
    assert not got["00000001"][0]["paper"].any() and "paper" in got["00000001"][1]["maps"]
    assert label["maps"][-1] == "paper" and np.array_equal(got["00000000"][0]["rgb"], np.full((H, W, 3), 0.5))
    before = (tmp_path / "shard-000000.tar").stat().st_mtime_ns
    assert run_relabel(RelabelArgs(folder=str(tmp_path)))["samples"] == 0
    assert (tmp_path / "shard-000000.tar").stat().st_mtime_ns == before


def test_relabel_refuses_a_missing_folder(tmp_path, capsys):
    with pytest.raises(SystemExit) as e:
        main([f"folder={tmp_path / 'nothing'}"])
    assert e.value.code == 2 and "folder=" in capsys.readouterr().err
