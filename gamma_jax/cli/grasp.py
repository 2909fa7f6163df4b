"""`gamma-jax data grasp`, `train-grasp`, `eval grasp`, `eval manipulation`, `eval table2`: the affordance and
manipulation stages.

Thin shells: labels from `grasp.dataset.generate_labels`, the scorer from `grasp.scorer.train_scorer`, the benchmarks
from `eval.grasp` and `eval.manip_bench`. Objects for the benchmarks are folders (`--objects`, PartNet-Mobility
layout: real or written by `objects generate`) or a procedural split (`--split`, `--limit`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from gamma_jax.cli.common import add_overrides, add_preset, load_object, preset, print_json


DEFAULT_SCORER = "affordance_gpu"  # the shipped scorer (gamma_jax/assets/checkpoints/)


def _command() -> str:
    return "gamma-jax " + " ".join(sys.argv[1:])


def data_grasp(args: argparse.Namespace) -> int:
    from gamma_jax.grasp.dataset import generate_labels
    from gamma_jax.infer.predict import load_predictor

    if args.split not in ("train", "validation"):
        raise ValueError(f"--split {args.split}: grasp labels are made on training objects only (train, validation)")
    report = generate_labels(preset(args, "data", args.data), args.split, args.out, preset(args, "grasp", args.config),
                             load_predictor(args.checkpoint), engine_name=args.engine, limit=args.limit,
                             cache_dir=args.cache_dir, shard=_shard(args.shard))
    print_json(report)
    return 0


def _shard(text: str) -> tuple[int, int]:
    index, sep, count = text.partition("/")
    try:
        return int(index), int(count)
    except ValueError:
        raise ValueError(f"--shard {text!r}: expected K/N, e.g. 0/4") from None


def train_grasp(args: argparse.Namespace) -> int:
    import numpy as np

    from gamma_jax.grasp.dataset import inputs_from_arrays, load_labels
    from gamma_jax.grasp.scorer import save_scorer, train_scorer
    from gamma_jax.provenance import device_description, git_commit
    from gamma_jax import configs

    config = preset(args, "scorer", args.config)
    train = load_labels(args.labels, args.limit)
    val = load_labels(args.val_labels) if args.val_labels else None

    def progress(epoch, metrics):
        print(json.dumps(metrics), flush=True)

    params, history = train_scorer(config, inputs_from_arrays(train), train["success"].astype(np.float32),
                                   val_inputs=None if val is None else inputs_from_arrays(val),
                                   val_labels=None if val is None else val["success"].astype(np.float32),
                                   progress_fn=progress)
    record = {"command": _command(), "config": configs.to_dict(config), "labels": args.labels,
              "label_limit": args.limit, "train_objects": int(len(np.unique(train["object"]))), "val_labels": args.val_labels, "train_trials": int(len(train["success"])),
              "train_success_rate": float(np.mean(train["success"])), "history": history, "commit": git_commit(),
              "device": device_description(), "backbone": "frozen (features of the shipped articulation network)"}
    save_scorer(args.out, config, params, record)
    print_json({"out": args.out, "last_epoch": history[-1]})
    return 0


def benchmark_objects(args: argparse.Namespace):
    """(name, category, ArticulatedObject) triples from --objects folders or a procedural --split."""
    if args.objects:
        return [(str(folder), (obj := load_object(folder, None, None)).category, obj) for folder in args.objects]
    from gamma_jax.data.splits import split_objects
    from gamma_jax.objects.procedural import generate

    if args.split in ("train", "validation"):
        raise ValueError(f"--split {args.split}: benchmarks run on test splits (unseen-instances, unseen-categories)")
    specs = split_objects(preset(args, "data", args.data), args.split)[:args.limit]
    return [(spec.name, spec.category, generate(spec.category, spec.seed, spec.variety)) for spec in specs]


def load_scorer_for(predictor, path):
    """(ScorerConfig, params) restored against the shapes this predictor's features have."""
    from gamma_jax.grasp.features import example_inputs
    from gamma_jax.grasp.scorer import load_scorer

    if path is None:
        from gamma_jax.assets import CHECKPOINTS

        path = CHECKPOINTS / DEFAULT_SCORER
    config = predictor.net_config
    example = example_inputs(config.sa_levels[-1].out_features, config.head_width)
    return load_scorer(path, example)


def eval_grasp(args: argparse.Namespace) -> int:
    import dataclasses

    from gamma_jax.eval.grasp import run_grasp_benchmark, write_grasp_report
    from gamma_jax.infer.predict import load_predictor

    predictor = load_predictor(args.checkpoint)
    render = dataclasses.replace(preset(args, "render", args.render), num_points=predictor.net_config.num_points)
    config = preset(args, "grasp", args.config)
    config = dataclasses.replace(config, states=args.states, views=args.views)
    out = Path(args.out)
    figures_dir = out.with_name(out.stem + "_figures") if args.figures > 0 else None
    results = run_grasp_benchmark(benchmark_objects(args), predictor, load_scorer_for(predictor, args.scorer),
                                  render, config, seed=args.seed, engine_name=args.engine, cache_dir=args.cache_dir,
                                  figures_dir=figures_dir, max_figures=args.figures)
    write_grasp_report(results, args.out, _command())
    print_json({"out": args.out, "average": results["average"]})
    return 0


