"""Frozen config dataclasses <-> JSON-ready dicts, strictly typed (unknown or missing keys are errors).

Handles nested dataclasses, ``tuple[X, ...]``, ``X | None``, ``Literal[...]``, bool, int, float and
str fields, which is everything the stage configs use.
"""

from __future__ import annotations

import dataclasses
import types
import typing
from typing import Any

from repho.errors import RephoError


def to_dict(cfg: Any) -> dict[str, Any]:
    """A JSON-ready dict of a dataclass instance (tuples become lists)."""
    out: dict[str, Any] = {}
    for f in dataclasses.fields(cfg):
        out[f.name] = _plain(getattr(cfg, f.name))
    return out


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return to_dict(value)
    if isinstance(value, (tuple, list)):
        return [_plain(v) for v in value]
    return value


def from_dict(cls: type, data: Any, where: str) -> Any:
    """Build ``cls`` from ``data``; every field must be present and well typed (``where`` names it)."""
    if not isinstance(data, dict):
        raise RephoError(f"{where}: expected an object, got {type(data).__name__}")
    hints = typing.get_type_hints(cls)
    names = [f.name for f in dataclasses.fields(cls) if f.init]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise RephoError(f"{where}: unknown keys {unknown}; known: {names}")
    missing = [n for n in names if n not in data]
    if missing:
        raise RephoError(f"{where}: missing keys {missing}")
    return cls(**{n: coerce(data[n], hints[n], f"{where}.{n}") for n in names})


def coerce(value: Any, tp: Any, where: str) -> Any:
    """``value`` checked against and converted to the annotation ``tp``."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if dataclasses.is_dataclass(tp):
        return from_dict(tp, value, where)
    if origin in (typing.Union, types.UnionType):
        if value is None:
            if type(None) in args:
                return None
            raise RephoError(f"{where}: must not be null")
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return coerce(value, arg, where)
            except RephoError as exc:
                errors.append(str(exc))
        raise RephoError(errors[0] if len(errors) == 1 else f"{where}: {value!r} matches none of {args}")
    if origin is typing.Literal:
        if value in args:
            return value
        raise RephoError(f"{where}: {value!r} is not one of {list(args)}")
    if origin is tuple:
        if not isinstance(value, (list, tuple)):
            raise RephoError(f"{where}: expected a list, got {value!r}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(args) != len(value):
            raise RephoError(f"{where}: expected {len(args)} items, got {len(value)}")
        return tuple(coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if tp is bool:
        if isinstance(value, bool):
            return value
        raise RephoError(f"{where}: expected true or false, got {value!r}")
    if tp is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
        raise RephoError(f"{where}: expected an integer, got {value!r}")
    if tp is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
        raise RephoError(f"{where}: expected a number, got {value!r}")
    if tp is str:
        if isinstance(value, str):
            return value
        raise RephoError(f"{where}: expected a string, got {value!r}")
    raise RephoError(f"{where}: unsupported config field type {tp!r}")
