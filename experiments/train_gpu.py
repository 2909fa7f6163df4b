"""Train the gpu preset on an accelerator in time-boxed pieces, rendering the data into memory (no disk round trip).

    python experiments/train_gpu.py --run out/train/gpu --seconds 420 --epochs 12 [--export assets/checkpoints/gamma_gpu]

Each call renders the gpu data preset's train split (and a subsample of the validation split) on the device with
the polytope renderer, then trains (resuming from `--run`'s checkpoints when present) until the schedule ends or
`--seconds` of training have passed, saving a checkpoint before it stops. The GPU machine allows 10-minute commands,
so a full schedule is several calls, each carrying the run folder forward. `--export` writes the inference
checkpoint (variables + NetConfig + record) at the end of every call.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path


from gamma_jax.data.config import get_config as get_data_config
from gamma_jax.data.loader import load_dataset
from gamma_jax.data.online import render_pool
from gamma_jax.model.config import get_config as get_net_config
from gamma_jax.provenance import device_description, git_commit
from gamma_jax.training.checkpoint import save_inference_checkpoint
from gamma_jax.training.config import get_config as get_train_config
from gamma_jax.training.loop import fit


def subsample(arrays: dict, every: int) -> dict:
    return {key: value[::every] for key, value in arrays.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", required=True, help="run folder (checkpoints, metrics); resumed when present")
    parser.add_argument("--seconds", type=float, default=420.0, help="training time budget of this call")
    parser.add_argument("--deadline", type=float, default=None,
                        help="seconds after start by which training must have stopped (rendering and compile count)")
    parser.add_argument("--keep-checkpoints", type=int, default=None)
    parser.add_argument("--epochs", type=int, default=None, help="override the preset's schedule length")
    parser.add_argument("--seg-only-epochs", type=int, default=None)
    parser.add_argument("--warmup-epochs", type=float, default=None)
    parser.add_argument("--train-limit", type=int, default=None, help="first objects of the train split")
    parser.add_argument("--validation-every", type=int, default=10, help="keep every k-th validation view")
    parser.add_argument("--checkpoint-every", type=int, default=500)
    parser.add_argument("--export", default=None, help="inference checkpoint folder written at the end")
    parser.add_argument("--data-preset", default=None, help="override the data preset (cpu for a smoke run)")
    parser.add_argument("--net", default=None, help="override the network preset")
    parser.add_argument("--batch-size", type=int, default=None)
    parser.add_argument("--input-frame", default=None, choices=("camera", "level"),
                        help="network input frame (camera = the authors'; level = gravity-levelled camera frame)")
    parser.add_argument("--init-from", default=None,
                        help="warm start: a new run from this checkpoint's weights (fresh Adam, this schedule)")
    parser.add_argument("--learning-rate", type=float, default=None, help="peak learning rate of the schedule")
    parser.add_argument("--fps", default=None, help="sampling mode (exact|fused|strided); a runtime choice, the "
                        "weights do not depend on it")
    parser.add_argument("--states", type=int, default=None, help="joint states an object (preset: 20)")
    parser.add_argument("--train-objects-per-category", type=int, default=None)
    args = parser.parse_args()

    config = get_train_config("gpu")
    overrides = {"epochs": args.epochs, "seg_only_epochs": args.seg_only_epochs, "warmup_epochs": args.warmup_epochs,
                 "checkpoint_every": args.checkpoint_every,
                 "learning_rate": args.learning_rate,
                 "keep_checkpoints": args.keep_checkpoints, "net": args.net, "batch_size": args.batch_size}
    config = dataclasses.replace(config, **{k: v for k, v in overrides.items() if v is not None})
    if args.data_preset:
        config = dataclasses.replace(config, data=dataclasses.replace(config.data, preset=args.data_preset))
    data_config = get_data_config(config.data.preset)
    if args.states:
        data_config = dataclasses.replace(data_config, states=args.states)
    if args.train_objects_per_category:
        counts = {**data_config.objects_per_category, "train": args.train_objects_per_category}
        data_config = dataclasses.replace(data_config, objects_per_category=counts)
    began = time.perf_counter()
    train = load_dataset(render_pool(data_config, "train", limit=args.train_limit))
    validation = load_dataset(subsample(render_pool(data_config, "validation"), args.validation_every))
    render_s = time.perf_counter() - began
    print(f"rendered {train.num_samples} train + {validation.num_samples} validation clouds in {render_s:.1f} s "
          f"({(train.num_samples * 1 + validation.num_samples * args.validation_every) / render_s:.0f} clouds/s "
          f"incl. conversion and compile)", flush=True)
    net_config = get_net_config(config.net)
    if args.fps:
        net_config = dataclasses.replace(net_config, fps=args.fps)
    if args.input_frame:
        net_config = dataclasses.replace(net_config, input_frame=args.input_frame)
    budget_s = args.seconds
    if args.deadline is not None:
        budget_s = min(budget_s, args.deadline - (time.perf_counter() - began))
        print(f"training budget {budget_s:.0f} s", flush=True)
    init_variables = None
    if args.init_from:
        from gamma_jax.training.checkpoint import load_checkpoint

        init_config, init_variables = load_checkpoint(args.init_from, expected=net_config)
        print(f"warm start from {args.init_from}", flush=True)
    result = fit(config, args.run, net_config=net_config, train_data=train, validation_data=validation,
                 time_budget_s=budget_s, init_variables=init_variables)
    history = result.history
    summary = {"step": int(result.state.step), "epochs_done": len(history), "epochs_planned": config.epochs,
               "finished": not result.interrupted, "resumed_from": result.resumed_from,
               "render_s": render_s, "init_from": args.init_from, "train_samples": train.num_samples,
               "validation_samples": validation.num_samples, "device": device_description(),
               "commit": git_commit(), "last_epoch": history[-1] if history else None}
    print(json.dumps(summary, indent=1), flush=True)
    if args.export:
        record = {"train_config": json.loads(json.dumps(dataclasses.asdict(config))),
                  "data": {"preset": data_config.name, "seed": data_config.seed, "states": data_config.states,
                           "views": data_config.views,
                           "train_objects": len({*train.objects}), "train_clouds": train.num_samples,
                           "validation_clouds": validation.num_samples,
                           "validation_every": args.validation_every},
                  **summary}
        variables = {"params": result.state.params, "batch_stats": result.state.batch_stats}
        save_inference_checkpoint(args.export, result.net_config, variables, record)
        print(f"exported {args.export}", flush=True)
    Path(args.run, "gpu_calls.jsonl").open("a").write(json.dumps(summary) + "\n")


if __name__ == "__main__":
    main()
