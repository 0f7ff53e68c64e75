"""Typed records read from the engine's JSON: dataclasses filled field by field, refusing a key
they do not know and a value of the wrong type (ValueError naming the field), and read as the
dicts they used to be with a :class:`DeprecationWarning`."""

from __future__ import annotations

import dataclasses
import enum
import typing
import warnings
from collections.abc import Iterator
from typing import Any, TypeVar, Union

__all__ = ["DictAccess", "from_json"]


class DictAccess:
    """Reading a summary as the dict it used to be: deprecated."""

    _raw: dict[str, Any]

    def _warn(self, key: str = "...") -> None:
        warnings.warn(
            f"reading a {type(self).__name__} as a dict is deprecated: use its attributes (.{key})",
            DeprecationWarning,
            stacklevel=3,
        )

    def __getitem__(self, key: str) -> Any:
        self._warn(key)
        return self._raw[key]

    def get(self, key: str, default: Any = None) -> Any:
        self._warn(key)
        return self._raw.get(key, default)

    def keys(self) -> Iterator[str]:
        self._warn()
        return iter(self._raw.keys())

    def __contains__(self, key: object) -> bool:
        return key in self._raw

    @property
    def raw(self) -> dict[str, Any]:
        """The summary as JSON of the current format (what the engine's reader returned)."""
        return self._raw



T = TypeVar("T")


def _build(tp: Any, value: Any, where: str) -> Any:
    """``value`` (parsed JSON) as type ``tp``; ValueError naming the field on a mismatch."""
    origin = typing.get_origin(tp)
    args = typing.get_args(tp)
    if tp is Any:
        return value
    if origin is Union:
        inner = [a for a in args if a is not type(None)]
        if value is None:
            return None
        return _build(inner[0], value, where)
    if origin is list:
        if not isinstance(value, list):
            raise ValueError(f"{where}: expected a list, got {value!r}")
        return [_build(args[0], v, f"{where}[{k}]") for k, v in enumerate(value)]
    if origin is tuple:
        if not isinstance(value, list) or len(value) != len(args):
            raise ValueError(f"{where}: expected a list of {len(args)}, got {value!r}")
        return tuple(_build(a, v, f"{where}[{k}]") for k, (a, v) in enumerate(zip(args, value)))
    if origin is dict:
        if not isinstance(value, dict):
            raise ValueError(f"{where}: expected an object, got {value!r}")
        return {str(k): _build(args[1], v, f"{where}.{k}") for k, v in value.items()}
    if isinstance(tp, type) and issubclass(tp, enum.Enum):
        try:
            return tp(value)
        except ValueError:
            allowed = ", ".join(str(m.value) for m in tp)
            raise ValueError(f"{where} = {value!r}: allowed {allowed}") from None
    if dataclasses.is_dataclass(tp) and isinstance(tp, type):
        return from_json(tp, value, where)
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ValueError(f"{where} = {value!r}: expected a number")
        return float(value)
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ValueError(f"{where} = {value!r}: expected an integer")
        return value
    if tp is bool or tp is str:
        if not isinstance(value, tp):
            raise ValueError(f"{where} = {value!r}: expected a {tp.__name__}")
        return value
    raise TypeError(f"{where}: no reader for type {tp!r}")


def from_json(cls: type[T], value: Any, where: str) -> T:
    if not isinstance(value, dict):
        raise ValueError(f"{where}: expected an object, got {value!r}")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.name != "_raw"}  # type: ignore[arg-type]
    unknown = sorted(set(value) - set(fields))
    if unknown:
        raise ValueError(f"{where}: unknown key {unknown[0]!r} (this siloflow's Python package is older than its engine?)")
    kw: dict[str, Any] = {}
    for name, f in fields.items():
        if name in value:
            kw[name] = _build(hints[name], value[name], f"{where}.{name}")
        elif f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING:
            raise ValueError(f"{where}: missing key {name!r}")
    if any(f.name == "_raw" for f in dataclasses.fields(cls)):  # type: ignore[arg-type]
        kw["_raw"] = value
    return cls(**kw)


