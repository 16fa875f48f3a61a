"""reconstruct.measure_fuse: each measurement from its source method, error bars, sizes as ranges."""
import json

import numpy as np
import pytest

from reconstruct import measure_fuse as mf
from pipeline.photos import shoe_sizes, size_range, write_measurements


def _per(values_by_method):
    return {m: {"values": dict(v), "side": "right", "mesh": m} for m, v in values_by_method.items()}


def _values(offset):
    return {k: 100.0 + offset + i for i, k in enumerate(mf.KEYS)}


def test_error_bar_is_the_floor_when_methods_agree_and_grows_with_their_spread():
    k = "length_mm"
    assert mf.error_bar(k, [260.0, 260.0, 260.0]) == pytest.approx(mf.FLOOR[k])
    wide = mf.error_bar(k, [250.0, 260.0, 270.0])
    assert wide == pytest.approx(np.hypot(mf.FLOOR[k], mf.SCALE * np.std([250.0, 260.0, 270.0])))
    assert wide > mf.error_bar(k, [258.0, 260.0, 262.0]) > mf.FLOOR[k]


def test_fuse_takes_each_measurement_from_its_source():
    per = _per({"o": _values(0.0), "sfm": _values(10.0), "sfm+o": _values(20.0)})
    fused = mf.fuse(per)
    for k in mf.KEYS:
        want = np.mean([per[m]["values"][k] for m in mf.SOURCE[k]])
        assert fused["values"][k] == pytest.approx(want)
        assert fused["sources"][k] == "+".join(mf.SOURCE[k])
        assert fused["sigmas"][k] == pytest.approx(mf.error_bar(k, [per[m]["values"][k] for m in per]))


def test_the_benchmarks_bias_is_taken_off_predictions_only(monkeypatch):
    monkeypatch.setattr(mf, "BIAS", {"pred": {k: 2.5 for k in mf.KEYS}, "oracle": {}})
    per = _per({"o": _values(0.0), "sfm": _values(10.0), "sfm+o": _values(20.0)})
    pred, oracle = mf.fuse(per, "pred"), mf.fuse(per, "oracle")
    for k in mf.KEYS:
        assert pred["values"][k] == pytest.approx(oracle["values"][k] - 2.5)
    only = _per({"sfm+o": _values(5.0)})  # the bias belongs to the source, not to a fallback
    assert mf.fuse(only, "pred")["values"]["length_mm"] == only["sfm+o"]["values"]["length_mm"] or \
        mf.SOURCE["length_mm"] == ("sfm+o",)


def test_fuse_falls_back_to_the_methods_present():
    only = _per({"sfm+o": _values(5.0)})
    fused = mf.fuse(only)
    assert fused["values"] == only["sfm+o"]["values"]
    assert all(s == "sfm+o" for s in fused["sources"].values())
    assert all(fused["sigmas"][k] > mf.FLOOR[k] for k in mf.KEYS)  # one method: no spread seen
    with pytest.raises(ValueError, match="no mesh"):
        mf.fuse({})


def test_size_range_spans_two_sizes_only_when_the_bar_does():
    assert size_range(265.0, 0.0) == shoe_sizes(265.0)
    assert size_range(265.0, 0.5)["Mondopoint"] == 265
    r = size_range(262.5, 2.0)  # Mondopoint rounds 260.5 to 260 and 264.5 to 265
    assert r["Mondopoint"] == "260-265"
    lo, hi = (float(x) for x in size_range(265.0, 6.0)["EU"].split("-"))
    assert lo < shoe_sizes(265.0)["EU"] < hi


def test_csv_and_json_carry_the_error_bars(tmp_path):
    doc = {"length_mm": 262.5, "ball_width_mm": 98.1, "side": "left",
           "error_bars_mm": {"length_mm": 2.0, "ball_width_mm": 3.2}, "sources": {"length_mm": "o"}}
    (tmp_path / "m.json").write_text(json.dumps(doc))
    m = write_measurements(tmp_path / "m.json", tmp_path)
    text = (tmp_path / "measurements.csv").read_text()
    assert "length_mm,262.5,2.0,260.5-264.5,o" in text and "ball_width_mm,98.1,3.2,94.9-101.3," in text
    assert "size_Mondopoint,260,,260-265" in text
    assert json.loads((tmp_path / "measurements.json").read_text())["size_range"] == m["size_range"]


def test_cli_on_three_meshes(tmp_path, capsys):
    from foot.mesh_io import save_mesh
    from foot.model import default_model

    v, f = default_model().posed(side="right")
    for method, s in (("o", 1.0), ("sfm", 1.02), ("sfm+o", 0.99)):
        (tmp_path / "recon" / method).mkdir(parents=True)
        save_mesh(tmp_path / "recon" / method / "mesh.ply", v * s, f)
    assert mf.main([f"recon={tmp_path / 'recon'}", f"out={tmp_path / 'm'}"]) == 0
    doc = json.loads((tmp_path / "m" / "measurements.json").read_text())
    assert set(doc["methods"]) == {"o", "sfm", "sfm+o"} and doc["side"] == "right"
    lengths = [doc["methods"][m]["length_mm"] for m in ("o", "sfm", "sfm+o")]
    assert doc["length_mm"] == pytest.approx(np.mean([doc["methods"][m]["length_mm"] for m in mf.SOURCE["length_mm"]]))
    assert doc["error_bars_mm"]["length_mm"] == pytest.approx(mf.error_bar("length_mm", lengths))
    assert (tmp_path / "m" / "landmarks.png").is_file() and "+-" in capsys.readouterr().out
