"""Training configurations: frozen dataclasses with a `cpu` preset (minutes on 2 cores) and a `gpu` preset (the
paper's recipe), JSON round trips, and field-by-field comparison for resuming and loading checkpoints.

The authors' recipe: batch 16, Adam 1e-3, 10 warm-up epochs then cosine decay to lr/100, segmentation loss only for
the first 5 epochs, the paper's augmentation on. The cpu preset scales the epoch counts down with the run length.
"""

from __future__ import annotations

import dataclasses
import json
import typing
from typing import Any

from gamma_jax.data.augment import AugmentConfig, SensorConfig


@dataclasses.dataclass(frozen=True)
class DataSource:
    """Where the training and validation clouds live; `preset` (gamma_jax.data.config) renders missing shard
    directories when `generate_missing` is on."""

    preset: str = "cpu"
    train_dir: str = "out/data/cpu/train"
    validation_dir: str = "out/data/cpu/validation"
    generate_missing: bool = True


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run: network preset, data, optimisation schedule (in epochs), augmentation, checkpoints, seed."""

    name: str
    net: str  # gamma_jax.model.config preset name
    data: DataSource
    batch_size: int
    epochs: int
    seg_only_epochs: int  # segmentation loss only for these first epochs
    warmup_epochs: float  # linear warm-up from lr/100 to lr, then cosine to lr * final_lr_fraction
    learning_rate: float = 1e-3
    final_lr_fraction: float = 0.01
    augment: AugmentConfig = AugmentConfig.paper()
    sensor: SensorConfig = SensorConfig.off()
    checkpoint_every: int = 500  # steps
    keep_checkpoints: int = 3
    seed: int = 0


def cpu_config() -> TrainConfig:
    """The cpu data preset (96 training clouds of 2048 points) and cpu network: batch 4, 15 epochs (360 steps),
    1 warm-up epoch, 2 segmentation-only epochs; about 2-3 minutes on a 2-core CPU."""
    return TrainConfig(name="cpu", net="cpu", data=DataSource(), batch_size=4, epochs=15, seg_only_epochs=2,
                       warmup_epochs=1.0, checkpoint_every=72)


def gpu_config() -> TrainConfig:
    """The paper's recipe on the gpu data preset: batch 16, 100 epochs, 10 warm-up, 5 segmentation-only."""
    data = DataSource(preset="gpu", train_dir="out/data/gpu/train", validation_dir="out/data/gpu/validation")
    return TrainConfig(name="gpu", net="gpu", data=data, batch_size=16, epochs=100, seg_only_epochs=5,
                       warmup_epochs=10.0, checkpoint_every=1000)


PRESETS = {"cpu": cpu_config, "gpu": gpu_config}


def default_preset() -> str:
    """'gpu' when JAX sees an accelerator, else 'cpu'."""
    import jax

    return "cpu" if jax.default_backend() == "cpu" else "gpu"


def get_config(name: str) -> TrainConfig:
    if name not in PRESETS:
        raise ValueError(f"unknown train config {name!r}; expected one of {tuple(PRESETS)}")
    return PRESETS[name]()


class ConfigMismatchError(ValueError):
    """A checkpoint was written under another configuration; names every field that differs."""


def to_json(config: Any) -> Any:
    """A dataclass (nested) as JSON-ready dicts and lists."""
    return json.loads(json.dumps(dataclasses.asdict(config) if dataclasses.is_dataclass(config) else config))


def from_json(cls: type, data: Any) -> Any:
    """Rebuild a (nested) frozen dataclass from `to_json` output; JSON lists become tuples where the field says so."""
    return _build(cls, data)


def _build(kind: Any, value: Any) -> Any:
    origin = typing.get_origin(kind)
    if dataclasses.is_dataclass(kind):
        hints = typing.get_type_hints(kind)
        names = {f.name for f in dataclasses.fields(kind) if f.init}
        unknown = set(value) - names
        if unknown:
            raise ConfigMismatchError(f"{kind.__name__} has no fields {sorted(unknown)}")
        return kind(**{k: _build(hints[k], v) for k, v in value.items()})
    if origin is tuple:
        args = typing.get_args(kind)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_build(args[0], v) for v in value)
        if args:
            return tuple(_build(a, v) for a, v in zip(args, value))
        return tuple(value)
    if isinstance(value, list):
        return tuple(value)
    return value


def config_differences(saved: Any, current: Any, prefix: str = "") -> list[str]:
    """Dotted field names (with both values) where two JSON config trees differ."""
    if isinstance(saved, dict) and isinstance(current, dict):
        out = []
        for key in sorted(set(saved) | set(current), key=str):
            name = f"{prefix}.{key}" if prefix else str(key)
            if key not in saved:
                out.append(f"{name}: not in the checkpoint, {current[key]!r} here")
            elif key not in current:
                out.append(f"{name}: {saved[key]!r} in the checkpoint, not in this config")
            else:
                out += config_differences(saved[key], current[key], name)
        return out
    return [] if saved == current else [f"{prefix}: {saved!r} in the checkpoint, {current!r} here"]


def check_same(what: str, saved: Any, current: Any, where: str) -> None:
    """Raise ConfigMismatchError naming each differing field of `what` between a checkpoint and this run."""
    differences = config_differences(saved, current)
    if differences:
        raise ConfigMismatchError(f"{where}: the checkpoint's {what} differs from this one: "
                                  + "; ".join(f"{what}.{d}" for d in differences))
