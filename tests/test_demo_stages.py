"""Stage stamps of the demo: skip what is done, redo what changed (fake quick stages)."""
from __future__ import annotations

import json

import pytest

from pipeline.demo_run import demo_stages
from pipeline.demo_config import DemoLayout, load_config
from pipeline.stages import Stage, read_stamp, run_pipeline


def _pipeline(root, calls, settings=None, fail=(), sizes=None):
    """a -> b -> c, and d reading only a. Each stage writes one file and counts its runs."""
    settings = settings or {}
    sizes = sizes or {}

    def make(name, src):
        def run(log):
            calls.append(name)
            if src:
                assert (root / f"{src}.txt").is_file(), f"{name} ran before its input {src}"
            (root / name).mkdir(exist_ok=True)
            (root / name / "part.txt").write_text("x")  # a partial output, kept on resume
            if name in fail:
                raise RuntimeError(f"{name} interrupted")
            (root / f"{name}.txt").write_text(name * sizes.get(name, 1))
        return run
    deps = {"a": (), "b": ("a",), "c": ("b",), "d": ("a",)}
    src = {"a": None, "b": "a", "c": "b", "d": "a"}
    return [Stage(n, settings.get(n, {"v": 1}), make(n, src[n]), deps[n],
                  (root / f"{n}.txt", root / n), (root / f"{n}.txt",)) for n in "abcd"]


def _run(root, **kw):
    calls, record = [], {}
    run_pipeline(_pipeline(root, calls, **kw), root, root / "stamps", lambda m: None, record)
    return calls, record


def test_second_run_skips_everything(tmp_path):
    assert _run(tmp_path)[0] == ["a", "b", "c", "d"]
    calls, record = _run(tmp_path)
    assert calls == []
    assert all(v == "skipped (up to date)" for v in record.values())
    stamp = read_stamp(tmp_path / "stamps" / "b.json")
    assert stamp["status"] == "done" and sorted(stamp["outputs"]) == ["b.txt", "b/part.txt"]
    assert stamp["outputs"]["b.txt"]["size"] == 1
    assert stamp["wall_s"] >= 0 and set(stamp["inputs"]) == {"a"}


def test_changed_settings_redo_the_stage_and_its_dependents(tmp_path):
    _run(tmp_path)
    calls, record = _run(tmp_path, settings={"b": {"v": 2}})
    assert calls == ["b", "c"]  # d reads only a: kept
    assert record["b"] == "ran (settings changed)" and record["c"] == "ran (settings changed)"
    assert _run(tmp_path, settings={"b": {"v": 2}})[0] == []
    assert _run(tmp_path, settings={"a": {"v": 3}, "b": {"v": 2}})[0] == ["a", "b", "c", "d"]


def test_missing_or_changed_outputs_are_redone(tmp_path):
    _run(tmp_path)
    (tmp_path / "c.txt").unlink()
    calls, record = _run(tmp_path)
    assert calls == ["c"] and record["c"] == "ran (output missing: c.txt)"
    (tmp_path / "b.txt").write_text("e")  # same size, other content
    calls, record = _run(tmp_path)
    assert calls == ["b"] and record["b"] == "ran (output changed: b.txt)"
    assert record["c"] == "skipped (up to date)"  # b redone with the same content: c still valid
    (tmp_path / "b.txt").touch()  # a new time alone is not a change
    assert _run(tmp_path)[0] == []
    (tmp_path / "a.txt").write_text("xyz")  # a redone with a different result: its readers too
    calls, record = _run(tmp_path, sizes={"a": 5})
    assert calls == ["a", "b", "d"] and record["b"] == record["d"] == "ran (inputs changed: a)"
    assert record["c"] == "skipped (up to date)"  # b's result did not change with a's


def test_interrupted_stage_resumes_without_clearing(tmp_path):
    calls = []
    with pytest.raises(RuntimeError, match="b interrupted"):
        run_pipeline(_pipeline(tmp_path, calls, fail=("b",)), tmp_path, tmp_path / "stamps", lambda m: None)
    assert calls == ["a", "b"]
    assert read_stamp(tmp_path / "stamps" / "b.json")["status"] == "running"
    (tmp_path / "b" / "resume.txt").write_text("work done before the interruption")
    calls, record = _run(tmp_path)
    assert calls == ["b", "c", "d"] and record["b"] == "ran (interrupted: resuming)"
    assert (tmp_path / "b" / "resume.txt").is_file()  # same settings: kept for resuming
    calls, _ = _run(tmp_path, settings={"b": {"v": 9}})
    assert calls == ["b", "c"] and not (tmp_path / "b" / "resume.txt").exists()  # fresh run: cleared


def test_broken_stamp_and_missing_required_file(tmp_path):
    _run(tmp_path)
    (tmp_path / "stamps" / "d.json").write_text("{not json")
    assert _run(tmp_path)[0] == ["d"]
    bad = Stage("e", {}, lambda log: None, (), (tmp_path / "e",), (tmp_path / "e" / "out.bin",))
    with pytest.raises(RuntimeError, match="did not write"):
        run_pipeline([bad], tmp_path, tmp_path / "stamps", lambda m: None)


