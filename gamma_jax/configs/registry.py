"""Every named preset of every config section, in one registry (as mujoco_playground's `default_config()` by name).

A section ("data", "render", "net", "train", "infer", "sensor", "augment"; later stages add theirs, e.g. "grasp",
"manip") maps preset names to zero-argument factories that return a frozen dataclass config. The built-in sections
are loaded from their modules on first use, so importing the registry stays cheap and free of import cycles:

    from gamma_jax import configs
    configs.names("train")                                  # ('smoke', 'cpu', 'gpu', ...)
    net = configs.get("net", "cpu", {"input_frame": "level"})
    configs.register("grasp", {"cpu": GraspConfig.cpu, "gpu": GraspConfig.gpu})

The command line takes its `--config` choices from here and `--set section.field=value` applies `overrides`.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

from gamma_jax.configs.serialize import ConfigError

Factory = Callable[[], Any]
Presets = Mapping[str, Factory]
_Entry = Presets | Callable[[], Presets]  # presets, or a loader of them (imported on first use)


def _data() -> Presets:
    from gamma_jax.data.config import PRESETS

    return PRESETS


def _render() -> Presets:
    from gamma_jax.data.config import RENDER_PRESETS

    return RENDER_PRESETS


def _net() -> Presets:
    from gamma_jax.model.config import PRESETS

    return PRESETS


def _train() -> Presets:
    from gamma_jax.training.config import PRESETS

    return PRESETS


def _infer() -> Presets:
    from gamma_jax.infer.cluster import INFER_PRESETS

    return INFER_PRESETS


def _sensor() -> Presets:
    from gamma_jax.data.augment import SensorConfig

    return {"off": SensorConfig.off, "realistic": SensorConfig.realistic}


def _augment() -> Presets:
    from gamma_jax.data.augment import AugmentConfig

    return {"paper": AugmentConfig.paper, "off": AugmentConfig.off}


def _grasp() -> Presets:
    from gamma_jax.grasp.dataset import GraspDataConfig

    return {"cpu": GraspDataConfig.cpu, "gpu": GraspDataConfig.gpu}


def _scorer() -> Presets:
    from gamma_jax.grasp.scorer import ScorerConfig

    return {"cpu": ScorerConfig.cpu, "gpu": ScorerConfig.gpu}


def _manip() -> Presets:
    from gamma_jax.eval.manipulation import ManipBenchConfig

    return {"cpu": ManipBenchConfig.cpu, "gpu": ManipBenchConfig.gpu}


_SECTIONS: dict[str, list[_Entry]] = {
    "data": [_data], "render": [_render], "net": [_net], "train": [_train], "infer": [_infer],
    "sensor": [_sensor], "augment": [_augment], "grasp": [_grasp], "scorer": [_scorer], "manip": [_manip],
}


def register(section: str, presets: _Entry) -> None:
    """Add a section, or more presets to one. `presets`: {name: factory}, or a zero-argument callable returning
    that (loaded on first use). A name that a section already has is an error."""
    if not section.isidentifier():
        raise ConfigError(f"config section {section!r}: use a Python identifier (it is typed as --set SECTION.x=v)")
    entries = _SECTIONS.setdefault(section, [])
    if isinstance(presets, Mapping) and len(entries):
        clash = sorted(set(presets) & set(_presets(section)))
        if clash:
            raise ConfigError(f"config section {section!r} already has presets {clash}")
    entries.append(presets)


def sections() -> tuple[str, ...]:
    return tuple(_SECTIONS)


def _presets(section: str) -> dict[str, Factory]:
    if section not in _SECTIONS:
        raise ConfigError(f"unknown config section {section!r}; expected one of {sections()}")
    merged: dict[str, Factory] = {}
    for entry in _SECTIONS[section]:
        merged.update(entry if isinstance(entry, Mapping) else entry())
    return merged


def names(section: str) -> tuple[str, ...]:
    """The preset names of `section`, in registration order."""
    return tuple(_presets(section))


def get(section: str, name: str, overrides: Mapping[str, Any] | None = None) -> Any:
    """The preset `name` of `section`, with `overrides` ({dotted field path: value}) applied (see `override`)."""
    from gamma_jax.configs.overrides import override

    found = _presets(section)
    if name not in found:
        raise ConfigError(f"unknown {section} config {name!r}; expected one of {tuple(found)}")
    config = found[name]()
    return override(config, overrides, where=section) if overrides else config


def config_type(section: str) -> type:
    """The dataclass that the presets of `section` return (the first preset's type)."""
    first = next(iter(_presets(section).values()), None)
    if first is None:
        raise ConfigError(f"config section {section!r} has no presets")
    return type(first())
