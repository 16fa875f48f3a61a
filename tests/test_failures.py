"""Failure paths found by probing the commands: one clear line, nothing lost, nothing mixed."""
from __future__ import annotations

import errno
import json
import shutil
import subprocess
import sys

import numpy as np
import pytest
import trimesh

from foot.errors import cli_errors, error_line
from foot.io.mesh_io import save_mesh
from reconstruct.__main__ import whole_number
from reconstruct.config import MatchConfig, ReconConfig, SfmConfig
from reconstruct.run import parse_methods, reconstruct_scene
from reconstruct.views import InputError
from tests.helpers.synthetic import ellipsoid, ring_cameras, write_scene

CFG = ReconConfig(sfm=SfmConfig(match=MatchConfig(n_samples=600), poisson_depth=6))


@pytest.fixture()
def scene(tmp_path):
    v, f, toc = ellipsoid(subdivisions=4)
    return write_scene(tmp_path / "scene", v, f, toc, ring_cameras(4, f=200.0, width=160, height=200))


# ---- one line per error -------------------------------------------------------------------
def test_error_line_names_the_path_and_says_disk_full():
    assert error_line(OSError(errno.ENOSPC, "No space left on device", "/data/x.ckpt")) == \
        "/data/x.ckpt: disk full (no space left on the device)"
    assert "read-only" in error_line(OSError(errno.EROFS, "Read-only file system", "/ro/out"))
    assert "disk full" in error_line(RuntimeError("PytorchStreamWriter failed writing file data/0: file write failed"))
    assert error_line(ValueError("first line\nsecond")) == "first line"


def test_cli_errors_exit_2_with_one_line(capsys):
    with pytest.raises(SystemExit) as e, cli_errors():
        raise FileNotFoundError(errno.ENOENT, "No such file or directory", "/nope/mesh.ply")
    assert e.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["error: /nope/mesh.ply: no such file or folder"]


@pytest.mark.parametrize("value, ok", [(None, 0), (0, 0), ("7", 7), (3, 3), ("abc", None), ("2.5", None),
                                       (2.5, None), (-1, None), ("-1", None), (True, None)])
def test_views_must_be_a_whole_number(value, ok):
    if ok is None:
        with pytest.raises(ValueError, match="views: expected a whole number"):
            whole_number("views", value)
    else:
        assert whole_number("views", value) == ok


def test_methods_as_comma_separated_text_and_a_bad_one_named():
    assert parse_methods("all") == ["sfm", "o", "sfm+o"]
    assert parse_methods("o, sfm+o") == ["o", "sfm+o"]
    with pytest.raises(InputError, match=r"unknown method \['sfm\+0'\]"):
        parse_methods("o,sfm+0")


def test_more_views_than_cameras_is_refused(scene):
    with pytest.raises(InputError, match="views=100, but .* has 4 cameras"):
        reconstruct_scene(scene, "sfm", "oracle", 100, CFG)


# ---- reconstruct: nothing lost, nothing mixed -----------------------------------------------
def test_output_folder_is_checked_before_any_work(scene, monkeypatch):
    import reconstruct.run as run

    monkeypatch.setattr(run, "run_methods", lambda *a, **k: pytest.fail("computed before checking the output"))
    (scene / "recon").write_text("a file where the results folder should be")
    with pytest.raises(OSError):
        reconstruct_scene(scene, "sfm", "oracle", 0, CFG)


def test_multi_method_results_replace_the_old_ones_together(scene, monkeypatch):
    import reconstruct.run as run

    first = reconstruct_scene(scene, "sfm", "oracle", 0, CFG)
    before = (first["sfm"] / "config.json").read_text()
    real = run.write_result

    def fail_on_hybrid(tmp, method, *a, **k):
        if method == "sfm+o":
            raise OSError(errno.ENOSPC, "No space left on device", str(tmp / "mesh.ply"))
        return real(tmp, method, *a, **k)

    monkeypatch.setattr(run, "write_result", fail_on_hybrid)
    monkeypatch.setattr(run, "run_methods", lambda views, methods, *a, **k: _fake_results(methods))
    with pytest.raises(OSError):
        reconstruct_scene(scene, "sfm,sfm+o", "oracle", 0, CFG)
    assert (first["sfm"] / "config.json").read_text() == before  # the old sfm result is kept
    assert not (scene / "recon" / "sfm+o").exists()
    assert not list((scene / "recon").glob(".*"))                # no staging left behind


