"""`gamma-jax`: a thin command-line shell over the library. Every subcommand is a few calls into gamma_jax."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _load_object(folder: str, scale: float | None, target_diagonal: float | None):
    from gamma_jax.objects.partnet import load_partnet

    return load_partnet(folder, scale=scale, target_diagonal=target_diagonal)


def cmd_objects_generate(args: argparse.Namespace) -> int:
    from gamma_jax.objects.procedural import generate_folders

    folders = generate_folders(args.category, args.count, args.seed, args.out)
    print(json.dumps({"category": args.category, "seed": args.seed, "folders": [str(f) for f in folders]}, indent=2))
    return 0


def cmd_objects_convert(args: argparse.Namespace) -> int:
    from gamma_jax.objects.mjcf import convert

    obj = _load_object(args.object_dir, args.scale, args.target_diagonal)
    result = convert(obj, args.out, cache_dir=args.cache_dir)
    print(json.dumps(result.summary(), indent=2))
    return 0


def cmd_objects_show(args: argparse.Namespace) -> int:
    from gamma_jax.objects.mjcf import load_converted
    from gamma_jax.objects.plot import plot_model

    model = load_converted(args.model_xml)
    path = plot_model(model, args.out, open_fraction=args.open, title=Path(args.model_xml).stem)
    print(path)
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """The pipeline end to end on an embedded default object (see gamma_jax/demo.py)."""
    from gamma_jax.demo import run_demo

    summary = run_demo(args.category, args.seed, args.out, cache_dir=args.cache_dir, checkpoint=args.checkpoint)
    print(json.dumps(summary, indent=2))
    return 0


def cmd_render(args: argparse.Namespace) -> int:
    """Render labelled clouds of any object folder into one file with the dataset shards' keys."""
    import dataclasses

    import numpy as np

    from gamma_jax.data.config import get_config
    from gamma_jax.data.generate import render_object
    from gamma_jax.data.plot import plot_cloud
    from gamma_jax.data.shards import write_shard

    import jax

    config = get_config(args.config)
    render = config.render if args.backend is None else dataclasses.replace(config.render, backend=args.backend)
    obj = _load_object(args.object_dir, args.scale, args.target_diagonal)
    out = Path(args.out)
    arrays, scene = render_object(obj, out.with_suffix("") / "mjcf", jax.random.key(args.seed), args.states,
                                  args.views, render, cache_dir=args.cache_dir)
    meta = {"object": obj.name, "category": obj.category, "split": "none", "source": str(args.object_dir),
            "seed": np.int64(args.seed), "diagonal": np.float64(2 * scene.radius)}
    write_shard(out, arrays, meta)
    report = {"out": str(out), "samples": int(arrays["points"].shape[0]), "parts": list(scene.part_links)}
    if args.png:
        report["pictures"] = [str(plot_cloud(arrays, i, out.with_name(f"{out.stem}_{i}.png"),
                                             title=f"{obj.name} ({obj.category}) sample {i}"))
                              for i in range(min(args.png, arrays["points"].shape[0]))]
    print(json.dumps(report, indent=2))
    return 0


def cmd_data_generate(args: argparse.Namespace) -> int:
    from gamma_jax.data.config import get_config
    from gamma_jax.data.generate import generate_split

    report = generate_split(get_config(args.config), args.split, args.out, limit=args.limit,
                            cache_dir=args.cache_dir)
    print(json.dumps(report, indent=2))
    return 0


def cmd_data_show(args: argparse.Namespace) -> int:
    from gamma_jax.data.plot import plot_cloud
    from gamma_jax.data.shards import read_shard

    arrays = read_shard(args.file)
    print(plot_cloud(arrays, args.sample, args.out, title=f"{arrays['object']} sample {args.sample}"))
    return 0


def _sensor(name: str):
    from gamma_jax.data.augment import SensorConfig

    return SensorConfig.realistic() if name == "realistic" else SensorConfig.off()


def _infer_config(name: str):
    from gamma_jax.infer.cluster import INFER_PRESETS

    return INFER_PRESETS[name]()


