"""Configs in one place: the preset registry (`get`, `names`, `register`), `--set` overrides, and the one
serialiser (`to_dict` / `from_dict`) with field-by-field comparison for checkpoints."""

from gamma_jax.configs.compare import ConfigMismatchError, check_same, differences
from gamma_jax.configs.overrides import override, parse_assignments, parse_value
from gamma_jax.configs.registry import config_type, get, names, register, sections
from gamma_jax.configs.serialize import ConfigError, FrozenMapping, coerce, from_dict, to_dict

__all__ = [
    "ConfigError", "ConfigMismatchError", "FrozenMapping", "check_same", "coerce", "config_type", "differences",
    "from_dict", "get", "names", "override", "parse_assignments", "parse_value", "register", "sections", "to_dict",
]
