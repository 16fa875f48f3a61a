"""reconstruct.measure_fuse: each measurement from its source method, error bars, sizes as ranges."""
import json

import numpy as np
import pytest

from reconstruct import measure_fuse as mf
from pipeline.photos_page import shoe_sizes, size_range, write_measurements


def _per(values_by_method):
    return {m: {"values": dict(v), "side": "right", "mesh": m} for m, v in values_by_method.items()}


def _values(offset):
    return {k: 100.0 + offset + i for i, k in enumerate(mf.KEYS)}


def _lengths(o, sfm, hybrid):
    return _per({m: {"length_mm": v} for m, v in (("o", o), ("sfm", sfm), ("sfm+o", hybrid)) if v is not None})


def test_error_bar_is_the_floor_when_methods_agree_and_grows_with_their_spread():
    k = "length_mm"
    assert mf.error_bar(k, _lengths(260.0, 260.0, 270.0)) == pytest.approx(mf.FLOOR[k])  # hybrid = SfM's points
    wide = mf.error_bar(k, _lengths(250.0, 270.0, 260.0))
    assert wide == pytest.approx(np.hypot(mf.FLOOR[k], mf.SCALE[k] * 10.0))
    assert wide > mf.error_bar(k, _lengths(258.0, 262.0, 260.0)) > mf.FLOOR[k]
    # FOCUS-O failed: nothing to compare SfM with, the bar is the benchmark's unchecked one
    assert mf.error_bar(k, _lengths(None, 260.0, 260.0)) == pytest.approx(np.hypot(mf.FLOOR[k], mf.UNCHECKED[k]))
    assert mf.error_bar(k, _lengths(260.0, None, 261.0)) == pytest.approx(np.hypot(mf.FLOOR[k], mf.SCALE[k] * 0.5))


def test_fuse_takes_each_measurement_from_its_source():
    per = _per({"o": _values(0.0), "sfm": _values(10.0), "sfm+o": _values(20.0)})
    fused = mf.fuse(per)
    for k in mf.KEYS:
        want = np.mean([per[m]["values"][k] for m in mf.SOURCE[k]]) - mf.BIAS["pred"][k]
        assert fused["values"][k] == pytest.approx(want)
        assert fused["sources"][k] == "+".join(mf.SOURCE[k])
        assert fused["sigmas"][k] == pytest.approx(mf.error_bar(k, per))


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
    for k in mf.KEYS:  # the source's bias only where the hybrid is the source
        bias = mf.BIAS["pred"][k] if mf.SOURCE[k] == ("sfm+o",) else 0.0
        assert fused["values"][k] == pytest.approx(only["sfm+o"]["values"][k] - bias)
    assert all(s == "sfm+o" for s in fused["sources"].values())
    assert all(fused["sigmas"][k] >= np.hypot(mf.FLOOR[k], mf.UNCHECKED[k]) - 1e-9 for k in mf.KEYS)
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
    from foot.io.mesh_io import save_mesh
    from foot.model.numpy_model import default_model

    v, f = default_model().posed(side="right")
    for method, s in (("o", 1.0), ("sfm", 1.02), ("sfm+o", 0.99)):
        (tmp_path / "recon" / method).mkdir(parents=True)
        save_mesh(tmp_path / "recon" / method / "mesh.ply", v * s, f)
    assert mf.main([f"recon={tmp_path / 'recon'}", f"out={tmp_path / 'm'}"]) == 0
    doc = json.loads((tmp_path / "m" / "measurements.json").read_text())
    assert set(doc["methods"]) == {"o", "sfm", "sfm+o"} and doc["side"] == "right"
    want = np.mean([doc["methods"][m]["length_mm"] for m in mf.SOURCE["length_mm"]]) - mf.BIAS["pred"]["length_mm"]
    assert doc["length_mm"] == pytest.approx(want)  # no config.json: taken for predictions
    o, sfm = doc["methods"]["o"]["length_mm"], doc["methods"]["sfm"]["length_mm"]
    assert doc["error_bars_mm"]["length_mm"] == pytest.approx(np.hypot(mf.FLOOR["length_mm"], mf.SCALE["length_mm"] * abs(o - sfm) / 2))
    assert (tmp_path / "m" / "landmarks.png").is_file() and "+-" in capsys.readouterr().out


