"""`--set section.field=value` overrides (mujoco_playground's `config_overrides`), checked against the field types.

`override(config, {"render.backend": "native", "states": 8})` returns a new frozen config with those dotted field
paths set. String values (from the command line) are parsed for the field's type: numbers and lists as JSON
(`0.05,0.3` is a tuple too), `true`/`false`, `none` for optional fields; str fields take the text as it is. An
unknown field, a wrong type or a value the config's own checks refuse is one ConfigError naming the field.
"""

from __future__ import annotations

import dataclasses
import json
import types
import typing
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from gamma_jax.configs.serialize import ConfigError, FrozenMapping, a_type, coerce, field_types

TRUE, FALSE, NONE = ("true", "yes", "on"), ("false", "no", "off"), ("none", "null")


def parse_assignments(items: Iterable[str], allowed: Sequence[str]) -> dict[str, dict[str, str]]:
    """["train.epochs=3", "net.input_frame=level"] -> {"train": {"epochs": "3"}, "net": {"input_frame": "level"}};
    a malformed item or a section outside `allowed` (the sections a command uses) is a ConfigError."""
    out: dict[str, dict[str, str]] = {}
    for item in items:
        path, sep, value = item.partition("=")
        section, dot, field = path.strip().partition(".")
        if not sep or not dot or not section or not field:
            raise ConfigError(f"--set {item!r}: expected SECTION.FIELD=VALUE (e.g. train.epochs=3)")
        if section not in allowed:
            raise ConfigError(f"--set {item!r}: unknown config section {section!r}; this command's sections are "
                              f"{', '.join(allowed)}")
        out.setdefault(section, {})[field] = value
    return out


def override(config: Any, changes: Mapping[str, Any] | None, where: str = "") -> Any:
    """`config` with each {dotted field path: value} of `changes` set (see the module docstring)."""
    where = where or type(config).__name__
    for path, value in (changes or {}).items():
        config = _set(config, type(config), path.split("."), value, where, f"{where}.{path}")
    return config


def _set(node: Any, kind: Any, path: list[str], value: Any, where: str, full: str) -> Any:
    name, rest = path[0], path[1:]
    here = f"{where}.{name}"
    if dataclasses.is_dataclass(node):
        kinds = field_types(type(node))
        if name not in kinds:
            raise ConfigError(f"{here}: {type(node).__name__} has no field {name!r} (fields: {', '.join(kinds)})")
        current, field_kind = getattr(node, name), kinds[name]
        if rest:
            new = _set(current, field_kind, rest, value, here, full)
        elif dataclasses.is_dataclass(current) and isinstance(value, str):
            raise ConfigError(f"{here} is {a_type(type(current))}: set one of its fields, e.g. "
                              f"{here}.{dataclasses.fields(current)[0].name}=...")
        else:
            new = parse_value(field_kind, value, here)
        try:
            return dataclasses.replace(node, **{name: new})
        except (TypeError, ValueError) as error:
            if isinstance(error, ConfigError):
                raise
            raise ConfigError(f"{full}={value!r}: {error}") from None
    if isinstance(node, Mapping):
        if name not in node:
            raise ConfigError(f"{here}: no key {name!r} (keys: {', '.join(map(str, node))})")
        args = typing.get_args(kind)
        value_kind = args[1] if len(args) == 2 else type(node[name])
        new = _set(node[name], value_kind, rest, value, here, full) if rest else parse_value(value_kind, value, here)
        return FrozenMapping({**node, name: new})
    raise ConfigError(f"{where} is {a_type(type(node))} value: it has no field {name!r}")


def parse_value(kind: Any, value: Any, where: str) -> Any:
    """A value for a field annotated `kind`: text from the command line parsed for it, anything else checked."""
    if not isinstance(value, str):
        return coerce(kind, value, where)
    text = value.strip()
    if _optional(kind) and text.lower() in NONE:
        return None
    if _takes_text(kind):
        return coerce(kind, value, where)
    if _base(kind) is bool:
        if text.lower() in TRUE + FALSE:
            return text.lower() in TRUE
        raise ConfigError(f"{where}: expected a bool (true / false), got {value!r}")
    try:
        parsed = json.loads(text)
    except json.JSONDecodeError:
        if typing.get_origin(_base(kind)) is tuple and "," in text:
            parsed = [json.loads(part) if _is_json(part) else part.strip() for part in text.split(",")]
        else:
            raise ConfigError(f"{where}: expected {a_type(_base(kind))}, got {value!r}") from None
    if typing.get_origin(_base(kind)) is tuple and not isinstance(parsed, list):
        parsed = [parsed]
    return coerce(kind, parsed, where)


def _is_json(text: str) -> bool:
    try:
        json.loads(text)
        return True
    except json.JSONDecodeError:
        return False


def _union_args(kind: Any) -> tuple:
    if typing.get_origin(kind) in (typing.Union, types.UnionType):
        return typing.get_args(kind)
    return (kind,)


def _optional(kind: Any) -> bool:
    return type(None) in _union_args(kind)


def _base(kind: Any) -> Any:
    """`X` of `X | None`."""
    options = [a for a in _union_args(kind) if a is not type(None)]
    return options[0] if len(options) == 1 else kind


def _takes_text(kind: Any) -> bool:
    """Fields whose command-line text is the value itself: str and Literal[str, ...]."""
    for option in _union_args(kind):
        if option is str:
            return True
        if typing.get_origin(option) is typing.Literal and all(isinstance(a, str) for a in typing.get_args(option)):
            return True
    return False
