"""Field-by-field comparison of saved and current configs (JSON trees), for resuming and loading checkpoints."""

from __future__ import annotations

from typing import Any

from gamma_jax.configs.serialize import ConfigError


class ConfigMismatchError(ConfigError):
    """A checkpoint was written under another configuration; names every field that differs."""


def differences(saved: Any, current: Any, prefix: str = "") -> list[str]:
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
                out += differences(saved[key], current[key], name)
        return out
    return [] if saved == current else [f"{prefix}: {saved!r} in the checkpoint, {current!r} here"]


def check_same(what: str, saved: Any, current: Any, where: str) -> None:
    """Raise ConfigMismatchError naming each differing field of `what` between a checkpoint and this run."""
    found = differences(saved, current)
    if found:
        raise ConfigMismatchError(f"{where}: the checkpoint's {what} differs from this one: "
                                  + "; ".join(f"{what}.{d}" for d in found))