def test_calibration_picks_the_source_its_bias_and_bars_that_cover_68_percent():
    """Synthetic benchmark records: FOCUS-SfM is 5 mm too large with 3 mm scatter, the others
    scatter 8 mm; leave-one-scan-out the calibration picks sfm, takes 5 mm off and gives
    bars that hold about 68 % of the errors."""
    from benchmarks._measure_calib import calibrate

    rng, rows = np.random.default_rng(0), []
    for i in range(40):
        scene = f"scan_0{6 + i % 2}_right_s{i}"
        for method, (bias, sd) in {"o": (0.0, 8.0), "sfm": (5.0, 3.0), "sfm+o": (-3.0, 8.0)}.items():
            rows.append({"scene": scene, "cameras": "sheet", "inputs": "pred", "method": method,
                         "key": "length_mm", "value": 260.0 + bias + rng.normal(0, sd), "truth": 260.0})
    cal = calibrate(rows, ["length_mm"])
    assert cal["source"]["length_mm"] == ("sfm",) and abs(cal["bias"]["length_mm"] - 5.0) < 0.5
    assert cal["loso"]["length_mm"][0] < 3.0 and 0.55 <= cal["coverage_loso"] <= 0.8


def test_where_the_methods_disagree_the_bar_follows_their_spread():
    """Errors that are about twice the methods' spread (one of two methods right, the other a
    few centimetres off in one run of five, as FOCUS-SfM on a foot seen in few photos): the
    SCALE of least negative log-likelihood is 2, whose bars hold every error within about one
    bar, where the sharpest bars that hold 68 % (the rule before) take SCALE 0.25 and leave the
    big misses several bars out."""
    from benchmarks._measure_calib import SCALES, best_scale, floor_for

    rng = np.random.default_rng(1)
    spread = np.where(np.arange(40) % 5 == 0, rng.uniform(5.0, 20.0, 40), rng.uniform(0.0, 0.5, 40))
    err = 2.0 * spread * rng.choice([-1.0, 1.0], 40) + rng.normal(0, 0.3, 40)

    def bars(sc):
        return np.hypot(floor_for(err, spread, sc), sc * spread)

    sharpest = min(SCALES, key=lambda sc: bars(sc).mean())
    assert sharpest == 0.25 and np.max(np.abs(err) / bars(sharpest)) > 4.0
    assert best_scale(err, spread) == 2.0 and np.max(np.abs(err) / bars(2.0)) < 1.5


def test_a_failed_fit_is_named_and_widens_the_bars(tmp_path):
    """FOCUS-O's mesh 5 cm under the floor (a failed fit) is left out, named in the warning,
    and with nothing to check SfM against the bars are the benchmark's unchecked ones."""
    from foot.io.mesh_io import save_mesh
    from foot.model.numpy_model import default_model

    v, f = default_model().posed(side="right")
    for method, dz in (("o", -0.05), ("sfm", 0.0), ("sfm+o", 0.0)):
        (tmp_path / "recon" / method).mkdir(parents=True)
        save_mesh(tmp_path / "recon" / method / "mesh.ply", v + [0.0, 0.0, dz], f)
    assert mf.main([f"recon={tmp_path / 'recon'}", f"out={tmp_path / 'm'}"]) == 0
    doc = json.loads((tmp_path / "m" / "measurements.json").read_text())
    assert set(doc["methods"]) == {"sfm", "sfm+o"} and "o" in doc["left_out"]
    assert "could not measure o" in doc["warning"] and "unchecked" in doc["warning"]
    for k in mf.KEYS:
        assert doc["error_bars_mm"][k] == pytest.approx(np.hypot(mf.FLOOR[k], mf.UNCHECKED[k]))


