"""The hydra commands of every package: :func:`hydra_main` runs a command over its config
dataclass and ``conf/NAME.yaml`` (type checks before hydra starts, one error line, no stray
run folders), :func:`compose` builds the same config without running, :func:`hydra_help`
lists its keys. The dataclass side (from_dict, from_cli, field_docs) is :mod:`foot.config`.
"""
from __future__ import annotations

import os
import shutil
import string
import sys
from collections.abc import Mapping, Sequence
from contextlib import contextmanager
from pathlib import Path

import hydra
from hydra import compose as hydra_compose, initialize_config_dir
from hydra.core.config_store import ConfigStore
from hydra.core.hydra_config import HydraConfig
from hydra.core.override_parser.overrides_parser import OverridesParser
from hydra.errors import HydraException
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

from foot.config import _SCALARS, _flat, _has_key, _key_lines, _scalar, field_docs, to_dict
from foot.errors import cli_errors, internal_line

#: the folder of the commands' hydra YAML files
CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def hydra_main(config_name: str, defaults: Mapping | type, task, check=None) -> None:
    """Run ``task(config_dict)`` as a hydra command of ``conf/CONFIG_NAME.yaml``.

    ``defaults`` is the command's config dataclass (or a plain dict of its defaults, e.g.
    ``to_dict(TrainConfig())``); its defaults are registered as the config
    ``CONFIG_NAME_defaults``, which the YAML lists first under ``defaults:``: the dataclasses
    are the one source of every default and the YAML holds only hydra's own settings and
    what a preset sets differently (``tests/test_config.py`` enforces it). ``-h`` /
    ``--help`` prints the YAML's ``hydra.help.template`` with ``$CONFIG`` as every key
    (``a.b=value``, the arguments applied) and, given the dataclass, its documentation
    (:func:`hydra_help`).

    Before hydra writes anything (its run folder, ``.hydra/``, the job log): a malformed or
    unknown key, or a config that ``check(config_dict)`` refuses (it raises ValueError, e.g.
    by building the command's dataclass), ends the command with one ``error:`` line naming
    the key and exit status 2. A run that fails afterwards removes the ``.hydra/`` folder and
    job log it wrote (and its run folder when that is left empty); Ctrl-C ends it with one
    line and exit status 130."""
    docs = field_docs(defaults) if isinstance(defaults, type) else {}
    defaults = to_dict(defaults()) if isinstance(defaults, type) else dict(defaults)
    ConfigStore.instance().store(name=f"{config_name}_defaults", node=defaults)
    written: dict = {}

    @hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base=None)
    def _main(cfg) -> None:
        written.update(_hydra_outputs())
        with internal_errors(_cmd(config_name)):
            task(OmegaConf.to_container(cfg, resolve=True))

    argv = sys.argv[1:]
    if any(a in ("-h", "--help") for a in argv):
        with cli_errors():
            print(hydra_help(config_name, [a for a in argv if not a.startswith("-")], docs), flush=True)
        sys.exit(0)
    with cli_errors():
        run_dir = precheck(config_name, defaults, argv, check)
    before = _existing(run_dir)
    try:
        with cli_errors():
            _main()
    except SystemExit as e:
        if e.code not in (None, 0):
            _remove_new(written, before)
        raise


def hydra_help(config_name: str, overrides: Sequence[str] = (), docs: Mapping[str, str] | None = None) -> str:
    """A hydra command's ``--help``: ``hydra.help.template`` of ``conf/CONFIG_NAME.yaml``
    with ``$CONFIG`` replaced by every key of the config hydra composes (with ``overrides``)
    as ``a.b=value`` lines, each with its documentation from ``docs`` (:func:`field_docs`)
    under it. The command's defaults must be registered (:func:`hydra_main` does)."""
    config, template = _compose_with_hydra(config_name, list(overrides), "hydra.help.template")
    listing = _key_lines(_flat(config).items(), docs or {})
    return string.Template(template or f"{_cmd(config_name)}\n\n$CONFIG").safe_substitute(CONFIG=listing)


@contextmanager
def internal_errors(command: str):
    """An exception the command did not expect ends it with one ``error:`` line
    (:func:`foot.errors.internal_line`) and exit status 1 instead of hydra's traceback;
    ``FOOT_TRACEBACK=1`` or ``HYDRA_FULL_ERROR=1`` shows the traceback."""
    try:
        yield
    except Exception as e:  # noqa: BLE001
        if os.environ.get("FOOT_TRACEBACK") == "1" or os.environ.get("HYDRA_FULL_ERROR") == "1":
            raise
        print(f"error: {internal_line(e)} [{command}]", file=sys.stderr)
        raise SystemExit(1) from None


#: hydra's flags that print something instead of running (its own checks apply)
_INFO_FLAGS = ("-h", "--help", "--hydra-help", "--version", "-c", "--cfg", "-i", "--info",
               "-sc", "--shell-completion", "-cp", "--config-path", "-cn", "--config-name",
               "-cd", "--config-dir", "-p", "--package", "--experimental-rerun")


