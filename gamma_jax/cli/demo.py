"""`gamma-jax demo`: the whole of GAMMA end to end on an embedded default object (see gamma_jax/demo.py).

Progress goes to stderr, a line a stage; the JSON summary (also written to OUT/demo.json) to stdout."""

from __future__ import annotations

import argparse

from gamma_jax.cli.common import print_json


def run(args: argparse.Namespace) -> int:
    from gamma_jax.demo import print_progress, run_demo

    print_json(run_demo(args.category, args.seed, args.out, cache_dir=args.cache_dir, checkpoint=args.checkpoint,
                        scorer_checkpoint=args.scorer, progress_fn=print_progress))
    return 0


def register(sub) -> None:
    from gamma_jax.objects.types import ALL_CATEGORIES

    demo = sub.add_parser("demo", help="end-to-end demo on an embedded default object: cloud -> estimate -> "
                                       "scored grasps -> adaptive pull in MuJoCo (PNGs + demo.json)")
    demo.add_argument("--category", default="cabinet", choices=ALL_CATEGORIES)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--out", default="out/demo")
    demo.add_argument("--cache-dir", default=None)
    demo.add_argument("--checkpoint", default=None, help="articulation network (default: the shipped weights)")
    demo.add_argument("--scorer", default=None, help="grasp scorer checkpoint (default: the shipped one)")
    demo.set_defaults(func=run)
