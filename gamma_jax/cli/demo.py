"""`gamma-jax demo`: the pipeline end to end on an embedded default object (see gamma_jax/demo.py)."""

from __future__ import annotations

import argparse

from gamma_jax.cli.common import print_json


def run(args: argparse.Namespace) -> int:
    from gamma_jax.demo import run_demo

    print_json(run_demo(args.category, args.seed, args.out, cache_dir=args.cache_dir, checkpoint=args.checkpoint))
    return 0


def register(sub) -> None:
    from gamma_jax.objects.types import ALL_CATEGORIES

    demo = sub.add_parser("demo", help="end-to-end demo on an embedded default object")
    demo.add_argument("--category", default="cabinet", choices=ALL_CATEGORIES)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--out", default="out/demo")
    demo.add_argument("--cache-dir", default=None)
    demo.add_argument("--checkpoint", default=None, help="default: the shipped weights")
    demo.set_defaults(func=run)
