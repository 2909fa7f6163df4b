"""The one serialiser of configs: frozen dataclasses (nested, with tuples and mappings) <-> JSON-ready dicts.

`to_dict(config)` gives what `json.dumps(dataclasses.asdict(config))` gives (tuples become lists), so every
`net_config.json`, `record.json` and manifest written before reads back with `from_dict(cls, data)`. `from_dict`
checks every value against the field's annotation (int, float, bool, str, Literal, `X | None`, tuples, mappings,
nested dataclasses, enums) and names the field that is wrong; fields missing from `data` take their defaults (a
record written before the field existed). `coerce` is the same check for one value, used by `--set` overrides.
"""

from __future__ import annotations

import dataclasses
import enum
import functools
import types
import typing
from collections.abc import Mapping
from pathlib import PurePath
from typing import Any


class ConfigError(ValueError):
    """A config value or field name that does not fit; the message names the field."""


class FrozenMapping(dict):
    """An immutable, hashable dict (a config field like `DataConfig.objects_per_category`). It stays a dict, so
    `dataclasses.asdict`, `json.dumps` and `==` with plain dicts behave as before."""

    __slots__ = ()

    def __hash__(self) -> int:
        return hash(tuple(sorted(self.items())))

    def _immutable(self, *args, **kwargs):
        raise TypeError(f"{type(self).__name__} is immutable; build a new one (e.g. {{**old, key: value}})")

    __setitem__ = __delitem__ = __ior__ = clear = pop = popitem = setdefault = update = _immutable

    def __reduce__(self):
        return type(self), (dict(self),)

    def __repr__(self) -> str:
        return f"{type(self).__name__}({dict.__repr__(self)})"


def to_dict(config: Any) -> Any:
    """A (nested) dataclass config as JSON-ready values: dicts, lists, str, int, float, bool, None."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {f.name: to_dict(getattr(config, f.name)) for f in dataclasses.fields(config)}
    if isinstance(config, Mapping):
        return {str(key): to_dict(value) for key, value in config.items()}
    if isinstance(config, (list, tuple)):
        return [to_dict(value) for value in config]
    if isinstance(config, enum.Enum):
        return to_dict(config.value)
    if isinstance(config, PurePath):
        return str(config)
    if hasattr(config, "item") and getattr(config, "ndim", None) == 0:  # numpy / jax scalars
        return config.item()
    return config


def from_dict(cls: type, data: Mapping[str, Any], where: str = "") -> Any:
    """Rebuild the dataclass `cls` from `to_dict` output (lists back to tuples, dicts to FrozenMapping), checking
    every value's type; an unknown or missing required field, or a wrong type, is a ConfigError naming it."""
    return coerce(cls, data, where or cls.__name__)


@functools.lru_cache(maxsize=None)
def field_types(cls: type) -> dict[str, Any]:
    """{field name: resolved annotation} of a dataclass (init fields only)."""
    hints = typing.get_type_hints(cls)
    return {f.name: hints[f.name] for f in dataclasses.fields(cls) if f.init}


def type_name(kind: Any) -> str:
    """A short readable name of an annotation, for error messages."""
    if isinstance(kind, type):
        return kind.__name__
    return str(kind).replace("typing.", "")


def a_type(kind: Any) -> str:
    """'an int', 'a float', 'a tuple[float, float]': the annotation with its article."""
    name = type_name(kind)
    return ("an " if name[:1].lower() in "aeiou" else "a ") + name


def coerce(kind: Any, value: Any, where: str) -> Any:
    """`value` (JSON-like) as the annotation `kind` says, or a ConfigError naming `where` (a dotted field path)."""
    origin, args = typing.get_origin(kind), typing.get_args(kind)
    if kind is Any or kind is object:
        return value
    if origin is typing.Union or origin is types.UnionType:
        if value is None and type(None) in args:
            return None
        errors = []
        for option in (a for a in args if a is not type(None)):
            try:
                return coerce(option, value, where)
            except ConfigError as error:
                errors.append(str(error))
        raise ConfigError(errors[0] if len(errors) == 1 else f"{where}: {value!r} is not {a_type(kind)}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: {value!r} is not one of {args}")
        return value
    if dataclasses.is_dataclass(kind):
        if isinstance(value, kind):
            return value
        return _build(kind, value, where)
    if origin in (tuple, list) or kind in (tuple, list):
        if not isinstance(value, (list, tuple)):
            raise ConfigError(f"{where}: expected {a_type(kind)} (a list), got {value!r}")
        if origin is tuple and args and not (len(args) == 2 and args[1] is Ellipsis):
            if len(value) != len(args):
                raise ConfigError(f"{where}: expected {len(args)} values ({type_name(kind)}), got {len(value)}")
            return tuple(coerce(a, v, f"{where}[{i}]") for i, (a, v) in enumerate(zip(args, value)))
        item = args[0] if args else Any
        return tuple(coerce(item, v, f"{where}[{i}]") for i, v in enumerate(value))
    if origin in (dict, Mapping) or kind in (dict, Mapping) or origin is typing.Mapping:
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {value!r}")
        key_kind, value_kind = args if args else (Any, Any)
        return FrozenMapping({coerce(key_kind, k, f"{where} key"): coerce(value_kind, v, f"{where}.{k}")
                              for k, v in value.items()})
    if isinstance(kind, type) and issubclass(kind, enum.Enum):
        try:
            return kind(value)
        except ValueError:
            raise ConfigError(f"{where}: {value!r} is not one of {[m.value for m in kind]}") from None
    if kind is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected a bool (true / false), got {value!r}")
        return value
    if kind is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an int, got {value!r}")
        return value
    if kind is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: expected a float, got {value!r}")
        return float(value)
    if kind is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a str, got {value!r}")
        return value
    if isinstance(kind, type) and not isinstance(value, kind):
        raise ConfigError(f"{where}: expected {a_type(kind)}, got {value!r}")
    return value


def _build(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where}: expected a {cls.__name__} (a mapping of its fields), got {data!r}")
    kinds = field_types(cls)
    unknown = sorted(set(data) - set(kinds))
    if unknown:
        raise ConfigError(f"{where}: {cls.__name__} has no field {', '.join(map(repr, unknown))} "
                          f"(fields: {', '.join(kinds)})")
    required = [f.name for f in dataclasses.fields(cls) if f.init and f.name not in data
                and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
    if required:
        raise ConfigError(f"{where}: {cls.__name__} needs field {', '.join(map(repr, required))}")
    values = {name: coerce(kinds[name], value, f"{where}.{name}") for name, value in data.items()}
    try:
        return cls(**values)
    except (TypeError, ValueError) as error:
        if isinstance(error, ConfigError):
            raise
        raise ConfigError(f"{where}: {error}") from None
