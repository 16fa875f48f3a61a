"""benchmarks.measurements: the predictor it measures is the one asked for; the photos
benchmark's runs join its calibration (``more_records=``)."""
from __future__ import annotations

import json

import pytest

import benchmarks.measurements as bm
import benchmarks.photos_unseen as pu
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


def test_photos_runs_become_calibration_rows_named_by_their_scan(tmp_path):
    """photos_unseen's scenes as the measurement benchmark's rows: one per method and
    measurement, the scene named SCAN_SIDE_NAME (the calibration leaves a scan out by that
    prefix), from the sheet's cameras and predictions; a scene that ended without a mesh gives
    none."""
    ended = {"name": "s7031", "scan": "scan_06", "side": "right", "truth_mm": {"length_mm": 260.0, "ball_width_mm": 95.0},
             "methods_mm": {"o": {"length_mm": 258.0, "ball_width_mm": 96.0}, "sfm": {"length_mm": 255.0, "ball_width_mm": 94.0}}}
    failed = {"name": "s7030", "scan": "scan_07", "side": "left", "mesh": False}
    rows = pu.records([ended, failed])
    assert len(rows) == 4 and {r["scene"] for r in rows} == {"scan_06_right_s7031"}
    assert all(r["cameras"] == "sheet" and r["inputs"] == "pred" for r in rows)
    sfm_length = next(r for r in rows if r["method"] == "sfm" and r["key"] == "length_mm")
    assert (sfm_length["value"], sfm_length["truth"]) == (255.0, 260.0)
    path = tmp_path / "records.json"
    path.write_text(json.dumps(rows))
    assert bm.more_records(bm.BenchConfig(more_records=(str(path),))) == rows
    with pytest.raises(ValueError, match="more_records: .*nope.json: no such file"):
        bm.more_records(bm.BenchConfig(more_records=(str(tmp_path / "nope.json"),)))
