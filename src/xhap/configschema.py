"""Frozen dataclasses <-> TOML tables and dicts, validated field by field.

A field's ``metadata`` may carry ``choices`` (:func:`choice`) or a numeric ``range``
(:func:`bounds`); :func:`from_dict` checks every key, type and value and raises
:class:`~xhap.errors.ConfigError` naming the dotted key. A dataclass with a ``validate(prefix)``
method gets it called after construction (cross-field rules).
"""

from __future__ import annotations

import dataclasses
import math
import typing
from typing import Any

from .errors import ConfigError


def choice(*options: str):
    return {"choices": options}


def bounds(lo=None, hi=None, lo_open=False, hi_open=False):
    return {"range": (lo, hi, lo_open, hi_open)}


def from_dict(raw: dict[str, Any], cls: type, prefix: str = "") -> Any:
    """``cls`` from the table ``raw``. A dataclass that names a field in ``COMPONENT_TABLES``
    also takes sub-tables of any other name there (``[link.loss.every-tenth]``: a component's
    own parameters, checked against its constructor where the component is built)."""
    if not isinstance(raw, dict):
        raise ConfigError(prefix or "<root>", "must be a table")
    hints = typing.get_type_hints(cls)
    names = {f.name: f for f in dataclasses.fields(cls)}
    extra = getattr(cls, "COMPONENT_TABLES", None)
    for key in raw:
        component = bool(extra) and key not in names and isinstance(raw[key], dict)
        if key == extra or not (key in names or component):
            raise ConfigError(_join(prefix, key), f"unknown key (known: "
                              f"{', '.join(n for n in names if n != extra)})")
    values = {}
    if extra:        # hashable (a config is a cache key): ((name, ((key, value), ...)), ...)
        values[extra] = tuple((k, tuple(_plain_table(_join(prefix, k), v).items()))
                              for k, v in raw.items() if k not in names)
    for name, f in names.items():
        key = _join(prefix, name)
        typ = hints[name]
        if name not in raw or name == extra:
            continue
        value = raw[name]
        if dataclasses.is_dataclass(typ):
            values[name] = from_dict(value, typ, key)
            continue
        values[name] = check_scalar(key, value, typ, f.metadata)
    obj = cls(**values)
    if hasattr(obj, "validate"):
        obj.validate(prefix or "<root>")
    return obj


def _plain_table(key: str, table: dict) -> dict:
    """A component's table: keys to numbers, strings, booleans or lists of them (tuples)."""
    for k, v in table.items():
        items = v if isinstance(v, (list, tuple)) else [v]
        if isinstance(v, dict) or not all(isinstance(x, (int, float, str, bool))
                                          for x in items):
            raise ConfigError(_join(key, k), f"expected a number, string, boolean or a list "
                                             f"of them, got {v!r}")
    return {k: tuple(v) if isinstance(v, list) else v for k, v in table.items()}


def check_scalar(key: str, value: Any, typ: type, meta) -> Any:
    if typ is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(key, f"expected a number, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(key, f"must be finite, got {value!r}")
    elif typ is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(key, f"expected an integer, got {value!r}")
    elif typ is str:
        if not isinstance(value, str):
            raise ConfigError(key, f"expected a string, got {value!r}")
    elif typ is bool:
        if not isinstance(value, bool):
            raise ConfigError(key, f"expected true or false, got {value!r}")
    elif typing.get_origin(typ) is tuple:
        if not isinstance(value, (list, tuple)):
            raise ConfigError(key, f"expected a list, got {value!r}")
        inner = typing.get_args(typ)[0]
        value = tuple(check_scalar(f"{key}[{i}]", v, inner, {}) for i, v in enumerate(value))
    if "choices" in meta and value not in meta["choices"]:
        raise ConfigError(key, f"must be one of {', '.join(meta['choices'])}, got {value!r}")
    if "range" in meta:
        lo, hi, lo_open, hi_open = meta["range"]
        items = value if isinstance(value, tuple) else (value,)
        for v in items:
            if lo is not None and (v < lo or (lo_open and v == lo)):
                raise ConfigError(key, f"must be {'>' if lo_open else '>='} {lo}, got {v!r}")
            if hi is not None and (v > hi or (hi_open and v == hi)):
                raise ConfigError(key, f"must be {'<' if hi_open else '<='} {hi}, got {v!r}")
    return value


def to_dict(obj: Any) -> dict[str, Any]:
    out = {}
    extra = getattr(type(obj), "COMPONENT_TABLES", None)
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if f.name == extra:                  # the components' tables sit beside the keys
            out.update({k: {a: list(b) if isinstance(b, tuple) else b for a, b in t}
                        for k, t in v})
            continue
        out[f.name] = to_dict(v) if dataclasses.is_dataclass(v) else (
            list(v) if isinstance(v, tuple) else v)
    return out


def to_toml(obj: Any) -> str:
    lines: list[str] = []
    tables: list[tuple[str, Any]] = []
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if dataclasses.is_dataclass(v):
            tables.append((f.name, v))
        else:
            lines.append(f"{f.name} = {_toml_value(v)}")
    for name, sub in tables:
        _toml_table(lines, name, sub)
    return "\n".join(lines) + "\n"


def _toml_table(lines: list[str], name: str, obj: Any) -> None:
    lines.append("")
    lines.append(f"[{name}]")
    doc = (type(obj).__doc__ or "").strip().splitlines()
    if doc:
        lines.append(f"# {doc[0]}")
    subs, comps = [], ()
    extra = getattr(type(obj), "COMPONENT_TABLES", None)
    for f in dataclasses.fields(obj):
        v = getattr(obj, f.name)
        if f.name == extra:
            comps = v
            continue
        if dataclasses.is_dataclass(v):
            subs.append((f"{name}.{f.name}", v))
            continue
        meta = f.metadata
        note = ""
        if "choices" in meta:
            note = "  # one of: " + ", ".join(meta["choices"])
        lines.append(f"{f.name} = {_toml_value(v)}{note}")
    for sub_name, sub in subs:
        _toml_table(lines, sub_name, sub)
    for comp, table in comps:
        lines += ["", f"[{name}.{comp}]"] + [f"{k} = {_toml_value(v)}" for k, v in table]


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, float):
        return repr(v)
    return str(v)


def _join(prefix: str, key: str) -> str:
    return f"{prefix}.{key}" if prefix else key


def undot(changes: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in changes.items():
        parts = key.split(".")
        node = out
        for p in parts[:-1]:
            node = node.setdefault(p, {})
        node[parts[-1]] = value
    return out


def merge(base: dict[str, Any], changes: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in changes.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge(out[k], v)
        else:
            out[k] = v
    return out
