"""Every hydra command (foot.config_hydra.hydra_main) ends bad keys in one error line naming the key,
exit status 2 and nothing written; Ctrl-C in one line and exit status 130."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from foot.config_hydra import precheck
from tests.helpers.commands import defaults

ROOT = Path(__file__).resolve().parents[1]
COMMANDS = ["train", "predict", "dataset", "scene", "reconstruct", "reconstruct_eval"]


@pytest.fixture(autouse=True)
def _store():
    """hydra's config store holds each command's defaults, as hydra_main registers them."""
    from hydra.core.config_store import ConfigStore

    for name in COMMANDS:
        ConfigStore.instance().store(name=f"{name}_defaults", node=defaults(name))


@pytest.mark.parametrize("name", COMMANDS)
@pytest.mark.parametrize("arg, match", [
    ("bogus=1", "unknown key 'bogus' in 'bogus=1'"),
    ("+bogus.deeper=1", "unknown key 'bogus.deeper'"),
    ("KEY=[1", "malformed argument 'KEY=\\[1'"),
    ("KEY", "malformed argument 'KEY'"),
    ("KEY=abc", "KEY: expected an integer, got 'abc'"),
])
def test_bad_keys_are_named_before_hydra_runs(name, arg, match):
    key = "batch_size" if name == "predict" else "seed"  # an integer key of each command
    with pytest.raises(ValueError, match=match.replace("KEY", key)) as e:
        precheck(name, defaults(name), [arg.replace("KEY", key)])
    assert "\n" not in str(e.value)


def test_a_comma_outside_quotes_is_named_not_swept(tmp_path):
    """``method=o,sfm+o`` is a hydra sweep, which none of these commands runs without -m: one
    line that shows the spelling that works for the key (quotes for text, brackets for a
    list), which then passes."""
    with pytest.raises(ValueError, match=r"argument 'method=o,sfm\+o': a comma .*quote the value \(\"method='o,sfm\+o'\""):
        precheck("reconstruct", defaults("reconstruct"), ["method=o,sfm+o"])
    precheck("reconstruct", defaults("reconstruct"), [f"scene={tmp_path}", "method='o,sfm+o'"])
    with pytest.raises(ValueError, match=r"give a list \(more_data=\[a,b\]\)"):
        precheck("train", defaults("train"), ["more_data=a,b"])


def test_a_nested_unknown_key_and_a_good_config_with_its_run_folder(tmp_path):
    with pytest.raises(ValueError, match="unknown key 'sfm.bogus'"):
        precheck("reconstruct", defaults("reconstruct"), ["sfm.bogus=1"])
    assert precheck("train", defaults("train"), [f"out={tmp_path}/t", "steps=5"]) == tmp_path / "t"
    assert precheck("train", defaults("train"), ["--help"]) is None


def _cli(*args, cwd=ROOT) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", *args], cwd=cwd, capture_output=True, text=True, timeout=300)


@pytest.mark.parametrize("module", ["reconstruct", "reconstruct.eval"])
def test_the_commands_say_one_line_and_exit_2(module, tmp_path):
    r = _cli(module, "bogus=1", cwd=tmp_path)
    assert r.returncode == 2 and r.stderr.strip().splitlines() == [
        f"error: unknown key 'bogus' in 'bogus=1' (python -m {module} --help lists the keys)"]
    assert list(tmp_path.iterdir()) == []


def test_a_failed_train_leaves_no_hydra_folder_or_log(tmp_path):
    for args in (["steps=abc"], [f"data={tmp_path / 'none'}"]):
        r = _cli("train", f"out={tmp_path / 'run'}", *args)
        assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1, r.stderr
        assert not (tmp_path / "run").exists(), list((tmp_path / "run").rglob("*"))
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "notes.txt").write_text("mine")
    r = _cli("train", f"out={tmp_path / 'run'}", f"data={tmp_path / 'none'}")
    assert r.returncode == 2 and sorted(p.name for p in (tmp_path / "run").iterdir()) == ["notes.txt"]


def test_ctrl_c_is_one_line_and_exit_130(capsys):
    from foot.errors import cli_errors

    with pytest.raises(SystemExit) as e:
        with cli_errors():
            raise KeyboardInterrupt
    assert e.value.code == 130 and capsys.readouterr().err == "interrupted\n"


@pytest.mark.parametrize("module", ["reconstruct", "reconstruct.measure"])
def test_help_into_a_closed_pipe_ends_quietly(module):
    """``--help | head`` closes the pipe before the text is written: no traceback, exit 1."""
    read, write = os.pipe()
    os.close(read)
    try:
        r = subprocess.run([sys.executable, "-m", module, "--help"], cwd=ROOT, stdout=write,
                           stderr=subprocess.PIPE, text=True, timeout=300)
    finally:
        os.close(write)
    assert r.returncode == 1 and r.stderr == ""


def test_an_unexpected_exception_is_one_line_and_exit_1(capsys, monkeypatch):
    from foot.config_hydra import internal_errors

    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    with pytest.raises(SystemExit) as e:
        with internal_errors("python -m reconstruct"):
            raise IndexError("index 5 is out of bounds for axis 0 with size 5\nmore")
    err = capsys.readouterr().err
    assert e.value.code == 1 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("error: internal error: IndexError: index 5 is out") and "python -m reconstruct" in err


def test_a_steps_own_error_line_is_found_in_its_log(tmp_path):
    from pipeline.runcmd import error_reason

    log = tmp_path / "x.log"
    log.write_text("Traceback (most recent call last):\n  File x\nValueError: bad\n\n"
                   "Set the environment variable HYDRA_FULL_ERROR=1 for a complete stack trace.\n")
    assert error_reason(log) == "ValueError: bad"
    log.write_text("step 1\nerror: poses: no sheet\nwarning: late\n")
    assert error_reason(log) == "poses: no sheet"


def test_cli_errors_turn_a_bug_into_one_line_and_exit_1(capsys, monkeypatch):
    from foot.errors import cli_errors

    monkeypatch.delenv("FOOT_TRACEBACK", raising=False)
    monkeypatch.delenv("HYDRA_FULL_ERROR", raising=False)
    with pytest.raises(SystemExit) as e:
        with cli_errors():
            [][5]
    err = capsys.readouterr().err
    assert e.value.code == 1 and err.startswith("error: internal error: IndexError: list index out of range")
    monkeypatch.setenv("FOOT_TRACEBACK", "1")
    with pytest.raises(IndexError):
        with cli_errors():
            [][5]
