"""Frozen config dataclasses to and from plain JSON-able dicts, with strict keys.

`config_to_dict` writes every field (enums by value, tuples as lists); `config_from_dict` reads a
dict of overrides on top of the defaults, field by field, and refuses a key that does not exist,
naming its full path and the keys that do; `with_overrides` replaces values of a config by
dotted path.
"""

from __future__ import annotations

import dataclasses
import enum
import types
import typing
from collections.abc import Mapping
from typing import Any, TypeVar

from hoic.errors import ConfigError

T = TypeVar("T")


def config_to_dict(config: Any) -> dict[str, Any]:
    """Returns a JSON-able dict of a (nested) config dataclass."""
    return {f.name: _plain(getattr(config, f.name)) for f in dataclasses.fields(config)}


def _plain(value: Any) -> Any:
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return config_to_dict(value)
    if isinstance(value, enum.Enum):
        return value.value
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    return value


def config_from_dict(cls: type[T], data: dict[str, Any], where: str = "") -> T:
    """Builds `cls` from its defaults with the values of `data` (a possibly partial dict).

    Args:
        cls: A frozen config dataclass.
        data: Overrides; nested configs as nested dicts.
        where: The path of `data` in the enclosing config, for error messages.

    Raises:
        ConfigError: A key does not exist, or a value has the wrong type.
    """
    if not isinstance(data, dict):
        raise ConfigError(f"{where or cls.__name__}: expected a table of settings, got {data!r}")
    fields = {f.name: f for f in dataclasses.fields(cls)}  # type: ignore[arg-type]
    hints = typing.get_type_hints(cls)
    unknown = sorted(set(data) - set(fields))
    if unknown:
        path = f"{where}." if where else ""
        raise ConfigError(
            f"unknown config key {path}{unknown[0]} in {cls.__name__}; "
            f"the keys are: {', '.join(sorted(fields))}"
        )
    values = {}
    for name, value in data.items():
        values[name] = _read(hints[name], value, f"{where}.{name}" if where else name)
    return cls(**values)


def _read(hint: Any, value: Any, where: str) -> Any:
    origin = typing.get_origin(hint)
    if origin in (typing.Union, types.UnionType):
        options = [a for a in typing.get_args(hint) if a is not type(None)]
        if value is None:
            return None
        return _read(options[0], value, where)
    if isinstance(hint, type) and dataclasses.is_dataclass(hint):
        return config_from_dict(hint, value, where)
    if isinstance(hint, type) and issubclass(hint, enum.Enum):
        try:
            return hint(value)
        except ValueError:
            allowed = ", ".join(repr(m.value) for m in hint)
            raise ConfigError(f"{where} = {value!r} is not one of {allowed}") from None
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where} = {value!r}: expected a list")
        args = typing.get_args(hint)
        item = args[0] if args else Any
        return tuple(_read(item, v, f"{where}[{k}]") for k, v in enumerate(value))
    if hint is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where} = {value!r}: expected a number")
        return float(value)
    if hint is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where} = {value!r}: expected an integer")
        return value
    if hint is bool and not isinstance(value, bool):
        raise ConfigError(f"{where} = {value!r}: expected true or false")
    if hint is str and not isinstance(value, str):
        raise ConfigError(f"{where} = {value!r}: expected a string")
    return value


def with_overrides(config: T, changes: Mapping[str, Any]) -> T:
    """`config` (a frozen dataclass) with values replaced by dotted field path
    (``{"env.physics.model": "none"}``, ``{"jitter.std.fingers": 0.02}``): the one override
    mechanism of hoic's configs. A mapping given for a nested dataclass changes only the fields
    it names; the dataclasses' own checks run on every replaced level.

    Raises:
        ConfigError: A path names no field, or a value is refused.
    """
    for path, value in changes.items():
        config = _override(config, path.split("."), value, path)
    return config


def _override(config: Any, names: list[str], value: Any, path: str) -> Any:
    fields = (
        [f.name for f in dataclasses.fields(config)] if dataclasses.is_dataclass(config) else []
    )
    name = names[0]
    if name not in fields:
        raise ConfigError(
            f"setting {path!r}: {name!r} is not a field of {type(config).__name__}; fix: give a "
            f"dotted path of fields ({', '.join(fields) or 'it has none'} at this level)"
        )
    current = getattr(config, name)
    if len(names) > 1:
        value = _override(current, names[1:], value, path)
    elif dataclasses.is_dataclass(current) and isinstance(value, Mapping):
        for key, item in value.items():
            current = _override(current, [key], item, f"{path}.{key}")
        value = current
    return dataclasses.replace(config, **{name: value})