def test_outputs_outside_the_root_are_never_deleted(tmp_path):
    outside = tmp_path / "precious.txt"
    outside.write_text("keep")
    root = tmp_path / "root"
    root.mkdir()
    stage = Stage("x", {}, lambda log: None, (), (outside,))
    with pytest.raises(ValueError, match="refusing to delete"):
        run_pipeline([stage], root, root / "stamps", lambda m: None)
    assert outside.read_text() == "keep"


def test_demo_commands_hold_the_scan_out(tmp_path, monkeypatch):
    """The real stage list: training excludes the held-out scan, the eval scene shows it,
    and each stage reads the previous one's folder; commands are recorded, not run."""
    import pipeline.demo_run as demo

    cfg = load_config(None, [f"out={tmp_path}", "held_out=scan_05", "train.steps=7", "from_scratch=true",
                             "inputs=[oracle]", "report.screenshot=false"])
    layout = DemoLayout(tmp_path)
    commands = []
    monkeypatch.setattr(demo, "run_command", lambda argv, *a, **k: commands.append(argv) or 0.0)
    stages = {s.name: s for s in demo_stages(cfg, layout, {}, python="PY")}
    assert list(stages) == ["assets", "dataset", "train", "scene", "predict", "reconstruct", "measure", "report"]
    for name in ("assets", "dataset", "train", "scene", "predict"):
        stages[name].run(lambda m: None)
    _, ds, tr, sc, pr = commands
    assert ds[:3] == ["PY", "-m", "synth.dataset"] and "exclude=[scan_05]" in ds and f"out={layout.shards}" in ds
    assert tr[:3] == ["PY", "-m", "train"] and f"data={layout.shards}" in tr and "steps=7" in tr
    assert "val_scans=[]" in tr
    assert "scan=scan_05" in sc and f"out={layout.scene}" in sc
    assert f"ckpt={layout.train / 'last.ckpt'}" in pr and f"scene={layout.scene}" in pr
    # settings that only change speed do not invalidate a stage
    fast = {s.name: s for s in demo_stages(load_config(None, [f"out={tmp_path}", "held_out=scan_05",
                                                              "train.steps=7", "data.workers=2",
                                                              "from_scratch=true"]),
                                           layout, {}, python="PY")}
    assert fast["dataset"].settings == stages["dataset"].settings
    assert json.dumps(fast["train"].settings) == json.dumps(stages["train"].settings)


#: the demo's command lines as pipeline/demo.py typed them (f-strings) before they were built
#: from the stages' configs (foot.config.cli_args): they must stay the same, argument for argument
OLD_COMMANDS = {
    "default": [
        ["PY", "-m", "synth.scene", "out=R/scene", "views=15", "width=480", "height=640", "spp=16", "scan=scan_07",
         "seed=0", "threads=2"],
        ["PY", "-m", "train.predict", "scene=R/scene", "device=auto", "turns=1"],
        ["PY", "-m", "reconstruct", "scene=R/scene", "method=all", "inputs=pred"],
        ["PY", "-m", "reconstruct", "scene=R/scene", "method=all", "inputs=oracle"]],
    "scratch": [
        ["PY", "-m", "synth.dataset", "out=R/data/shards", "n=160", "shard_size=20", "width=240", "height=320",
         "spp=4", "seed=0", "exclude=[scan_07]", "workers=1", "threads=2"],
        ["PY", "-m", "train", "data=R/data/shards", "out=R/train", "steps=2000", "width=96", "height=128",
         "batch_size=8", "seed=0", "workers=1", "device=auto", "val_scans=[]"],
        ["PY", "-m", "synth.scene", "out=R/scene", "views=15", "width=480", "height=640", "spp=16", "scan=scan_07",
         "seed=0", "threads=2"],
        ["PY", "-m", "train.predict", "ckpt=R/train/last.ckpt", "scene=R/scene", "device=auto", "turns=1"],
        ["PY", "-m", "reconstruct", "scene=R/scene", "method=all", "inputs=pred"],
        ["PY", "-m", "reconstruct", "scene=R/scene", "method=all", "inputs=oracle"]],
    "overrides": [
        ["PY", "-m", "synth.dataset", "out=R/data/shards", "n=16", "shard_size=20", "width=240", "height=320",
         "spp=4", "seed=0", "exclude=[scan_05]", "workers=2", "threads=1", "cache_dir=C"],
        ["PY", "-m", "train", "data=R/data/shards", "out=R/train", "steps=7", "width=96", "height=128",
         "batch_size=8", "seed=0", "workers=1", "device=cpu", "val_scans=[scan_01,scan_02]"],
        ["PY", "-m", "synth.scene", "out=R/scene", "views=5", "width=480", "height=640", "spp=16", "scan=scan_05",
         "seed=0", "threads=1", "cache_dir=C"],
        ["PY", "-m", "train.predict", "ckpt=R/train/last.ckpt", "scene=R/scene", "device=cpu", "turns=4"],
        ["PY", "-m", "reconstruct", "scene=R/scene", "method=sfm+o", "inputs=oracle"]],
}
#: the stamps' settings of the default demo before (unchanged: an existing demo/ is kept)
OLD_SETTINGS = {"scene": {"views": 15, "width": 480, "height": 640, "spp": 16, "seed": 0, "held_out": "scan_07"},
                "predict": {"turns": 1}, "reconstruct": {"method": "all", "inputs": ["pred", "oracle"]},
                "measure": {}, "report": {"train_samples": 4, "eval_views": 3, "tile_px": 160, "mesh_px": 260,
                                          "error_max_mm": 10.0, "screenshot": True, "window": [1280, 2400]}}