def cmd_predict(args: argparse.Namespace) -> int:
    """Articulation estimates of the clouds in a render/shard file (or a plain .npz / .npy of points)."""
    import numpy as np

    from gamma_jax.infer.predict import load_predictor, predict

    path = Path(args.cloud)
    try:
        loaded = np.load(path, allow_pickle=False)
        rotations = None
        if isinstance(loaded, np.ndarray):  # a plain .npy of points
            points = loaded
        else:
            with loaded:
                points = np.asarray(loaded["points"])
                if "camera_rotation" in loaded.files:
                    rotations = np.asarray(loaded["camera_rotation"], np.float64).reshape(-1, 3, 3)
    except (OSError, ValueError, KeyError, EOFError) as err:
        raise ValueError(f"{path}: not a cloud file with a 'points' array ({err})") from None
    if points.ndim not in (2, 3) or points.shape[-1] != 3:
        raise ValueError(f"{path}: points of shape {points.shape}; expected (N, 3) or (B, N, 3)")
    clouds = points[None] if points.ndim == 2 else points
    samples = range(len(clouds)) if args.sample is None else [args.sample]
    if args.sample is not None and not 0 <= args.sample < len(clouds):
        raise ValueError(f"{path}: --sample {args.sample} out of range (the file holds {len(clouds)} clouds)")
    from gamma_jax.data.frames import up_in_camera

    if args.up is not None:
        ups = np.broadcast_to(np.asarray(args.up, np.float64), (len(clouds), 3))
    elif rotations is not None and len(rotations) == len(clouds):
        ups = up_in_camera(rotations)
    else:
        ups = [None] * len(clouds)
    predictor = load_predictor(args.checkpoint)
    estimates = [predict(clouds[i], predictor, _infer_config(args.infer), up=ups[i]).to_dict() for i in samples]
    out = {"cloud": str(path), "checkpoint": predictor.source, "samples": list(samples), "estimates": estimates}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(json.dumps({"out": args.out, "parts": [len(e["parts"]) for e in estimates]}))
    return 0


def cmd_eval_modeling(args: argparse.Namespace) -> int:
    import dataclasses

    from gamma_jax.data.config import get_config
    from gamma_jax.eval.benchmark import run_on_folders
    from gamma_jax.infer.predict import load_predictor

    render = get_config(args.config).render
    render = render if args.backend is None else dataclasses.replace(render, backend=args.backend)
    results = run_on_folders(args.objects, load_predictor(args.checkpoint), args.out, states=args.states,
                             views=args.views, seed=args.seed, render=render, sensor=_sensor(args.sensor),
                             infer_config=_infer_config(args.infer), cache_dir=args.cache_dir)
    print(json.dumps({"out": args.out, "average": results["average"]}, indent=1, default=float))
    return 0


def cmd_eval_table1(args: argparse.Namespace) -> int:
    from gamma_jax.data.augment import SensorConfig
    from gamma_jax.data.config import get_config
    from gamma_jax.eval.benchmark import run_table_one
    from gamma_jax.infer.predict import load_predictor

    import dataclasses

    sensors = [("clean", SensorConfig.off())] + ([("realistic", SensorConfig.realistic())] if args.robustness else [])
    config = get_config(args.config)
    overrides = {"states": args.states, "views": args.views}
    config = dataclasses.replace(config, **{k: v for k, v in overrides.items() if v is not None})
    if args.backend is not None:
        config = dataclasses.replace(config, render=dataclasses.replace(config.render, backend=args.backend))
    results = run_table_one(config, load_predictor(args.checkpoint), args.out, limit=args.limit,
                            sensors=sensors, infer_config=_infer_config(args.infer), seed=args.seed,
                            command="gamma-jax " + " ".join(sys.argv[1:]))
    print(json.dumps({k: v["average"] for k, v in results.items()}, indent=1, default=float))
    return 0


