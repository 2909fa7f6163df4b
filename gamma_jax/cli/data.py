"""`gamma-jax render` (labelled clouds of one object folder) and `gamma-jax data` (dataset splits into shards)."""

from __future__ import annotations

import argparse
from pathlib import Path

from gamma_jax.cli.common import add_overrides, add_preset, add_scale, load_object, preset, print_json


def render(args: argparse.Namespace) -> int:
    """Render labelled clouds of any object folder into one file with the dataset shards' keys."""
    import jax
    import numpy as np

    from gamma_jax.data.generate import render_object
    from gamma_jax.data.plot import plot_cloud
    from gamma_jax.data.shards import write_shard

    config = preset(args, "render", args.config)
    obj = load_object(args.object_dir, args.scale, args.target_diagonal)
    out = Path(args.out)
    arrays, scene = render_object(obj, out.with_suffix("") / "mjcf", jax.random.key(args.seed), args.states,
                                  args.views, config, cache_dir=args.cache_dir)
    meta = {"object": obj.name, "category": obj.category, "split": "none", "source": str(args.object_dir),
            "seed": np.int64(args.seed), "diagonal": np.float64(2 * scene.radius)}
    write_shard(out, arrays, meta)
    report = {"out": str(out), "samples": int(arrays["points"].shape[0]), "parts": list(scene.part_links)}
    if args.png:
        report["pictures"] = [str(plot_cloud(arrays, i, out.with_name(f"{out.stem}_{i}.png"),
                                             title=f"{obj.name} ({obj.category}) sample {i}"))
                              for i in range(min(args.png, arrays["points"].shape[0]))]
    print_json(report)
    return 0


def generate(args: argparse.Namespace) -> int:
    from gamma_jax.data.generate import generate_split

    report = generate_split(preset(args, "data", args.config), args.split, args.out, limit=args.limit,
                            cache_dir=args.cache_dir)
    print_json(report)
    return 0


def show(args: argparse.Namespace) -> int:
    from gamma_jax.data.plot import plot_cloud
    from gamma_jax.data.shards import read_shard

    arrays = read_shard(args.file)
    print(plot_cloud(arrays, args.sample, args.out, title=f"{arrays['object']} sample {args.sample}"))
    return 0


def register(sub) -> None:
    from gamma_jax.data.config import SPLITS

    cloud = sub.add_parser("render", help="labelled clouds of an object folder -> FILE.npz (dataset keys)")
    cloud.add_argument("object_dir")
    cloud.add_argument("--states", type=int, default=2)
    cloud.add_argument("--views", type=int, default=2)
    cloud.add_argument("--seed", type=int, default=0)
    cloud.add_argument("--out", required=True)
    add_preset(cloud, "render", "cpu", what="rendering (image size, points, ray caster)")
    add_overrides(cloud, ("render",))
    cloud.add_argument("--png", type=int, default=0, help="also draw the first PNG samples")
    cloud.add_argument("--cache-dir", default=None)
    add_scale(cloud)
    cloud.set_defaults(func=render)

    data = sub.add_parser("data", help="datasets of labelled clouds")
    data_sub = data.add_subparsers(dest="data_command", required=True)
    gen = data_sub.add_parser("generate", help="render a split into resumable shards")
    add_preset(gen, "data", "cpu", what="dataset (objects a split, states, views, rendering)")
    add_overrides(gen, ("data",))
    gen.add_argument("--split", required=True, choices=SPLITS)
    gen.add_argument("--out", required=True)
    gen.add_argument("--limit", type=int, default=None, help="only the first LIMIT objects of the split")
    gen.add_argument("--cache-dir", default=None)
    gen.set_defaults(func=generate)
    draw = data_sub.add_parser("show", help="PNG of one sample of a shard or render file")
    draw.add_argument("file")
    draw.add_argument("--sample", type=int, default=0)
    draw.add_argument("--out", required=True)
    draw.set_defaults(func=show)
    from gamma_jax.cli.grasp import register_data

    register_data(data_sub)
