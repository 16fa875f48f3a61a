"""Frozen dataclass configs from and to plain dicts (YAML / hydra / JSON): the one builder of
every package's configs.

:func:`from_dict` builds nested dataclasses (a nested group's missing keys are those of the
field's default, e.g. ``DemoConfig.scene``'s 15 views, not of its class), turns lists into
tuples, converts numbers to the field's ``int`` / ``float`` / ``bool`` type (an error names
the key and what it got), rejects unknown keys by name, and runs the dataclass's
``validate()`` when it has one.
"""
from __future__ import annotations

import ast
import dataclasses
import inspect
import json
import sys
import textwrap
from collections.abc import Mapping, Sequence
from dataclasses import fields, is_dataclass
from typing import Any

import yaml
from omegaconf import OmegaConf
from omegaconf.errors import OmegaConfBaseException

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
        return from_dict(type(default), _over(to_dict(default), value))  # the field's defaults, not the class's
    ann = f.type if isinstance(f.type, str) else f.type.__name__ if isinstance(f.type, type) else str(f.type)
    if isinstance(value, (list, tuple)) or type(value).__name__ == "ListConfig":
        if _is_scalar(ann):
            raise ValueError(f"{f.name}: expected one {ann.replace('Optional[', '').rstrip(']')} value, "
                             f"got a list {list(value)}")
        return tuple(value)
    return _scalar(f.name, value, ann)


def _is_scalar(annotation: str) -> bool:
    """Whether a field annotation is one plain value (str, int, float, bool, maybe Optional)."""
    ann = annotation.replace("typing.", "").replace(" | None", "").replace("None | ", "").strip()
    ann = ann[len("Optional["):-1] if ann.startswith("Optional[") and ann.endswith("]") else ann
    return ann in ("str", "int", "float", "bool")


def _over(base: dict, values: Mapping) -> dict:
    """``values`` over ``base``, nested mappings merged key by key."""
    out = dict(base)
    for k, v in values.items():
        out[k] = _over(out[k], v) if isinstance(out.get(k), dict) and hasattr(v, "items") else v
    return out


def _scalar(key: str, value: Any, annotation: str) -> Any:
    """``value`` as the ``int`` / ``float`` / ``bool`` field ``key`` wants (also inside
    ``Optional``; a number given to a ``str`` field becomes its text); ValueError naming the
    key otherwise. Other annotations pass through."""
    ann = annotation.replace("typing.", "").strip()
    if ann.startswith("Optional[") and ann.endswith("]"):
        ann = ann[len("Optional["):-1]
    ann = ann.replace(" | None", "").replace("None | ", "")
    if ann == "str" and isinstance(value, (int, float)) and not isinstance(value, bool):
        return str(value)  # ``name=7`` on a command line: YAML reads a number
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


def from_cli(cls: type, argv: list[str], usage: str, base: Mapping | None = None) -> Any:
    """``key=value`` arguments (nested as ``a.b=v``, lists as ``[x,y]``; hydra's style) over
    ``base`` (e.g. a YAML file's values, default none) over ``cls``'s defaults -> a ``cls``:
    the one parser of every command that is not a hydra stage command. ``-h`` / ``--help``
    prints ``usage`` and every key with its default and documentation, and exits 0. One value
    given to a key whose default is a list is a list of one (``ckpts=a.ckpt``). A bad argument
    (not ``key=value``, an unknown key, a value of the wrong type, one the class's
    ``validate()`` refuses) raises ValueError with one line naming it."""
    argv = list(argv)
    if any(a in ("-h", "--help") for a in argv):
        print(help_text(cls, usage))
        sys.exit(0)
    bad = [a for a in argv if "=" not in a or a.startswith("=")]
    if bad:
        raise ValueError(f"arguments must be key=value, got {bad}")
    known = to_dict(cls()) if _has_defaults(cls) else {f.name: None for f in fields(cls)}
    for a in argv:
        if not _has_key(known, a.split("=", 1)[0]):
            raise ValueError(f"unknown key {a.split('=', 1)[0]!r} in {a!r} (--help lists the keys)")
    try:
        args = OmegaConf.to_container(OmegaConf.from_dotlist(argv), resolve=True)
        _listify(known, args)
        merged = OmegaConf.merge(OmegaConf.create(dict(base)), OmegaConf.create(args)) if base else args
        values = OmegaConf.to_container(merged, resolve=True) if base else merged
    except (yaml.YAMLError, OmegaConfBaseException) as e:
        why = " ".join(str(e).split())[:200]
        raise ValueError(f"malformed argument in {argv}: {why}") from None
    return from_dict(cls, values)


