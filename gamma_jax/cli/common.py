"""What every command group shares: preset options whose choices come from the config registry, `--set`
overrides, object loading and JSON output."""

from __future__ import annotations

import argparse
import json
from collections.abc import Sequence
from typing import Any

from gamma_jax import configs


def enable_compilation_cache() -> str | None:
    """Turn on JAX's persistent compilation cache under `cache_root()/jax` (the directory, or None when
    $GAMMA_JAX_COMPILE_CACHE=0 turns it off): a command's programs (network, renderer, refits) compile once per
    machine instead of once per process, so a second `gamma-jax demo` or the eight processes of Table II skip most
    of the first object's compile. Programs compiling in under 0.5 s are not stored. A cache directory the process
    already set (a test session, a user's own JAX configuration) is kept. The directory is scoped by jaxlib version
    and host CPU (`host_scope`): XLA:CPU executables loaded on another CPU or runtime are rejected at best and crash
    at worst (jax#38445, a home directory shared by unlike machines)."""
    import os

    switch = os.environ.get("GAMMA_JAX_COMPILE_CACHE", "1").strip().lower()
    if switch not in ("0", "1", "off", "on", "false", "true", "no", "yes", ""):
        raise ValueError(f"GAMMA_JAX_COMPILE_CACHE={os.environ['GAMMA_JAX_COMPILE_CACHE']!r}: expected 0 (off) or 1 (on)")
    if switch in ("0", "off", "false", "no"):
        return None
    import jax

    from gamma_jax.objects.hull_cache import cache_root

    if jax.config.jax_compilation_cache_dir:
        return jax.config.jax_compilation_cache_dir
    path = cache_root() / "jax" / host_scope()
    jax.config.update("jax_compilation_cache_dir", str(path))
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)
    return str(path)


def host_scope() -> str:
    """'<jaxlib version>-<machine>-<digest of the CPU's feature flags>': one compilation cache per runtime and CPU."""
    import hashlib
    import platform

    import jaxlib

    flags = platform.processor()
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            flags = next((line for line in cpuinfo if line.startswith(("flags", "Features"))), flags)
    except OSError:
        pass
    digest = hashlib.sha256(flags.encode()).hexdigest()[:10]
    return f"jaxlib{jaxlib.__version__}-{platform.machine()}-{digest}"


def add_preset(parser: argparse.ArgumentParser, section: str, default: str | None, flag: str = "--config",
               what: str = "") -> argparse.Action:
    """`flag` choosing a preset of `section`; its choices are the registry's (`gamma_jax.configs.names`)."""
    action = parser.add_argument(flag, default=default, choices=configs.names(section),
                                 help=f"a preset of the {section!r} configs (gamma_jax.configs): {what or section}"
                                      + (f"; default {default}" if default else ""))
    action.config_section = section  # read by `resolve` and by the tests
    return action


def add_overrides(parser: argparse.ArgumentParser, sections: Sequence[str]) -> None:
    """`--set SECTION.FIELD=VALUE` (repeatable) over the configs of `sections`."""
    parser.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.FIELD=VALUE",
                        help=f"override a config field, e.g. {sections[0]}.<field>=<value>; sections: "
                             f"{', '.join(sections)} (repeat for more)")
    parser.set_defaults(config_sections=tuple(sections))


def overrides(args: argparse.Namespace) -> dict[str, dict[str, str]]:
    """{section: {dotted field: text}} from the command's `--set` options (checked against its sections)."""
    return configs.parse_assignments(args.overrides, args.config_sections)


def preset(args: argparse.Namespace, section: str, name: str) -> Any:
    """The preset `name` of `section` with this command's `--set section.*` overrides."""
    return configs.get(section, name, overrides(args).get(section))


def load_object(folder: str, scale: float | None, target_diagonal: float | None):
    from gamma_jax.objects.partnet import load_partnet

    return load_partnet(folder, scale=scale, target_diagonal=target_diagonal)


def add_scale(parser: argparse.ArgumentParser) -> None:
    scale = parser.add_mutually_exclusive_group()
    scale.add_argument("--scale", type=float, default=None, help="multiply the native size by this factor")
    scale.add_argument("--target-diagonal", type=float, default=None, help="rescale to this bbox diagonal")


def print_json(value: Any, indent: int | None = 2) -> None:
    print(json.dumps(value, indent=indent, default=float))
