"""The command lines: ``python -m synth.dataset`` (determinism, kill + resume) and
``python -m synth.scene`` (a calibrated scene that the core's readers accept)."""
from __future__ import annotations

import json

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("bpy")

from foot.geometry.raster import render_labels  # noqa: E402
from foot.scene.folder import Scene  # noqa: E402
from foot.io.shards import complete_shards, iter_shard  # noqa: E402
from tests.helpers.toy import write_toy_scan  # noqa: E402

pytestmark = pytest.mark.blender
REPO = Path(__file__).resolve().parents[1]
TINY = ["width=64", "height=48", "spp=1", "workers=0", "threads=2"]


@pytest.fixture(scope="module")
def scans(tmp_path_factory):
    root = tmp_path_factory.mktemp("scans")
    write_toy_scan(root / "toy_a")
    write_toy_scan(root / "toy_b")
    return root


def _cmd(module, *args):
    return [sys.executable, "-m", module, *args]


def _env():
    return {**os.environ, "OMP_NUM_THREADS": "2", "OMP_WAIT_POLICY": "PASSIVE"}


def _run(module, *args, timeout=240):
    p = subprocess.run(_cmd(module, *args), cwd=REPO, env=_env(), capture_output=True, text=True,
                       timeout=timeout)
    assert p.returncode == 0, p.stderr[-2000:]
    return p


def _samples(out):
    got = {}
    for k in sorted(complete_shards(out)):
        for key, maps, label in iter_shard(Path(out) / f"shard-{k:06d}.tar"):
            assert key not in got, f"duplicate sample {key}"
            got[key] = (maps, label)
    return got


