"""benchmarks.measurements: the predictor it measures is the one asked for."""
from __future__ import annotations

import json

import pytest

import benchmarks.measurements as bm
from foot.resources import SHIPPED_PREDICTOR


def test_predictions_come_from_the_checkpoint_asked_for(tmp_path, monkeypatch):
    calls = []
    monkeypatch.setattr(bm, "command", lambda *args: calls.append(args) or 0.0)
    scene = tmp_path / "scan_07_right_s1"
    (scene / "pred").mkdir(parents=True)
    other = tmp_path / "other.ckpt"
    bm.predictions(bm.BenchConfig(ckpt=str(other)), scene)  # missing: made with that checkpoint
    assert calls == [("train.predict", f"scene={scene}", f"ckpt={other}")]
    (scene / "pred" / "predict.json").write_text(json.dumps({"ckpt": str(SHIPPED_PREDICTOR)}))
    bm.predictions(bm.BenchConfig(), scene)  # the shipped one's, asked for: reused
    assert len(calls) == 1
    with pytest.raises(ValueError, match="predicted with .*give another out="):
        bm.predictions(bm.BenchConfig(ckpt=str(other)), scene)