def _fake_results(methods):
    from reconstruct.run import Result
    from reconstruct.timing import StageTimer
    v, f, _ = ellipsoid(subdivisions=2)
    return {m: Result(v, f, timer=StageTimer()) for m in methods}


def test_stale_prediction_files_are_refused(scene):
    from foot.scene.folder import Scene
    sc = Scene(scene)
    for name in sc.names():
        o = sc.oracle(name)
        sc.write_maps("pred", name, {"mask": o["mask"], "toc": o["toc"], "normal": o["normal"]})
    shutil.copy(scene / "pred" / f"{sc.names()[0]}.exr", scene / "pred" / "9999.exr")  # an old view
    with pytest.raises(InputError, match="views the scene does not have.*9999"):
        reconstruct_scene(scene, "sfm", "pred", 0, CFG)


# ---- measure: files and plausibility --------------------------------------------------------
def _measure(*args):
    return subprocess.run([sys.executable, "-m", "reconstruct.measure", *args], capture_output=True,
                          text=True, timeout=120)


def _foot_mesh():
    from foot.model.numpy_model import default_model
    return default_model().posed(level=1)


@pytest.mark.parametrize("case", ["missing", "empty", "points_only", "not_a_mesh", "millimetres", "cube",
                                  "hundredth"])
def test_measure_refuses_what_is_not_a_foot_in_metres(tmp_path, case):
    path = tmp_path / "m.ply"
    v, f = _foot_mesh()
    if case == "empty":
        path.write_bytes(b"")
    elif case == "points_only":
        trimesh.PointCloud(v).export(path)
    elif case == "not_a_mesh":
        path = tmp_path / "m.obj"
        path.write_text("this is not an OBJ file\n")
    elif case == "millimetres":
        save_mesh(path, v * 1000.0, f)
    elif case == "cube":
        box = trimesh.creation.box(extents=(0.2, 0.2, 0.2))
        save_mesh(path, np.asarray(box.vertices) + [0, 0, 0.1], np.asarray(box.faces))
    elif case == "hundredth":
        save_mesh(path, v / 100.0, f)
    r = _measure(f"mesh={path}", f"out={tmp_path / 'out'}")
    lines = r.stderr.strip().splitlines()
    assert r.returncode == 2 and len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert "m." in lines[0] and "Traceback" not in r.stderr
    assert not (tmp_path / "out" / "measurements.json").exists()
    if case in ("millimetres", "hundredth", "cube"):
        assert "mm" in lines[0]     # says what it found


def test_measure_accepts_a_foot(tmp_path):
    v, f = _foot_mesh()
    save_mesh(tmp_path / "foot.ply", v, f)
    r = _measure(f"mesh={tmp_path / 'foot.ply'}", f"out={tmp_path / 'out'}")
    assert r.returncode == 0, r.stderr
    assert 240 < json.loads((tmp_path / "out" / "measurements.json").read_text())["length_mm"] < 280


# ---- predict: a fresh folder, swapped in whole ----------------------------------------------


def test_predict_replaces_the_whole_pred_folder(ckpt, scene):
    from PIL import Image

    from train.config import PredictConfig
    from train.inference import run_predict

    (scene / "rgb").mkdir()
    for k in range(4):
        Image.fromarray(np.full((200, 160, 3), 40 * k, np.uint8)).save(scene / "rgb" / f"{k:04d}.png")
    stale = scene / "pred" / "gone.exr"
    stale.parent.mkdir()
    stale.write_bytes(b"an old prediction of a view that is no longer in the scene")
    (scene / "pred" / "predict.json").write_text("{}")
    run_predict(PredictConfig(ckpt=ckpt, scene=str(scene), device="cpu", previews=False))
    names = sorted(p.stem for p in (scene / "pred").glob("*.exr"))
    from foot.scene.folder import Scene
    assert names == Scene(scene).names() and not stale.exists()
    assert not [p for p in scene.iterdir() if p.name.startswith(".")]   # no staging left


