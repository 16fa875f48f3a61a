"""pipeline.photos as a process: it owns its out= (staged, swapped in whole, marked), reports a
step's own error in one line, and leaves no child running when it is stopped or killed.

The steps are the quick stand-ins of tests/helpers/fake_photo_steps.py; the photos command
around them is the real one.
"""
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
from PIL import Image

from tests.helpers.procs import alive, default_signals, live
from pipeline.photos_out import MARKER, check_out, is_stale, staging_path

ROOT = Path(__file__).resolve().parents[1]


def photos_dir(folder: Path, n: int, landscape: tuple = ()) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        shape = (60, 80, 3) if i in landscape else (80, 60, 3)
        Image.fromarray(np.full(shape, 30 * i, np.uint8)).save(folder / f"{i:02d}.jpg")
    return folder


def start(images: Path, out: Path, **env) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "tests.helpers.fake_photo_steps", "photos", f"images={images}",
                             f"out={out}"], cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "FAKE_STEP_S": "0.1", **env}, start_new_session=True,
                            preexec_fn=default_signals)


def run(images: Path, out: Path, **env) -> subprocess.CompletedProcess:
    p = start(images, out, **env)
    stdout, stderr = p.communicate(timeout=240)
    return subprocess.CompletedProcess(p.args, p.returncode, stdout, stderr)


def wait_for(cond, timeout: float = 60.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout:
        if cond():
            return True
        time.sleep(0.05)
    return False


def consistent(out: Path) -> bool:
    """Whether out= is one whole run: its photos, copies, predictions and page agree."""
    s = json.loads((out / "photos.json").read_text())
    rgb = sorted(p.stem for p in (out / "rgb").glob("*.png"))
    pred = sorted(p.stem for p in (out / "pred").glob("*.exr"))
    page = (out / "index.html").read_text()
    return rgb == sorted(s["photos"]) == pred and f"from {len(rgb)} photos" in page and (out / MARKER).is_file()


def test_a_rerun_with_fewer_photos_sees_none_of_the_old_ones(tmp_path):
    out = tmp_path / "out"
    assert run(photos_dir(tmp_path / "eight", 8), out).returncode == 0
    assert consistent(out) and len(json.loads((out / "photos.json").read_text())["photos"]) == 8
    r = run(photos_dir(tmp_path / "four", 4), out)
    assert r.returncode == 0, r.stderr
    s = json.loads((out / "photos.json").read_text())
    assert consistent(out) and len(s["photos"]) == len(s["registered"]) == 4
    assert s["page"] == str(out / "index.html")
    assert not list(tmp_path.glob(".out.*"))  # no staging or failure folder left


def test_a_failed_step_keeps_the_previous_result_and_says_its_own_error(tmp_path):
    out, images = tmp_path / "out", photos_dir(tmp_path / "img", 4)
    assert run(images, out).returncode == 0
    before = (out / "photos.json").read_bytes()
    r = run(photos_dir(tmp_path / "img3", 3), out, FAKE_FAIL="poses")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1, r.stderr
    assert lines[0].startswith("error: the photos' camera poses could not be recovered: poses failed on purpose")
    assert lines[0].count("error:") == 1 and "exit status" not in lines[0]
    log = Path(lines[0].split("(log: ")[1].rstrip(")"))
    assert log.is_file() and "failed on purpose" in log.read_text()
    assert (out / "photos.json").read_bytes() == before and consistent(out)
    r = run(images, out, FAKE_CRASH="reconstruct")  # a raw traceback in a step: its last line only
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert "reconstruct failed: IndexError: index 5 is out of bounds" in r.stderr
    r = run(images, out, FAKE_FAIL="measure")  # says how many photos the meshes came from
    assert r.returncode == 2 and r.stderr.startswith(
        "error: the foot could not be measured on the meshes from the 4 of 4 photos posed: measure failed on purpose")
    assert run(images, out).returncode == 0 and consistent(out)  # the same command just works
    assert not list(tmp_path.glob(".out.*"))


def test_a_bad_photo_is_named_and_changes_nothing(tmp_path):
    out, images = tmp_path / "out", photos_dir(tmp_path / "img", 3)
    (images / "03.jpg").write_bytes(b"\xff\xd8 not really a jpeg")
    r = run(images, out)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        f"error: cannot read photo {images / '03.jpg'}: not an image Pillow can read (JPEG or PNG expected)"]
    assert not out.exists() and not list(tmp_path.glob(".out.*"))


