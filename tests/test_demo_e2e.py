"""The real demo end to end at toy sizes (Blender, training, reconstruction): slow tier."""
from __future__ import annotations

import json

import pytest

from pipeline.demo_run import run_demo
from pipeline.demo_config import DemoLayout, load_config
from pipeline.report import STAGE_ORDER

TOY = ["from_scratch=true", "data.n=16", "data.shard_size=8", "data.width=120", "data.height=160", "data.spp=2",
       "train.steps=20", "train.width=96", "train.height=128", "scene.views=5", "scene.width=240",
       "scene.height=320", "scene.spp=4", "progress_s=0", "report.screenshot=false"]


@pytest.mark.slow
@pytest.mark.blender
def test_toy_demo_runs_then_skips(tmp_path, cache_dir):
    pytest.importorskip("bpy")
    cfg = load_config(None, [f"out={tmp_path / 'demo'}", f"cache_dir={cache_dir}", *TOY])
    first = run_demo(cfg, log=lambda m: None)
    assert [r.status for r in first] == ["ran"] * 8
    layout = DemoLayout(cfg.out)
    for name in STAGE_ORDER:
        assert json.loads((layout.stamps / f"{name}.json").read_text())["status"] == "done"
    assert (layout.recon / "o-oracle" / "metrics.json").is_file()
    oracle = json.loads((layout.recon / "o-oracle" / "metrics.json").read_text())["mesh"]
    assert oracle["chamfer_mm"]["mean"] < 2.0  # FOCUS-O on exact labels of an unseen scan
    text = layout.report.read_text()
    assert 'id="metrics"' in text and text.count("<img ") > 10
    again = run_demo(cfg, log=lambda m: None)
    assert [r.status for r in again] == ["ran"] + ["skipped"] * 7  # assets is a cheap check
    fewer = load_config(None, [f"out={cfg.out}", f"cache_dir={cache_dir}", *TOY, "inputs=[oracle]"])
    changed = run_demo(fewer, log=lambda m: None)
    assert [r.name for r in changed if r.status == "ran"] == ["assets", "reconstruct", "measure", "report"]