def test_predict_refuses_an_output_folder_that_is_not_its_own(ckpt, tmp_path):  # noqa: F811
    from PIL import Image

    from train.config import PredictConfig
    from train.inference import PredictError, run_predict

    (tmp_path / "img").mkdir()
    Image.fromarray(np.zeros((64, 48, 3), np.uint8)).save(tmp_path / "img" / "a.png")
    (tmp_path / "home").mkdir()
    (tmp_path / "home" / "thesis.tex").write_text("precious")
    with pytest.raises(PredictError, match="not predictions"):
        run_predict(PredictConfig(ckpt=ckpt, images=str(tmp_path / "img"), out=str(tmp_path / "home"), device="cpu"))
    assert (tmp_path / "home" / "thesis.tex").read_text() == "precious"


# ---- train: unreadable shards are counted, named and capped ---------------------------------
def _damage(urls, n):
    """Truncate, empty and de-index the first ``n`` shards (one way each, cycling)."""
    from pathlib import Path
    for k, u in enumerate(urls[:n]):
        p = Path(u)
        if k % 3 == 0:
            p.write_bytes(p.read_bytes()[: p.stat().st_size // 3])
        elif k % 3 == 1:
            p.write_bytes(b"")
        else:
            p.with_suffix(".json").unlink()
    return [str(Path(u)) for u in urls[:n]]


def _train(tmp_path, **over):
    from train.loop import train_from_dict
    return train_from_dict({"data": str(tmp_path / "shards"), "out": str(tmp_path / "run"), "steps": 2,
                            "width": 48, "height": 64, "batch_size": 2, "workers": 0, "device": "cpu",
                            "val_every": 2, "model": {"widths": [8, 16, 32]}, "toc_box_m": [0.27, 0.11, 0.15],
                            **over})


def test_bad_shards_are_reported_and_recorded(tmp_path, caplog):
    from tests.helpers.shards import make_shards
    urls = make_shards(tmp_path / "shards", n_per_scan=4, samples_per_shard=2)   # 6 shards
    bad = _damage(urls, 1)
    with caplog.at_level("WARNING"):
        metrics = _train(tmp_path)
    assert any(bad[0] in r.getMessage() and "unreadable" in r.getMessage() for r in caplog.records)
    saved = json.loads((tmp_path / "run" / "metrics.json").read_text())          # strict JSON
    assert saved["metrics"]["bad_shards"] == bad == metrics["bad_shards"]


def test_more_data_pools_folders_and_names_their_bad_shards(tmp_path, caplog):
    from tests.helpers.shards import make_shards
    first = make_shards(tmp_path / "shards", n_per_scan=4, samples_per_shard=2)
    second = make_shards(tmp_path / "older", n_per_scan=2, samples_per_shard=2, seed=1)
    bad = _damage(second, 1)
    with caplog.at_level("WARNING"):
        metrics = _train(tmp_path, more_data=[str(tmp_path / "older")])
    assert metrics["bad_shards"] == bad and "older" in bad[0]
    assert metrics["train_shards"] == len(first) + len(second) - 1


def test_too_many_bad_shards_stop_before_training(tmp_path):
    from tests.helpers.shards import make_shards
    urls = make_shards(tmp_path / "shards", n_per_scan=4, samples_per_shard=2)
    _damage(urls, 3)
    with pytest.raises(ValueError, match="3 of 6 shards .* unreadable .*max_bad_fraction=0.25"):
        _train(tmp_path)
    assert not (tmp_path / "run" / "last.ckpt").exists()


def test_metrics_json_has_no_nan():
    from train.loop import finite_json
    out = finite_json({"a": float("nan"), "b": [1.0, float("inf")], "c": {"d": 2}})
    assert out == {"a": None, "b": [1.0, None], "c": {"d": 2}}
    json.dumps(out, allow_nan=False)


@pytest.mark.parametrize("over, match", [({"width": 44}, r"width=44: training sizes must be multiples of 8"),
                                         ({"height": 60}, r"height=60: .* e\.g\. height=64"),
                                         ({"width": "abc"}, "width")])
def test_training_size_is_checked_before_anything(tmp_path, over, match):
    with pytest.raises(ValueError, match=match):
        _train(tmp_path, **over)      # no shards at all: the size is refused first
    assert not (tmp_path / "run").exists()


def test_synth_sizes_name_the_key():
    from synth.config import RenderSettings
    from foot.config import from_dict  # noqa: PLC0415
    for bad, match in ((0, "too small"), (-5, "too small"), ("abc", "width: expected an integer"),
                       (2.5, "width: expected an integer")):
        with pytest.raises(ValueError, match=match):
            from_dict(RenderSettings, {"width": bad})
    assert from_dict(RenderSettings, {"width": "64"}).width == 64


@pytest.mark.parametrize("over, key", [({"steps": 4}, "steps"), ({"width": 56}, "width"), ("data", "data")])
def test_resume_refuses_changed_settings(tmp_path, over, key):
    from tests.helpers.shards import make_shards
    make_shards(tmp_path / "shards", n_per_scan=2)
    _train(tmp_path)
    if over == "data":
        make_shards(tmp_path / "other", n_per_scan=2, seed=1)
        over = {"data": str(tmp_path / "other")}
    before = (tmp_path / "run" / "last.ckpt").read_bytes()
    with pytest.raises(ValueError, match=f"other settings .*{key}:"):
        _train(tmp_path, **over)
    assert (tmp_path / "run" / "last.ckpt").read_bytes() == before
    _train(tmp_path)   # the same settings resume (here: nothing left to do)


def test_checkpoint_save_on_a_full_disk_says_disk_full(tmp_path, monkeypatch):
    import foot.io.atomic as atomic
    from train.checkpoint import save_checkpoint

    def full(self, data):
        raise OSError(errno.ENOSPC, "No space left on device", str(self))

    monkeypatch.setattr(atomic.Path, "write_bytes", full)
    with pytest.raises(OSError) as e:
        save_checkpoint(tmp_path / "last.ckpt", {"step": 1})
    assert "disk full" in error_line(e.value) and "last.ckpt" in error_line(e.value)
    monkeypatch.undo()
    assert not list(tmp_path.iterdir())          # nothing half-written


@pytest.mark.parametrize("cmd", [["reconstruct.measure", "mesh=MESH", "out=/proc/focus_nope"],
                                 ["foot", "model", "export_obj=/proc/focus_nope/foot.obj"],
                                 ["foot", "scans", "cache=/proc/focus_nope"],
                                 ["synth.dataset", "out=/proc/focus_nope", "n=1"],
                                 ["synth.scene", "out=/proc/focus_nope/scene", "views=2"],
                                 ["train", "data=/proc/focus_nope", "out=/proc/focus_nope/run"]])
def test_unwritable_outputs_end_in_one_line(tmp_path, cmd):
    v, f = _foot_mesh()
    save_mesh(tmp_path / "foot.ply", v, f)
    cmd = [c.replace("MESH", str(tmp_path / "foot.ply")) for c in cmd]
    r = subprocess.run([sys.executable, "-m", *cmd], capture_output=True, text=True, timeout=120,
                       cwd=tmp_path)   # checked before any work: nothing is made, not even a cache
    lines = r.stderr.strip().splitlines()
    assert not (tmp_path / "cache").exists()
    assert r.returncode == 2 and len(lines) == 1 and "/proc/focus_nope" in lines[0], r.stderr[-800:]