def precheck(config_name: str, defaults: Mapping, argv: list[str], check=None):
    """Refuse malformed and unknown keys of a hydra command's ``argv`` (ValueError naming the
    argument), compose its config as hydra will and run ``check`` on it; the run folder it
    will write (a Path), or None when hydra's own flags or a sweep are in ``argv``."""
    flags = [a for a in argv if a.startswith("-")]
    if any(a.split("=", 1)[0] in _INFO_FLAGS for a in flags):
        return None
    args = [a for a in argv if not a.startswith("-")]
    parser, known = OverridesParser.create(), compose(config_name, defaults)
    multirun = any(a in ("-m", "--multirun") for a in flags)
    for a in args:
        o = _parse(parser, a)
        key = o.key_or_group
        if not key.startswith("hydra") and not _has_key(known, key):
            raise ValueError(f"unknown key {key!r} in {a!r} ({_cmd(config_name)} --help lists the keys)")
        if o.is_sweep_override() and not multirun:
            value = a.split("=", 1)[-1]
            listed = isinstance(_flat(known).get(key), (list, tuple))
            raise ValueError(f"argument {a!r}: a comma outside quotes or brackets asks hydra for a sweep "
                             f"(-m): " + (f"give a list ({key}=[{value}])" if listed else f"quote the value "
                                           f"(\"{key}='{value}'\" in the shell)"))
    if multirun:
        return None
    cfg, run_dir = _compose_with_hydra(config_name, args)
    check_types(known, cfg)
    if check is not None:
        check(cfg)
    return run_dir


def check_types(defaults: Mapping, config: Mapping, prefix: str = "") -> None:
    """ValueError naming the first key of ``config`` whose value is not of its default's
    type (int, float, bool; a number for a float), e.g. ``n: expected an integer, got 'abc'``."""
    for key, default in defaults.items():
        if key not in config:
            continue
        if isinstance(default, Mapping) and isinstance(config[key], Mapping):
            check_types(default, config[key], f"{prefix}{key}.")
        elif type(default).__name__ in _SCALARS:
            _scalar(f"{prefix}{key}", config[key], type(default).__name__)


def _parse(parser, arg: str):
    """One hydra override, or ValueError naming it and what is wrong."""
    try:
        return parser.parse_override(arg)
    except HydraException as e:
        why = str(e).strip().splitlines()[0] if str(e).strip() else "cannot be parsed"
        raise ValueError(f"malformed argument {arg!r}: {why} (arguments are key=value, lists as "
                         "key=[a,b], text with spaces or commas in quotes)") from None


def _cmd(config_name: str) -> str:
    return {"dataset": "python -m synth.dataset", "scene": "python -m synth.scene", "predict":
            "python -m train.predict", "reconstruct_eval": "python -m reconstruct.eval"}.get(
                config_name, f"python -m {config_name}")


def _compose_with_hydra(config_name: str, overrides: list[str], select: str = "hydra.run.dir"):
    """``(config dict, the hydra setting SELECT)`` composed by hydra itself, with nothing
    written; the run folder (a Path or None) for the default ``select``. hydra's own
    refusals become ValueError with their first line."""
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base=None):
            cfg = hydra_compose(config_name, overrides=overrides, return_hydra_config=True)
        try:
            value = OmegaConf.select(cfg, select)
        except OmegaConfBaseException:
            value = None
        keys = [k for k in cfg if k != "hydra"]
        config = OmegaConf.to_container(OmegaConf.masked_copy(cfg, keys), resolve=True)
    except (HydraException, OmegaConfBaseException) as e:
        raise ValueError(str(e).strip().splitlines()[0]) from None
    if select == "hydra.run.dir":
        value = Path(value) if value else None
    return config, value


def _hydra_outputs() -> dict:
    """What hydra wrote for the running job: its run folder, ``.hydra/`` and job log."""
    h = HydraConfig.get()
    run = Path(h.runtime.output_dir)
    out = {"run": run, "log": run / f"{h.job.name}.log"}
    if h.output_subdir:
        out["subdir"] = run / h.output_subdir
    return out


def _existing(run_dir) -> set:
    """The paths of a run folder (and its ancestors) that exist before hydra runs."""
    if run_dir is None:
        return set()
    run_dir = Path(run_dir).absolute()
    found = {p for p in (run_dir, *run_dir.parents) if p.exists()}
    if run_dir.is_dir():
        found |= {p.absolute() for p in run_dir.iterdir()}
    return found


def _remove_new(written: dict, before: set) -> None:
    """Remove what a failed hydra run wrote that was not there before: ``.hydra/``, the job
    log, and the run folder (and new parents) when left empty."""
    if not written:
        return
    for key in ("subdir", "log"):
        p = written.get(key)
        if p is not None and p.absolute() not in before and p.exists():
            shutil.rmtree(p) if p.is_dir() else p.unlink()
    run = written["run"].absolute()
    for d in (run, *run.parents):
        if d in before or not d.is_dir() or any(d.iterdir()):
            break
        d.rmdir()


def compose(config_name: str, defaults: Mapping, overrides: Mapping | None = None) -> dict:
    """What :func:`hydra_main` hands its task, without hydra: ``defaults`` merged with
    ``conf/CONFIG_NAME.yaml`` (less its ``hydra`` and ``defaults`` keys) and ``overrides``."""
    doc = OmegaConf.to_container(OmegaConf.load(CONF_DIR / f"{config_name}.yaml"))
    for key in ("hydra", "defaults"):
        doc.pop(key, None)
    merged = OmegaConf.merge(OmegaConf.create(dict(defaults)), doc, OmegaConf.create(dict(overrides or {})))
    return OmegaConf.to_container(merged, resolve=True)