def _listify(defaults: Mapping, values: dict) -> None:
    """In place: a single value in ``values`` whose default in ``defaults`` is a list becomes
    a list of one."""
    for key, value in values.items():
        default = defaults.get(key)
        if isinstance(default, list) and value is not None and not isinstance(value, (list, Mapping)):
            values[key] = [value]
        elif isinstance(default, Mapping) and isinstance(value, dict):
            _listify(default, value)


def help_text(cls: type, usage: str) -> str:
    """``usage``, then every key of ``cls`` as ``a.b=default`` (written as it would be typed)
    with its documentation (:func:`field_docs`) under it."""
    keys = _flat(to_dict(cls())).items() if _has_defaults(cls) else [(f.name, None) for f in fields(cls)]
    return usage.rstrip() + "\n\nkeys (defaults):\n" + _key_lines(keys, field_docs(cls))


def _key_lines(keys, docs: Mapping[str, str]) -> str:
    """``  a.b=value`` lines, each key's documentation wrapped under it; a documented group
    gets an ``  a.*`` line with its documentation before its first key."""
    def doc(key: str) -> list[str]:
        text = " ".join(docs.get(key, "").split())
        return textwrap.wrap(text, 96, initial_indent=" " * 6, subsequent_indent=" " * 6) if text else []

    lines, groups = [], set()
    for k, v in keys:
        parts = k.split(".")
        for i in range(1, len(parts)):
            group = ".".join(parts[:i])
            if group not in groups:
                groups.add(group)
                if docs.get(group):
                    lines += [f"  {group}.*", *doc(group)]
        lines += [f"  {k}={_typed(v)}", *doc(k)]
    return "\n".join(lines)


def _typed(value: Any, in_list: bool = False) -> str:
    """A default as it is typed on the command line (``true``, ``null``, ``[a,b]``; quoted
    where YAML would read it as something else, or it holds a space)."""
    if isinstance(value, bool) or value is None:
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_typed(v, True) for v in value) + "]"
    if isinstance(value, str):
        try:
            plain = yaml.safe_load(f"[{value}]" if in_list else value) == ([value] if in_list else value)
        except yaml.YAMLError:
            plain = False
        return value if plain and " " not in value else json.dumps(value)
    return str(value)


def field_docs(cls: type) -> dict[str, str]:
    """Each field's documentation, keyed ``name`` (``a.b`` for nested dataclass fields): the
    string literal right after the field in the class body, as reconstruct/config.py writes
    them (a subclass's own literal over its base classes'); fields without one are left out."""
    docs = {}
    for klass in reversed([k for k in cls.__mro__ if is_dataclass(k)]):
        try:
            tree = ast.parse(textwrap.dedent(inspect.getsource(klass)))
        except (OSError, TypeError, SyntaxError):
            continue
        body = tree.body[0].body if tree.body and isinstance(tree.body[0], ast.ClassDef) else []
        for node, after in zip(body, body[1:]):
            if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name) and isinstance(after, ast.Expr)
                    and isinstance(after.value, ast.Constant) and isinstance(after.value.value, str)):
                docs[node.target.id] = inspect.cleandoc(after.value.value)
    for f in fields(cls):
        default = _default(f)
        if is_dataclass(default):
            docs.update({f"{f.name}.{k}": v for k, v in field_docs(type(default)).items()})
    return docs


def cli_args(cfg: Any, keys: Sequence[str] = ()) -> list[str]:
    """The config dataclass ``cfg`` as its command's ``key=value`` arguments (hydra's and
    :func:`from_cli`'s syntax; nested keys dotted, values as ``--help`` writes them): the
    (dotted) ``keys`` named, in that order, then every other key whose value differs from
    the class's default, in field order. ``cli_args(c)`` is the shortest command line that
    gives ``c``; the command reads the arguments back into ``cfg``. ValueError names a key
    of ``keys`` that ``cfg`` does not have."""
    values, defaults = _flat(to_dict(cfg)), _flat(to_dict(type(cfg)()))
    unknown = [k for k in keys if k not in values]
    if unknown:
        raise ValueError(f"{type(cfg).__name__} has no keys {unknown}")
    rest = [k for k, v in values.items() if k not in keys and (k not in defaults or v != defaults[k])]
    return [f"{k}={_typed(values[k])}" for k in (*keys, *rest)]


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


def _has_key(cfg: Mapping, dotted: str) -> bool:
    node = cfg
    for part in dotted.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return False
        node = node[part]
    return True