def test_a_hybrid_without_sfm_points_is_focus_o_and_checks_nothing(tmp_path):
    """When the reconstruction leaves FOCUS-SfM out, the hybrid is FOCUS-O's mesh (no
    points.ply beside it): its agreement with FOCUS-O is no check, so the bars are the
    unchecked ones and the warning says why; with SfM's points it is a check again."""
    from foot.io.mesh_io import save_mesh, save_points_ply
    from foot.model.numpy_model import default_model

    v, f = default_model().posed(side="right")
    for method in ("o", "sfm+o"):
        (tmp_path / "recon" / method).mkdir(parents=True)
        save_mesh(tmp_path / "recon" / method / "mesh.ply", v, f)
    assert mf.main([f"recon={tmp_path / 'recon'}", f"out={tmp_path / 'm'}"]) == 0
    doc = json.loads((tmp_path / "m" / "measurements.json").read_text())
    assert "FOCUS-SfM was left out" in doc["warning"] and "unchecked" in doc["warning"]
    k = "length_mm"
    assert doc["error_bars_mm"][k] == pytest.approx(np.hypot(mf.FLOOR[k], mf.UNCHECKED[k]))
    save_points_ply(tmp_path / "recon" / "sfm+o" / "points.ply", v, np.tile([0.0, 0.0, 1.0], (len(v), 1)))
    assert mf.main([f"recon={tmp_path / 'recon'}", f"out={tmp_path / 'm2'}"]) == 0
    doc = json.loads((tmp_path / "m2" / "measurements.json").read_text())
    assert doc["warning"] is None and doc["error_bars_mm"][k] == pytest.approx(mf.FLOOR[k])


def test_no_measurable_mesh_is_one_line_naming_each_reason(tmp_path, capsys):
    """Every mesh implausible (a fit from three disagreeing photos, 2.5 times a foot's height):
    exit status 2 with one error line that says why of each method, nothing written."""
    from foot.io.mesh_io import save_mesh
    from foot.model.numpy_model import default_model

    v, f = default_model().posed(side="right")
    for method in ("o", "sfm+o"):
        (tmp_path / "recon" / method).mkdir(parents=True)
        save_mesh(tmp_path / "recon" / method / "mesh.ply", v * [1.0, 1.0, 2.5], f)
    with pytest.raises(SystemExit) as exit_:
        mf.main([f"recon={tmp_path / 'recon'}", f"out={tmp_path / 'm'}"])
    assert exit_.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()[-1]
    assert err.startswith("error: measure_fuse: no mesh could be measured (o: ") and "sfm+o: " in err
    assert "high" in err and not (tmp_path / "m").exists()


def test_the_landmarks_are_those_of_the_method_most_measurements_come_from():
    per = _per({"o": _values(0.0), "sfm": _values(1.0), "sfm+o": _values(2.0)})
    counts = {m: sum(m in s for s in mf.SOURCE.values()) for m in per}
    assert mf.primary_method(per) == max(counts, key=counts.get)
    rest = {m: p for m, p in per.items() if m != mf.primary_method(per)}
    assert mf.primary_method(rest) in rest
    assert mf.primary_method({"sfm+o": per["sfm+o"]}) == "sfm+o"


def test_a_mesh_that_is_no_foot_in_metres_is_left_out(tmp_path):
    from foot.io.mesh_io import save_mesh
    from foot.model.numpy_model import default_model

    v, f = default_model().posed(side="right")
    for method, scale in (("o", 1.0), ("sfm", 1000.0), ("sfm+o", 1.0)):  # SfM in millimetres
        (tmp_path / method).mkdir(parents=True)
        save_mesh(tmp_path / method / "mesh.ply", v * scale, f)
    failed = {}
    per = mf.measure_meshes(tmp_path, failed=failed)
    assert set(per) == {"o", "sfm+o"} and "millimetres" in failed["sfm"]
