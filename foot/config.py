"""Frozen dataclass configs from and to plain dicts (YAML / hydra / JSON): the one builder of
every package's configs.

:func:`from_dict` builds nested dataclasses, turns lists into tuples, converts numbers to the
field's ``int`` / ``float`` / ``bool`` type (an error names the key and what it got), rejects
unknown keys by name, and runs the dataclass's ``validate()`` when it has one.
"""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any

_SCALARS = {"int": int, "float": float, "bool": bool}


def to_dict(cfg: Any) -> Any:
    """A dataclass config -> plain JSON-able dict (tuples become lists)."""
    if is_dataclass(cfg):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in fields(cfg)}
    if isinstance(cfg, (tuple, list)):
        return [to_dict(v) for v in cfg]
    return cfg


def from_dict(cls: type, d: Mapping | None) -> Any:
    """Build the (nested) frozen dataclass ``cls`` from a mapping (see module doc)."""
    d = dict(d or {})
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(d) - set(known))
    if unknown:
        raise ValueError(f"unknown {cls.__name__} keys {unknown}; known: {sorted(known)}")
    kwargs = {name: _value(known[name], value) for name, value in d.items()}
    obj = cls(**kwargs)
    if callable(getattr(obj, "validate", None)):
        obj.validate()
    return obj


def _default(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    return None


def _value(f: dataclasses.Field, value: Any) -> Any:
    default = _default(f)
    if is_dataclass(default) and (isinstance(value, Mapping) or hasattr(value, "items")):
        return from_dict(type(default), value)
    if isinstance(value, (list, tuple)) or type(value).__name__ == "ListConfig":
        return tuple(value)
    ann = f.type if isinstance(f.type, str) else f.type.__name__ if isinstance(f.type, type) else str(f.type)
    return _scalar(f.name, value, ann)


def _scalar(key: str, value: Any, annotation: str) -> Any:
    """``value`` as the ``int`` / ``float`` / ``bool`` field ``key`` wants (also inside
    ``Optional``); ValueError naming the key otherwise. Other annotations pass through."""
    ann = annotation.replace("typing.", "").strip()
    if ann.startswith("Optional[") and ann.endswith("]"):
        ann = ann[len("Optional["):-1]
    ann = ann.replace(" | None", "").replace("None | ", "")
    want = _SCALARS.get(ann)
    if want is None or value is None or type(value) is want:
        return value
    if want is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if want is int and isinstance(value, str) and value.strip().lstrip("-").isdigit():
        return int(value)
    if want is float and isinstance(value, str):
        try:
            return float(value)
        except ValueError:
            pass
    what = {int: "an integer", float: "a number", bool: "true or false"}[want]
    raise ValueError(f"{key}: expected {what}, got {value!r}")


def from_cli(cls: type, argv: list[str], usage: str) -> Any:
    """``key=value`` arguments (nested as ``a.b=v``, lists as ``[x,y]``; hydra's style) over
    ``cls``'s defaults -> a ``cls``. ``-h`` / ``--help`` prints ``usage`` and every key with
    its default and exits 0; a bad argument raises ValueError naming it."""
    import sys  # noqa: PLC0415

    from omegaconf import OmegaConf  # noqa: PLC0415

    if any(a in ("-h", "--help") for a in argv):
        print(help_text(cls, usage))
        sys.exit(0)
    bad = [a for a in argv if "=" not in a or a.startswith("=")]
    if bad:
        raise ValueError(f"arguments must be key=value, got {bad}")
    return from_dict(cls, OmegaConf.to_container(OmegaConf.from_dotlist(list(argv)), resolve=True))


def help_text(cls: type, usage: str) -> str:
    """``usage`` and every key of ``cls`` with its default (``a.b=value`` lines)."""
    keys = _flat(to_dict(cls())).items() if _has_defaults(cls) else []
    return usage.rstrip() + "\n\nkeys (defaults):\n" + "\n".join(f"  {k}={v}" for k, v in keys)


def _has_defaults(cls: type) -> bool:
    return all(f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING
               for f in fields(cls))


def _flat(d: Mapping, prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in d.items():
        if isinstance(v, Mapping):
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


#: the folder of the commands' hydra YAML files
CONF_DIR = Path(__file__).resolve().parents[1] / "conf"


def hydra_main(config_name: str, defaults: Mapping, task) -> None:
    """Run ``task(config_dict)`` as a hydra command of ``conf/CONFIG_NAME.yaml``.

    ``defaults`` (plain dicts of dataclass defaults, e.g. ``to_dict(TrainConfig())``) is
    registered as the config ``CONFIG_NAME_defaults``, which the YAML lists first under
    ``defaults:``: the dataclasses are the one source of every default and the YAML holds
    only what the command sets differently (plus hydra's own settings). Unknown keys are
    refused by hydra, naming the key."""
    import hydra  # noqa: PLC0415
    from hydra.core.config_store import ConfigStore  # noqa: PLC0415
    from omegaconf import OmegaConf  # noqa: PLC0415

    ConfigStore.instance().store(name=f"{config_name}_defaults", node=dict(defaults))

    @hydra.main(config_path=str(CONF_DIR), config_name=config_name, version_base=None)
    def _main(cfg) -> None:
        task(OmegaConf.to_container(cfg, resolve=True))

    _main()


def compose(config_name: str, defaults: Mapping, overrides: Mapping | None = None) -> dict:
    """What :func:`hydra_main` hands its task, without hydra: ``defaults`` merged with
    ``conf/CONFIG_NAME.yaml`` (less its ``hydra`` and ``defaults`` keys) and ``overrides``."""
    from omegaconf import OmegaConf  # noqa: PLC0415

    doc = OmegaConf.to_container(OmegaConf.load(CONF_DIR / f"{config_name}.yaml"))
    for key in ("hydra", "defaults"):
        doc.pop(key, None)
    merged = OmegaConf.merge(OmegaConf.create(dict(defaults)), doc, OmegaConf.create(dict(overrides or {})))
    return OmegaConf.to_container(merged, resolve=True)