@pytest.mark.parametrize("case, args", [
    ("default", []),
    ("scratch", ["from_scratch=true"]),
    ("overrides", ["cache_dir=C", "held_out=scan_05", "from_scratch=true", "train.steps=7", "data.n=16",
                   "data.workers=2", "scene.views=5", "train.val_scans=[scan_01,scan_02]", "train.device=cpu",
                   "predict.device=cpu", "predict.turns=4", "threads=1", "inputs=[oracle]", "recon.method=sfm+o"])])
def test_the_demo_runs_the_same_commands_as_before(tmp_path, monkeypatch, case, args):
    """The stages' command lines, built from their configs, are those the demo typed before."""
    import pipeline.demo_run as demo

    root = tmp_path / "R"
    cfg = load_config(None, [f"out={root}", *args])
    layout = DemoLayout(root)
    commands = []

    def record(argv, *a, **k):
        commands.append([str(x).replace(str(root), "R").replace(str(tmp_path / "C"), "C") for x in argv])
        if argv[2] == "reconstruct":
            (layout.scene / "recon" / "o").mkdir(parents=True, exist_ok=True)
        return 0.0

    monkeypatch.chdir(tmp_path)  # cache_dir=C is relative
    monkeypatch.setattr(demo, "run_command", record)
    stages = demo_stages(cfg, layout, {}, python="PY")
    for s in stages:
        if s.name in ("dataset", "train", "scene", "predict", "reconstruct"):
            s.run(lambda m: None)
    assert commands == OLD_COMMANDS[case]
    if case == "default":
        settings = {s.name: s.settings for s in stages if s.name in OLD_SETTINGS}
        settings["predict"].pop("shipped")
        assert json.loads(json.dumps(settings)) == OLD_SETTINGS


def test_the_demo_refuses_keys_it_sets_itself_and_names_moved_ones():
    with pytest.raises(ValueError, match=r"scene.scan is set by the demo"):
        load_config(None, ["scene.scan=scan_01"])
    with pytest.raises(ValueError, match=r"recon.inputs is now inputs"):
        load_config(None, ["recon.inputs=pred"])
    with pytest.raises(ValueError, match=r"data.out is set by the demo"):
        load_config(None, ["data.out=/elsewhere"])
    with pytest.raises(ValueError, match=r"train.from_scratch is now from_scratch"):
        load_config(None, ["train.from_scratch=true"])


def test_default_demo_predicts_with_the_shipped_checkpoint(tmp_path, monkeypatch):
    """Without from_scratch there is no dataset or training stage; predict names no
    ckpt= (train.predict then loads models/foot_predictor.ckpt) and depends on the scene only."""
    import pipeline.demo_run as demo

    cfg = load_config(None, [f"out={tmp_path}", "report.screenshot=false"])
    commands = []
    monkeypatch.setattr(demo, "run_command", lambda argv, *a, **k: commands.append(argv) or 0.0)
    stages = {s.name: s for s in demo_stages(cfg, DemoLayout(tmp_path), {}, python="PY")}
    assert list(stages) == ["assets", "scene", "predict", "reconstruct", "measure", "report"]
    assert stages["predict"].deps == ("scene",) and "shipped" in stages["predict"].settings
    stages["predict"].run(lambda m: None)
    assert commands[0][:3] == ["PY", "-m", "train.predict"] and not any(a.startswith("ckpt=") for a in commands[0])


def test_run_command_logs_progress_and_failures(tmp_path):
    import sys

    from pipeline.runcmd import CommandError, run_command

    lines = []
    code = "import time\nfor i in range(3):\n    print(f'step {i}', flush=True); time.sleep(0.4)"
    run_command([sys.executable, "-c", code], tmp_path / "ok.log", lines.append, progress_s=0.25)
    assert lines[0].startswith("$ ") and any(line.split()[-2] == "step" for line in lines[1:])
    assert "step 2" in (tmp_path / "ok.log").read_text()
    with pytest.raises(CommandError) as err:
        run_command([sys.executable, "-c", "print('working'); raise SystemExit('error: no foot')"],
                    tmp_path / "bad.log", lambda m: None, progress_s=0)
    assert err.value.last == "error: no foot" and "exit status 1" in str(err.value)
    assert "working" in str(err.value)  # the log's tail is in the message