def eval_manipulation(args: argparse.Namespace) -> int:
    import dataclasses

    from gamma_jax.eval.manip_bench import run_manipulation_benchmark, write_manipulation_report
    from gamma_jax.infer.predict import load_predictor
    from gamma_jax.manip.tasks import parse_tasks

    if args.object_batch < 1:
        raise ValueError(f"--object-batch {args.object_batch}: must be at least 1 (objects executed together)")
    predictor = load_predictor(args.checkpoint)
    render = dataclasses.replace(preset(args, "render", args.render), num_points=predictor.net_config.num_points)
    config = dataclasses.replace(preset(args, "manip", args.config), trials=args.trials)
    scorer = load_scorer_for(predictor, args.scorer) if args.variant in ("full", "no-adaptation", "oracle") else None
    results = run_manipulation_benchmark(benchmark_objects(args), predictor, scorer, render, parse_tasks(args.tasks),
                                         args.variant, config, seed=args.seed, engine_name=args.engine,
                                         cache_dir=args.cache_dir, deadline_s=args.deadline,
                                         infer_config=preset(args, "infer", args.infer),
                                         object_batch=args.object_batch)
    write_manipulation_report(results, args.out, _command())
    print_json({"out": args.out, "per_task": results["per_task"], "refit": results["refit"]})
    return 0


def eval_table2(args: argparse.Namespace) -> int:
    from gamma_jax.eval.table2 import collect, write_table2

    path = write_table2(collect(args.results), args.out or args.results, _command())
    print(path.read_text())
    return 0


def _benchmark_arguments(parser: argparse.ArgumentParser) -> None:
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--objects", nargs="+", help="object folders (PartNet-Mobility layout)")
    source.add_argument("--split", help="a procedural test split: unseen-instances or unseen-categories")
    parser.add_argument("--limit", type=int, default=None, help="first objects of --split")
    add_preset(parser, "data", "gpu", flag="--data", what="the split's objects (with --split)")
    add_preset(parser, "render", "cpu", flag="--render", what="rendering (points follow the network)")
    parser.add_argument("--checkpoint", default=None, help="articulation network (default: the shipped one)")
    parser.add_argument("--scorer", default=None, help="affordance scorer checkpoint (default: the shipped one)")
    parser.add_argument("--engine", default="native", choices=("native", "mjx"))
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--cache-dir", default=None)
    parser.add_argument("--out", required=True, help="FILE.json (a FILE.md is written beside it)")
    parser.add_argument("--figures", type=int, default=3,
                        help="PNGs of the first N objects' proposals by score, in FILE_figures/ (0: none)")


def register_data(data_sub) -> None:
    """`data grasp`, added to the data group by cli/data.py."""
    grasp = data_sub.add_parser("grasp", help="affordance labels from simulated grasp trials -> resumable shards")
    add_preset(grasp, "grasp", "cpu", what="states, views, proposals and trials an object")
    add_preset(grasp, "data", "gpu", flag="--data", what="the split's objects and rendering")
    add_overrides(grasp, ("grasp", "data"))
    grasp.add_argument("--split", default="train")
    grasp.add_argument("--limit", type=int, default=None)
    grasp.add_argument("--shard", default="0/1", help="K/N: label every N-th object from the K-th (N processes)")
    grasp.add_argument("--checkpoint", default=None)
    grasp.add_argument("--engine", default="native", choices=("native", "mjx"))
    grasp.add_argument("--cache-dir", default=None)
    grasp.add_argument("--out", required=True)
    grasp.set_defaults(func=data_grasp)


def register_eval(eval_sub) -> None:
    """`eval grasp` and `eval manipulation`, added to the eval group by cli/evaluate.py."""
    grasp = eval_sub.add_parser("grasp", help="top-1 vs random grasp success and ROC AUC -> FILE.json + .md")
    _benchmark_arguments(grasp)
    add_preset(grasp, "grasp", "cpu", what="proposals and trials an object")
    add_overrides(grasp, ("grasp", "render", "data"))
    grasp.add_argument("--states", type=int, default=1)
    grasp.add_argument("--views", type=int, default=2)
    grasp.set_defaults(func=eval_grasp)

    manip = eval_sub.add_parser("manipulation", help="push/pull door/drawer success (Table II) -> FILE.json + .md")
    _benchmark_arguments(manip)
    add_preset(manip, "manip", "cpu", what="trials, proposals and the receding-horizon loop")
    add_preset(manip, "infer", "default", flag="--infer", what="clustering and voting (gpu: on the accelerator)")
    add_overrides(manip, ("manip", "render", "data", "infer"))
    manip.add_argument("--tasks", default="push-door,pull-door,push-drawer,pull-drawer")
    manip.add_argument("--trials", type=int, default=5, help="trials a task and object (the paper: 5)")
    manip.add_argument("--variant", default="full", choices=("full", "no-affordance", "no-adaptation", "oracle"))
    manip.add_argument("--deadline", type=float, default=None,
                       help="seconds: start no new object after this (the record says how many ran)")
    manip.add_argument("--object-batch", type=int, default=1,
                       help="objects prepared together (one network, sampler and scorer call) and executed together, "
                            "each segment's refits of all their trials in one batch")
    manip.set_defaults(func=eval_manipulation)

    table2 = eval_sub.add_parser("table2", help="Table II from `eval manipulation` records -> table2.md/.json/.png")
    table2.add_argument("--results", required=True, help="folder of manip_<split>_<variant>.json records")
    table2.add_argument("--out", default=None, help="folder (default: --results)")
    table2.set_defaults(func=eval_table2)


def register(sub) -> None:
    """`train-grasp`."""
    train = sub.add_parser("train-grasp", help="train the affordance scorer on label shards -> checkpoint folder")
    add_preset(train, "scorer", "cpu", what="scorer widths and schedule")
    add_overrides(train, ("scorer",))
    train.add_argument("--labels", required=True, help="folder of `data grasp` shards")
    train.add_argument("--limit", type=int, default=None, help="train on the first N shards (objects) only")
    train.add_argument("--val-labels", default=None)
    train.add_argument("--out", required=True)
    train.set_defaults(func=train_grasp)
