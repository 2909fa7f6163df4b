"""`gamma-jax objects`: generate procedural objects, convert object folders to MJCF, draw converted models."""

from __future__ import annotations

import argparse
from pathlib import Path

from gamma_jax.cli.common import add_scale, load_object, print_json


def generate(args: argparse.Namespace) -> int:
    from gamma_jax.objects.procedural import check_variety, generate_folders

    try:
        check_variety(args.category, args.variety)
    except ValueError as error:
        raise SystemExit(f"gamma-jax objects generate: {error}") from None
    folders = generate_folders(args.category, args.count, args.seed, args.out, variety=args.variety)
    print_json({"category": args.category, "seed": args.seed, **({"variety": args.variety} if args.variety else {}),
                "folders": [str(f) for f in folders]})
    return 0


def convert(args: argparse.Namespace) -> int:
    from gamma_jax.objects.mjcf import convert as convert_object

    result = convert_object(load_object(args.object_dir, args.scale, args.target_diagonal), args.out,
                            cache_dir=args.cache_dir)
    print_json(result.summary())
    return 0


def show(args: argparse.Namespace) -> int:
    from gamma_jax.objects.mjcf import load_converted
    from gamma_jax.objects.plot import plot_model

    model = load_converted(args.model_xml)
    print(plot_model(model, args.out, open_fraction=args.open, title=Path(args.model_xml).stem))
    return 0


def register(sub) -> None:
    from gamma_jax.objects.types import ALL_CATEGORIES

    objects = sub.add_parser("objects", help="generate, convert and draw articulated objects")
    objects_sub = objects.add_subparsers(dest="objects_command", required=True)

    gen = objects_sub.add_parser("generate", help="write procedural objects as PartNet-Mobility folders")
    gen.add_argument("--category", required=True, choices=ALL_CATEGORIES)
    gen.add_argument("--count", type=int, default=1)
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--out", required=True)
    gen.add_argument("--variety", type=int, default=0,
                     help="generator variety level (training categories only; 0: the original objects, "
                          "1: + horizontal-hinge doors, ovens, unequal drawer stacks)")
    gen.set_defaults(func=generate)

    conv = objects_sub.add_parser("convert", help="PartNet-Mobility folder -> MJCF with convex hulls; prints JSON")
    conv.add_argument("object_dir")
    conv.add_argument("--out", required=True)
    conv.add_argument("--cache-dir", default=None, help="CoACD cache (default $GAMMA_JAX_CACHE/coacd)")
    add_scale(conv)
    conv.set_defaults(func=convert)

    draw = objects_sub.add_parser("show", help="draw a converted MJCF model to PNG with its joint axes")
    draw.add_argument("model_xml")
    draw.add_argument("--out", required=True)
    draw.add_argument("--open", type=float, default=0.5, help="fraction of each joint range to open")
    draw.set_defaults(func=show)
