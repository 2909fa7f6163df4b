"""`gamma-jax`: a thin command-line shell over the library, one module a command group.

A group module has `register(subparsers)`, which adds its parser(s) with `func` set to a function
`(args) -> exit code` over the library. Preset options take their choices from `gamma_jax.configs`
(`common.add_preset`) and `--set SECTION.FIELD=VALUE` overrides any field (`common.add_overrides`). A new stage
(grasp, manip) adds a module here and its name to GROUPS; a new benchmark adds a function to `evaluate.py`.
"""

from __future__ import annotations

import argparse
import sys

from gamma_jax.cli import common, data, demo, evaluate, grasp, objects, predict, train

GROUPS = (objects, data, train, grasp, predict, evaluate, demo)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="gamma-jax", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    for group in GROUPS:
        group.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    args.command_line = "gamma-jax " + " ".join(sys.argv[1:] if argv is None else argv)  # what records name
    for name in ("count", "states", "views"):
        if getattr(args, name, 1) is not None and getattr(args, name, 1) < 1:
            parser.error(f"--{name} must be >= 1")
    try:
        common.enable_compilation_cache()  # a malformed GAMMA_JAX_COMPILE_CACHE is named like any bad option
        if hasattr(args, "config_sections"):
            common.overrides(args)  # a malformed --set or a section this command lacks: say so before any work
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:  # config and format errors name the field, file or element
        print(f"gamma-jax: error: {err}", file=sys.stderr)
        return 2
