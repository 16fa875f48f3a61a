"""benchmarks.learning_curve: a chain of runs (each from the one before) is one curve whose
core-hours add up."""
import json

import pytest

from benchmarks.learning_curve import chained, main, read_curve


def _run(folder, rows):
    folder.mkdir()
    (folder / "metrics.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    return folder


def test_a_chain_adds_each_runs_core_hours_to_those_before(tmp_path):
    a = _run(tmp_path / "a", [{"step": 1, "train_s": 1800, "cpu_cores": 2, "toc_err_median": 0.2},
                              {"step": 2, "train_s": 3600, "cpu_cores": 2, "toc_err_median": 0.1}])
    b = _run(tmp_path / "b", [{"step": 1, "train_s": 900, "cpu_cores": 2, "toc_err_median": 0.09}])
    rows = chained([a, b], start_h=3.0)
    assert [r["core_h"] for r in rows] == pytest.approx([4.0, 5.0, 5.5])
    assert [r["run"] for r in rows] == ["a", "a", "b"]
    assert read_curve(b)[0]["core_h"] == pytest.approx(0.5)  # alone, from zero
    with pytest.raises(FileNotFoundError, match="no metrics.jsonl"):
        chained([a, tmp_path / "missing"])


def test_a_folder_that_is_no_run_is_one_error_line(tmp_path, capsys):
    """A run folder without metrics.jsonl ends the command with one error line, exit 2."""
    with pytest.raises(SystemExit) as done:
        main([f"runs=[{tmp_path}]"])
    assert done.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ") and "metrics.jsonl" in err[0], err