def cmd_train(args: argparse.Namespace) -> int:
    import dataclasses

    from gamma_jax.train import train
    from gamma_jax.training.config import default_preset, get_config

    config = get_config(args.config or default_preset())
    if args.epochs is not None:
        config = dataclasses.replace(config, epochs=args.epochs)
    out = args.out or f"out/train/{config.name}"
    print(json.dumps(train(config, out, stop_after_steps=args.stop_after_steps), indent=1, default=float))
    return 0


def build_parser() -> argparse.ArgumentParser:
    from gamma_jax.objects.types import ALL_CATEGORIES

    parser = argparse.ArgumentParser(prog="gamma-jax", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)

    objects = sub.add_parser("objects", help="generate, convert and draw articulated objects")
    objects_sub = objects.add_subparsers(dest="objects_command", required=True)

    gen = objects_sub.add_parser("generate", help="write procedural objects as PartNet-Mobility folders")
    gen.add_argument("--category", required=True, choices=ALL_CATEGORIES)
    gen.add_argument("--count", type=int, default=1)
    gen.add_argument("--seed", type=int, default=0)
    gen.add_argument("--out", required=True)
    gen.set_defaults(func=cmd_objects_generate)

    conv = objects_sub.add_parser("convert", help="PartNet-Mobility folder -> MJCF with convex hulls; prints JSON")
    conv.add_argument("object_dir")
    conv.add_argument("--out", required=True)
    conv.add_argument("--cache-dir", default=None, help="CoACD cache (default $GAMMA_JAX_CACHE/coacd)")
    scale = conv.add_mutually_exclusive_group()
    scale.add_argument("--scale", type=float, default=None, help="multiply the native size by this factor")
    scale.add_argument("--target-diagonal", type=float, default=None, help="rescale to this bbox diagonal")
    conv.set_defaults(func=cmd_objects_convert)

    show = objects_sub.add_parser("show", help="draw a converted MJCF model to PNG with its joint axes")
    show.add_argument("model_xml")
    show.add_argument("--out", required=True)
    show.add_argument("--open", type=float, default=0.5, help="fraction of each joint range to open")
    show.set_defaults(func=cmd_objects_show)

    render = sub.add_parser("render", help="labelled clouds of an object folder -> FILE.npz (dataset keys)")
    render.add_argument("object_dir")
    render.add_argument("--states", type=int, default=2)
    render.add_argument("--views", type=int, default=2)
    render.add_argument("--seed", type=int, default=0)
    render.add_argument("--out", required=True)
    render.add_argument("--config", default="cpu", choices=("cpu", "gpu"), help="render preset (size, points)")
    render.add_argument("--backend", default=None, choices=("mjx", "native", "polytope"), help="override the preset's")
    render.add_argument("--png", type=int, default=0, help="also draw the first PNG samples")
    render.add_argument("--cache-dir", default=None)
    rscale = render.add_mutually_exclusive_group()
    rscale.add_argument("--scale", type=float, default=None)
    rscale.add_argument("--target-diagonal", type=float, default=None)
    render.set_defaults(func=cmd_render)

    data = sub.add_parser("data", help="datasets of labelled clouds")
    data_sub = data.add_subparsers(dest="data_command", required=True)
    dgen = data_sub.add_parser("generate", help="render a split into resumable shards")
    dgen.add_argument("--config", default="cpu", choices=("cpu", "gpu"))
    dgen.add_argument("--split", required=True,
                      choices=("train", "validation", "unseen-instances", "unseen-categories"))
    dgen.add_argument("--out", required=True)
    dgen.add_argument("--limit", type=int, default=None, help="only the first LIMIT objects of the split")
    dgen.add_argument("--cache-dir", default=None)
    dgen.set_defaults(func=cmd_data_generate)
    dshow = data_sub.add_parser("show", help="PNG of one sample of a shard or render file")
    dshow.add_argument("file")
    dshow.add_argument("--sample", type=int, default=0)
    dshow.add_argument("--out", required=True)
    dshow.set_defaults(func=cmd_data_show)

    pred = sub.add_parser("predict", help="articulation estimates of clouds (render/shard .npz) -> PRED.json")
    pred.add_argument("cloud")
    pred.add_argument("--checkpoint", default=None, help="default: the shipped assets/checkpoints/gamma_gpu")
    pred.add_argument("--sample", type=int, default=None, help="only this cloud of the file")
    pred.add_argument("--infer", choices=("default", "authors", "robust"), default="default",
                      help="clustering and voting preset (gamma_jax.infer.cluster.INFER_PRESETS)")
    pred.add_argument("--up", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                      help="world up in the camera frame (default: from the file's camera_rotation); "
                           "level-frame networks need it")
    pred.add_argument("--out", required=True)
    pred.set_defaults(func=cmd_predict)

    evaluate = sub.add_parser("eval", help="benchmarks")
    eval_sub = evaluate.add_subparsers(dest="eval_command", required=True)
    emod = eval_sub.add_parser("modeling", help="modeling benchmark on object folders -> FILE.json + .md + PNGs")
    emod.add_argument("--objects", nargs="+", required=True)
    emod.add_argument("--states", type=int, default=4)
    emod.add_argument("--views", type=int, default=2)
    emod.add_argument("--seed", type=int, default=0)
    emod.add_argument("--config", choices=("cpu", "gpu"), default="gpu", help="render preset (size, points)")
    emod.add_argument("--backend", choices=("mjx", "native", "polytope"), default=None)
    emod.add_argument("--sensor", choices=("off", "realistic"), default="off")
    emod.add_argument("--infer", choices=("default", "authors", "robust"), default="default",
                      help="clustering and voting preset (gamma_jax.infer.cluster.INFER_PRESETS)")
    emod.add_argument("--checkpoint", default=None)
    emod.add_argument("--cache-dir", default=None)
    emod.add_argument("--out", required=True)
    emod.set_defaults(func=cmd_eval_modeling)
    etab = eval_sub.add_parser("table1", help="Table I on the unseen-instances / unseen-categories splits")
    etab.add_argument("--config", choices=("cpu", "gpu"), default="gpu", help="data preset")
    etab.add_argument("--limit", type=int, default=None, help="first LIMIT objects of each split")
    etab.add_argument("--states", type=int, default=None, help="override the preset's joint states an object")
    etab.add_argument("--views", type=int, default=None, help="override the preset's views a state")
    etab.add_argument("--backend", choices=("mjx", "native", "polytope"), default=None)
    etab.add_argument("--robustness", action="store_true", help="also under the sensor-realism switch")
    etab.add_argument("--infer", choices=("default", "authors", "robust"), default="default",
                      help="clustering and voting preset (gamma_jax.infer.cluster.INFER_PRESETS)")
    etab.add_argument("--seed", type=int, default=0)
    etab.add_argument("--checkpoint", default=None)
    etab.add_argument("--out", required=True)
    etab.set_defaults(func=cmd_eval_table1)

    trn = sub.add_parser("train", help="train the articulation network (resumes from OUT/checkpoints)")
    trn.add_argument("--config", default=None, choices=("cpu", "gpu"),
                     help="training preset (default: gpu with an accelerator, else cpu)")
    trn.add_argument("--out", default=None, help="run folder (default out/train/CONFIG)")
    trn.add_argument("--epochs", type=int, default=None, help="override the preset's epochs")
    trn.add_argument("--stop-after-steps", type=int, default=None, help="stop early without saving (a test kill)")
    trn.set_defaults(func=cmd_train)

    demo = sub.add_parser("demo", help="end-to-end demo on an embedded default object")
    demo.add_argument("--category", default="cabinet", choices=ALL_CATEGORIES)
    demo.add_argument("--seed", type=int, default=0)
    demo.add_argument("--out", default="out/demo")
    demo.add_argument("--cache-dir", default=None)
    demo.add_argument("--checkpoint", default=None, help="default: the shipped weights")
    demo.set_defaults(func=cmd_demo)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    for name in ("count", "states", "views"):
        if getattr(args, name, 1) is not None and getattr(args, name, 1) < 1:
            parser.error(f"--{name} must be >= 1")
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:  # format errors name the file and element
        print(f"gamma-jax: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