def test_killed_run_resumes_to_the_same_dataset(tmp_path, scans):
    args = ["n=6", "shard_size=3", "seed=4", f"scans={scans}", *TINY]
    a, b = tmp_path / "a", tmp_path / "b"
    _run("synth.dataset", f"out={a}", *args)
    # start b, kill it once the first sample of shard 0 is staged whole (its .exr, then its
    # .json label: killed between the two, the sample is rendered again and nothing resumes)
    proc = subprocess.Popen(_cmd("synth.dataset", f"out={b}", *args), cwd=REPO, env=_env(),
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    stage = b / ".partial" / "shard-000000"
    staged = lambda: [p for p in stage.glob("*.exr") if p.with_suffix(".json").is_file()]  # noqa: E731
    deadline = time.time() + 180
    while time.time() < deadline and not staged() and proc.poll() is None:
        time.sleep(0.05)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert len(complete_shards(b)) < 2, "the run was killed too late to test resuming"
    resumed = _run("synth.dataset", f"out={b}", *args)
    assert "already there" in resumed.stdout and not resumed.stdout.startswith("done: 6 rendered")
    sa, sb = _samples(a), _samples(b)
    assert sorted(sa) == sorted(sb) == [f"{i:08d}" for i in range(6)]
    for key in sa:
        (ma, la), (mb, lb) = sa[key], sb[key]
        assert la == lb  # identical JSON labels
        for m in ("mask", "toc", "normal", "depth"):
            np.testing.assert_array_equal(ma[m], mb[m])
    assert {la["foot"]["scan"] for _, la in sa.values()} <= {"toy_a", "toy_b"}
    assert not (b / ".partial").exists()


def test_other_configuration_in_the_same_folder_is_refused(tmp_path, scans):
    from tests.helpers.commands import dataset_cfg

    from synth.dataset_run import run

    out = tmp_path / "d"
    tiny = dict(width=16, height=16, spp=1, workers=0, threads=1, n=1, shard_size=1, scans=str(scans))
    assert run(dataset_cfg(out=str(out), seed=1, **tiny))["rendered"] == 1
    assert run(dataset_cfg(out=str(out), seed=1, **tiny))["skipped"] == 1
    with pytest.raises(SystemExit, match="another configuration"):
        run(dataset_cfg(out=str(out), seed=2, **tiny))


def test_bad_input_cli_message(tmp_path, scans):
    p = subprocess.run(_cmd("synth.dataset", f"out={tmp_path / 'o'}", f"scans={scans}",
                            f"hdri_dir={tmp_path / 'missing'}", *TINY), cwd=REPO, env=_env(),
                       capture_output=True, text=True, timeout=120)
    assert p.returncode != 0
    assert "HDRI folder not found" in p.stderr and "missing" in p.stderr
    assert "Traceback" not in p.stderr
    assert not (tmp_path / "o").exists()


def test_scene_cli_writes_a_calibrated_scene(tmp_path, scans):
    out = tmp_path / "scene"
    _run("synth.scene", f"out={out}", "views=3", "width=64", "height=48", "spp=1", "scan=toy_b",
         "seed=1", f"scans={scans}", "threads=2")
    sc = Scene(out)
    cams = sc.cameras()
    assert [c.name for c in cams] == ["0000", "0001", "0002"]
    verts, faces = sc.gt_mesh()
    assert abs(verts[:, 2].min()) < 1e-6  # sole on the floor
    from foot.geometry.raster import LabelScene
    from synth.props import occluder_meshes

    spec = json.loads((out / "scene.json").read_text())
    occluders = occluder_meshes(spec)  # the leg above the cut hides the cap, as in a photo
    assert spec["foot"]["leg"] is not None and occluders
    reference = LabelScene(verts, faces, np.zeros_like(verts), occluders, floor_z=None)
    for cam in cams:
        img = sc.image(cam.name)
        assert img.shape[:2] == (48, 64)
        oracle = sc.oracle(cam.name)
        ref = reference.labels(cam)
        mo, mr = oracle["mask"] > 0.5, ref["mask"] > 0.5
        assert mo.sum() > 20
        assert (mo & mr).sum() / (mo | mr).sum() >= 0.99
        both = mo & mr
        assert np.abs(oracle["depth"][both] - ref["depth"][both]).max() < 1e-4
    again = _run("synth.scene", f"out={out}", "views=3", "width=64", "height=48", "spp=1", "scan=toy_b",
                 "seed=1", f"scans={scans}", "threads=2")
    assert "up to date" in again.stdout


def test_bpy_after_pymeshlab_gets_an_explanation():
    """Blender and pymeshlab bundle Embree: bpy must come first; the error says so."""
    code = "import pymeshlab\nfrom synth.blender import require_bpy\nrequire_bpy()"
    p = subprocess.run([sys.executable, "-c", code], cwd=REPO, env=_env(), capture_output=True, text=True,
                       timeout=120)
    if p.returncode == 0:
        pytest.skip("this bpy/pymeshlab pair loads in either order")
    assert "cannot import bpy after pymeshlab" in p.stderr


def _children(pid: int) -> set[int]:
    """PIDs of all descendants of ``pid`` (from /proc)."""
    kids, todo = set(), [pid]
    while todo:
        p = todo.pop()
        for task in Path(f"/proc/{p}/task").glob("*"):
            try:
                found = {int(c) for c in (task / "children").read_text().split()}
            except OSError:
                continue
            todo.extend(found - kids)
            kids |= found
    return kids


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc")
def test_killing_the_launcher_stops_its_render_workers(tmp_path, scans):
    out = tmp_path / "k"
    proc = subprocess.Popen(_cmd("synth.dataset", f"out={out}", "n=40", "shard_size=10", f"scans={scans}",
                                 "width=64", "height=48", "spp=1", "workers=2", "threads=1"),
                            cwd=REPO, env=_env(), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 180
    while time.time() < deadline and not list((out / ".partial").glob("*/*.exr")) and proc.poll() is None:
        time.sleep(0.1)
    kids = _children(proc.pid)
    assert kids and proc.poll() is None, "the run ended before it could be stopped"
    proc.send_signal(signal.SIGTERM)
    proc.wait(timeout=60)
    deadline = time.time() + 30
    while time.time() < deadline and any(_alive(k) for k in kids):
        time.sleep(0.2)
    assert not [k for k in kids if _alive(k)], "render workers outlived the killed launcher"
    n_staged = len(list((out / ".partial").glob("*/*.exr")))
    time.sleep(2)
    assert len(list((out / ".partial").glob("*/*.exr"))) == n_staged  # nothing renders on


def test_scene_with_the_marker_board_shows_it_where_the_spec_puts_it(tmp_path, scans):
    """The printed ArUco frame rendered by Blender decodes (not mirrored) and its corners
    land where the board's geometry and the scene's cameras put them."""
    from foot.board import BOARDS
    from reconstruct.poses.scale import detect_markers

    out = tmp_path / "scene"
    _run("synth.scene", f"out={out}", "views=2", "width=360", "height=480", "spp=2", "scan=toy_b",
         "seed=2", f"scans={scans}", "threads=2", "sheet=aruco_a3")
    board = BOARDS["aruco_a3"]
    corners = np.asarray(json.loads((out / "scene.json").read_text())["sheet"]["corners"])
    centre, x = corners.mean(0), corners[1] - corners[0]
    x /= np.linalg.norm(x)
    y = np.cross([0.0, 0.0, 1.0], x)
    printed = board.corners()
    world = centre + printed[..., :1] * x + printed[..., 1:2] * y  # (M, 4, 3), Z = 0
    sc = Scene(out)
    for cam in sc.cameras():
        found = detect_markers(sc.image(cam.name), board)
        assert len(found) >= 4, f"view {cam.name}: {len(found)} markers"
        for i, uv in found.items():
            err = np.linalg.norm(cam.project(world[i])[0] - uv, axis=1).max()
            assert err < 2.5, (cam.name, i, err)  # about 1 px; a mirrored or shifted print is far off