def test_only_its_own_or_an_empty_folder_is_taken(tmp_path):
    images = photos_dir(tmp_path / "img", 3)
    other = tmp_path / "other"
    other.mkdir()
    (other / "thesis.tex").write_text("keep me")
    with pytest.raises(ValueError, match=f"not this command's \\(no {MARKER}\\)"):
        check_out(other, images)
    with pytest.raises(ValueError, match="lies inside out="):
        check_out(tmp_path, images)
    (tmp_path / "empty").mkdir()
    check_out(tmp_path / "empty", images)
    (other / MARKER).write_text("{}")
    check_out(other, images)
    r = run(images, tmp_path / "other2")
    assert r.returncode == 0
    (tmp_path / "other2" / MARKER).unlink()
    (tmp_path / "other2" / "photos.json").unlink()
    (tmp_path / "other2" / "logs" / "predict.log").unlink()
    r = run(images, tmp_path / "other2")
    assert r.returncode == 2 and "not this command's" in r.stderr and r.stderr.count("\n") == 1


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL, signal.SIGINT])
def test_stopping_or_killing_it_leaves_no_child_and_the_old_result(tmp_path, sig):
    out, images = tmp_path / "out", photos_dir(tmp_path / "img", 3)
    assert run(images, out).returncode == 0
    before = (out / "photos.json").read_bytes()
    p = start(photos_dir(tmp_path / "img5", 5), out, FAKE_STEP_S="30")
    stage = staging_path(out, p.pid)
    assert wait_for(lambda: live(f"predict scene={stage}")), "the predict step never started"
    child = live(f"predict scene={stage}")
    p.send_signal(sig)
    p.communicate(timeout=30)
    # a dying child's command line empties before its state turns zombie: wait for both
    assert wait_for(lambda: not live(str(stage)) and not [c for c in child if alive(c)], 10), \
        f"children left running: {live(str(stage))} {[c for c in child if alive(c)]}"
    assert (out / "photos.json").read_bytes() == before and consistent(out)
    if sig == signal.SIGKILL:  # nothing could clean up: the staging folder is stale, the rerun removes it
        assert stage.is_dir() and is_stale(stage)
    else:
        assert p.returncode == {signal.SIGINT: 130, signal.SIGTERM: 143}[sig] and not stage.exists()
    r = run(images, out)
    assert r.returncode == 0, r.stderr
    assert consistent(out) and not stage.exists()


def test_ctrl_c_ends_it_with_one_line(tmp_path):
    p = start(photos_dir(tmp_path / "img", 3), tmp_path / "out", FAKE_STEP_S="30")
    assert wait_for(lambda: live(f"predict scene={staging_path(tmp_path / 'out', p.pid)}"))
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=30)
    assert p.returncode == 130 and err.strip().splitlines() == ["interrupted"], err


def test_mixed_orientations_are_named_in_a_warning(tmp_path):
    from pipeline.orientation import frame_kind

    out = tmp_path / "out"
    r = run(photos_dir(tmp_path / "img", 5, landscape=(1, 3)), out)
    assert r.returncode == 0, r.stderr
    w = json.loads((out / "photos.json").read_text())["warnings"]
    assert len(w) == 1 and "2 of 5 photos are landscape (01, 03)" in w[0]
    sizes = {Image.open(out / "rgb" / f"{i:02d}.png").size for i in range(5)}
    assert len(sizes) == 1 and frame_kind(sizes.pop()) == "portrait"  # turned to the others' frame
    assert "warning: 2 of 5 photos are landscape" in (out / "index.html").read_text()
    assert "warning: 2 of 5" in r.stdout


def test_turned_frames_and_the_foot_axis():
    from pipeline.orientation import mask_axis_deg, turned_photos

    assert turned_photos({"a": (60, 80), "b": (60, 80), "c": (80, 60)}) == (["c"], "landscape", "portrait")
    assert turned_photos({"a": (80, 60), "b": (80, 60), "c": (60, 80)}) == (["c"], "portrait", "landscape")
    assert turned_photos({"a": (60, 80), "b": (60, 60)}) == ([], "", "")
    yy, xx = np.mgrid[0:80, 0:60]
    upright = ((xx - 30) / 8) ** 2 + ((yy - 40) / 30) ** 2 < 1
    assert mask_axis_deg(upright) < 1 and mask_axis_deg(upright.T) > 89
    assert mask_axis_deg(((xx - 30) ** 2 + (yy - 40) ** 2) < 100) is None  # round: no axis


def test_a_staging_folder_is_stale_only_when_its_process_is_gone(tmp_path):
    from pipeline.photos_out import remove_stale, write_marker

    out = tmp_path / "out"
    mine, dead, fresh = staging_path(out), staging_path(out, 2 ** 22 + 7), staging_path(out, 2 ** 22 + 8)
    for d in (mine, dead, fresh):
        d.mkdir()
    write_marker(mine)
    (dead / MARKER).write_text('{"pid": 4194311, "start": "1"}')  # no such process
    assert not is_stale(mine) and is_stale(dead) and not is_stale(fresh)  # fresh: no marker yet
    assert remove_stale(out) == [dead] and mine.is_dir() and fresh.is_dir()
