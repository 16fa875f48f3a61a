"""Frozen dataclass configs from and to plain dicts (YAML / hydra / JSON), for every package."""
from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any


def to_dict(cfg: Any) -> Any:
    """A dataclass config -> plain JSON-able dict (tuples become lists)."""
    if is_dataclass(cfg):
        return {f.name: to_dict(getattr(cfg, f.name)) for f in fields(cfg)}
    if isinstance(cfg, (tuple, list)):
        return [to_dict(v) for v in cfg]
    return cfg


def from_dict(cls: type, d: dict | None) -> Any:
    """Build a (nested) frozen config from a dict, rejecting unknown keys."""
    d = dict(d or {})
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(d) - set(known))
    if unknown:
        raise ValueError(f"unknown {cls.__name__} keys {unknown}; known: {sorted(known)}")
    kwargs = {}
    defaults = cls()
    for name, f in known.items():
        if name not in d:
            continue
        cur = getattr(defaults, name)
        val = d[name]
        if is_dataclass(cur):
            kwargs[name] = from_dict(type(cur), val)
        elif isinstance(cur, tuple):
            kwargs[name] = tuple(val)
        else:
            kwargs[name] = type(cur)(val) if cur is not None else val
    return cls(**kwargs)
