"""`gamma-jax train`: train the articulation network (resumes from OUT/checkpoints), a thin shell over
`gamma_jax.training.run`. Without `--config` it runs the recipe of this machine's shipped weights."""

from __future__ import annotations

import argparse

from gamma_jax.cli.common import add_overrides, add_preset, overrides, print_json


def run(args: argparse.Namespace) -> int:
    from gamma_jax.training.config import default_recipe
    from gamma_jax.training.progress import ConsoleProgress
    from gamma_jax.training.run import SECTIONS, resolve, train

    stages = (args.config,) if args.config else default_recipe()
    if args.out and len(stages) > 1:
        raise ValueError(f"--out names one run folder, but the default recipe has stages {stages}: "
                         f"give --config too (each stage trains into out/train/STAGE by default)")
    changes = overrides(args)
    for stage in stages:
        configs = resolve(stage, {s: changes[s] for s in SECTIONS if s in changes})
        out = args.out or f"out/train/{configs.train.name}"
        progress = ConsoleProgress(out, title=f"{configs.train.name}: {configs.net.name} network")
        summary = train(configs.train, out, net_config=configs.net, data_config=configs.data,
                        deadline_s=args.deadline, progress_fn=progress, verbose=True)
        progress.close()
        print_json(summary, indent=1)
        if not summary["finished"]:
            break  # a later stage starts from this one's end
    return 0


def register(sub) -> None:
    trn = sub.add_parser("train", help="train the articulation network (resumes from OUT/checkpoints)")
    add_preset(trn, "train", None, what="the training recipe; without it, the shipped weights' recipe for this "
                                        "machine (cpu, or gpu then gpu_finetune on an accelerator)")
    add_overrides(trn, ("train", "net", "data"))
    trn.add_argument("--out", default=None, help="run folder (default out/train/CONFIG)")
    trn.add_argument("--deadline", type=float, default=None, metavar="SECONDS",
                     help="stop training SECONDS after the start (rendering included), saving a checkpoint and the "
                          "inference export; the same command again resumes (for time-boxed machines)")
    trn.set_defaults(func=run)
