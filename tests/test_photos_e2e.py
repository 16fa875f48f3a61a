"""pipeline.photos end to end on rendered photos of a held-out scan, cameras withheld (slow tier)."""
from __future__ import annotations

import json
import shutil
import subprocess
import sys

import numpy as np
import pytest

from foot.resources import SHIPPED_PREDICTOR

pytestmark = [pytest.mark.slow, pytest.mark.blender]


@pytest.mark.skipif(not SHIPPED_PREDICTOR.is_file(), reason="no shipped checkpoint")
def test_photos_of_a_held_out_foot_register_and_measure(tmp_path, cache_dir):
    pytest.importorskip("bpy")
    from foot.scene import Scene
    from test_poses import pose_errors

    scene = tmp_path / "scene"
    subprocess.run([sys.executable, "-m", "synth.scene", f"out={scene}", "views=12", "width=480", "height=640",
                    "spp=8", "scan=scan_07", "seed=3", f"cache_dir={cache_dir}"], check=True, capture_output=True)
    photos = tmp_path / "photos"
    shutil.copytree(scene / "rgb", photos)
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "pipeline.photos", f"images={photos}", f"out={out}"],
                       capture_output=True, text=True, timeout=1200)
    assert r.returncode == 0, r.stderr[-2000:]
    summary = json.loads((out / "photos.json").read_text())
    truth = {c.name: c for c in Scene(scene).cameras()}
    got = Scene(out).cameras()
    assert len(got) >= 9, summary["registered"]
    rot, centre, s = pose_errors(got, [truth[c.name] for c in got])
    assert rot <= 1.0 and centre <= 5.0, (rot, centre)  # issue target with predicted TOC
    true_len = json.loads(subprocess.run(
        [sys.executable, "-m", "reconstruct.measure", f"mesh={scene / 'mesh.obj'}", f"out={tmp_path / 'm'}"],
        check=True, capture_output=True, text=True) and (tmp_path / "m" / "measurements.json").read_text())["length_mm"]
    assert abs(summary["length_mm"] / true_len - 1) < 0.12  # the mean foot's scale: about 7 %
    for name in ("foot.ply", "foot.stl", "measurements.csv", "index.html", "sparse/0/cameras.txt"):
        assert (out / name).is_file(), name
    assert np.isfinite(summary["sizes"]["EU"])

