"""`gamma-jax eval`: benchmarks. One function a benchmark; to add one (`eval grasp`, `eval manipulation`), write
`def grasp(args)` over the library and add its parser in `register` beside the others."""

from __future__ import annotations

import argparse
import sys

from gamma_jax import configs
from gamma_jax.cli.common import add_overrides, add_preset, preset, print_json


def modeling(args: argparse.Namespace) -> int:
    from gamma_jax.eval.modeling_benchmark import run_on_folders
    from gamma_jax.infer.predict import load_predictor

    results = run_on_folders(args.objects, load_predictor(args.checkpoint, permutations=args.permutations), args.out,
                             states=args.states,
                             views=args.views, seed=args.seed, render=preset(args, "render", args.config),
                             sensor=preset(args, "sensor", args.sensor), infer_config=preset(args, "infer", args.infer),
                             cache_dir=args.cache_dir, command=args.command_line)
    print_json({"out": args.out, "average": results["average"]}, indent=1)
    return 0


def table1(args: argparse.Namespace) -> int:
    from gamma_jax.eval.modeling_benchmark import run_table_one
    from gamma_jax.infer.predict import load_predictor

    sensors = [("clean", configs.get("sensor", "off"))]
    if args.robustness:
        sensors.append(("realistic", configs.get("sensor", "realistic")))
    predictor = load_predictor(args.checkpoint, permutations=args.permutations)
    results = run_table_one(preset(args, "data", args.config), predictor, args.out,
                            limit=args.limit, sensors=sensors, infer_config=preset(args, "infer", args.infer),
                            seed=args.seed, command="gamma-jax " + " ".join(sys.argv[1:]))
    print_json({k: v["average"] for k, v in results.items()}, indent=1)
    return 0


def add_permutations(parser) -> None:
    parser.add_argument("--permutations", type=int, default=1,
                        help="test-time ensemble: average the network over K orderings of each cloud "
                             "(infer.predict.permutation_ensemble; K network runs a cloud)")


def register(sub) -> None:
    evaluate = sub.add_parser("eval", help="benchmarks")
    eval_sub = evaluate.add_subparsers(dest="eval_command", required=True)

    mod = eval_sub.add_parser("modeling", help="modeling benchmark on object folders -> FILE.json + .md + PNGs")
    mod.add_argument("--objects", nargs="+", required=True)
    mod.add_argument("--states", type=int, default=4)
    mod.add_argument("--views", type=int, default=2)
    mod.add_argument("--seed", type=int, default=0)
    add_preset(mod, "render", "gpu", what="rendering (image size, ray caster; points follow the network)")
    add_preset(mod, "sensor", "off", flag="--sensor", what="sensor realism")
    add_preset(mod, "infer", "default", flag="--infer", what="clustering and voting")
    add_overrides(mod, ("render", "sensor", "infer"))
    mod.add_argument("--checkpoint", default=None)
    add_permutations(mod)
    mod.add_argument("--cache-dir", default=None)
    mod.add_argument("--out", required=True)
    mod.set_defaults(func=modeling)

    tab = eval_sub.add_parser("table1", help="Table I on the unseen-instances / unseen-categories splits")
    add_preset(tab, "data", "gpu", what="dataset (objects, states, views, rendering)")
    add_preset(tab, "infer", "default", flag="--infer", what="clustering and voting")
    add_overrides(tab, ("data", "infer"))
    tab.add_argument("--limit", type=int, default=None, help="first LIMIT objects of each split")
    tab.add_argument("--robustness", action="store_true", help="also under the realistic sensor preset")
    tab.add_argument("--seed", type=int, default=0)
    tab.add_argument("--checkpoint", default=None)
    add_permutations(tab)
    tab.add_argument("--out", required=True)
    tab.set_defaults(func=table1)
    from gamma_jax.cli.grasp import register_eval

    register_eval(eval_sub)
