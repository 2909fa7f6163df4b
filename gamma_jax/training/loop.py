"""The training loop: epochs of deterministic batches, periodic orbax checkpoints, resume, validation, metrics.

`fit` picks up the latest checkpoint under `out_dir/checkpoints` (after checking that it was written under the same
TrainConfig and NetConfig), so a killed run restarted with the same arguments ends with exactly the parameters of an
uninterrupted one: batches depend only on (seed, epoch), random draws only on (seed, step). Per epoch it appends a
JSON line to `metrics.jsonl`: epoch, step, lr, seg_only, train_* (the step metrics averaged over the epoch: loss,
seg_accuracy and every *_loss part), val_* (`evaluate`; val_seconds), samples_per_s (training steps only,
compilation excluded) and seconds (the epoch's training time).

Progress goes to `progress_fn(step, metrics)` (as brax's trainers): every LOG_EVERY steps with
`{"event": "step", "epoch", "epochs", "epoch_step", "steps_per_epoch", "loss", "samples_per_s"}` and after each
epoch with `{"event": "epoch", **that epoch's metrics line}`. The loop itself prints and draws nothing
(`gamma_jax.training.progress.ConsoleProgress` is the command line's callback).
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path

from collections.abc import Callable, Mapping
from typing import Any

import jax
import numpy as np

from gamma_jax.data.loader import (ArticulationData, epoch_batches, eval_batches, in_input_frame, load_dataset,
                                    steps_per_epoch)
from gamma_jax.model.config import NetConfig
from gamma_jax.model.config import get_config as get_net_config
from gamma_jax.model.network import ArticulationNet
from gamma_jax.provenance import device_description, git_commit
from gamma_jax.training.checkpoint import checkpoint_manager, restore_latest, run_configs, save_checkpoint
from gamma_jax.training.config import TrainConfig
from gamma_jax.training.step import (NUM_CLASSES, Parallel, TrainState, abstract_state, create_state,
                                     learning_rate_schedule, make_eval_step, make_optimizer, make_train_step)

CLASS_NAMES = ("static", "revolute", "prismatic")
METRICS, CONFIG_JSON = "metrics.jsonl", "config.json"
LOG_EVERY = 10  # steps between "step" progress reports
ProgressFn = Callable[[int, Mapping[str, Any]], None]


@dataclasses.dataclass(frozen=True)
class FitResult:
    state: TrainState
    net_config: NetConfig
    history: list[dict]  # one metrics dict per finished epoch
    stopped: str | None  # None: the schedule ran to its end; "time": the time budget (checkpoint saved); "steps":
    # `stop_after_steps` (nothing saved: a simulated kill)
    resumed_from: int | None  # the checkpoint step this run started from, if any

    @property
    def interrupted(self) -> bool:
        return self.stopped is not None


def evaluate(eval_step, state: TrainState, data: ArticulationData, batch_size: int, parallel: Parallel) -> dict:
    """Mean loss parts over the samples; point accuracy, accuracy on moving points, per-class IoU and their mean
    over the classes present in the ground truth (None for an absent class)."""
    totals = None
    for batch in eval_batches(data, batch_size):
        sums = eval_step(state, parallel.put_batch(batch))
        totals = sums if totals is None else jax.tree.map(lambda a, b: a + b, totals, sums)
    totals = jax.device_get(totals)
    count = float(totals.pop("count"))
    confusion = np.asarray(totals.pop("confusion"), np.float64)
    result = {k: float(v) / count for k, v in totals.items()}
    result["seg_accuracy"] = float(np.trace(confusion) / confusion.sum())
    ious = []
    for c in range(NUM_CLASSES):
        union = confusion[c].sum() + confusion[:, c].sum() - confusion[c, c]
        iou = float(confusion[c, c] / union) if confusion[c].sum() > 0 else None
        result[f"iou_{CLASS_NAMES[c]}"] = iou
        if iou is not None:
            ious.append(iou)
    result["mean_iou"] = float(np.mean(ious))
    moving = confusion[1:].sum()
    result["moving_accuracy"] = float(np.trace(confusion[1:, 1:]) / moving) if moving > 0 else None
    return result


def warm_started(state, variables: dict, parallel):
    """`state` with the params and BatchNorm statistics of `variables` (same tree structure and shapes required)."""
    def placed(name):
        fresh, given = getattr(state, name), variables.get(name, {})
        if jax.tree_util.tree_structure(fresh) != jax.tree_util.tree_structure(given):
            raise ValueError(f"init_variables[{name!r}] does not have this network's structure")
        for a, b in zip(jax.tree_util.tree_leaves(fresh), jax.tree_util.tree_leaves(given)):
            if a.shape != b.shape:
                raise ValueError(f"init_variables[{name!r}]: a leaf of shape {b.shape}, the network wants {a.shape}")
        return jax.device_put(given, parallel.replicated)

    return state.replace(params=placed("params"), batch_stats=placed("batch_stats"))


def fit(config: TrainConfig, out_dir: str | os.PathLike, *, net_config: NetConfig | None = None,
        train_data: ArticulationData | str | os.PathLike | None = None,
        validation_data: ArticulationData | str | os.PathLike | None = None,
        stop_after_steps: int | None = None, time_budget_s: float | None = None, devices=None,
        init_variables: dict | None = None, progress_fn: ProgressFn | None = None) -> FitResult:
    """Train (or resume) under `out_dir`. Data default to `config.data`'s directories; `net_config` to the
    `config.net` preset; `stop_after_steps` stops after that many steps without saving (a simulated kill, for
    tests); `time_budget_s` stops cleanly once that much time has passed, saving a checkpoint first (for time-boxed
    machines: the next call resumes from it). `init_variables` ({"params", "batch_stats"}) warm-starts a new run
    from trained weights with a fresh optimiser and this config's schedule (ignored when resuming). `progress_fn`
    receives the reports of the module docstring."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    net_config = net_config or get_net_config(config.net)
    train_data = _as_data(train_data if train_data is not None else config.data.train_dir)
    validation_data = _as_data(validation_data if validation_data is not None else config.data.validation_dir)
    train_data = in_input_frame(train_data, net_config.input_frame)
    validation_data = in_input_frame(validation_data, net_config.input_frame)
    for data in (train_data, validation_data):
        if data.num_points < net_config.min_points:
            raise ValueError(f"{data.source}: clouds of {data.num_points} points, but the network's first level "
                             f"takes {net_config.min_points} centroids")
    parallel = Parallel.over(devices)
    parallel.check_batch_size(config.batch_size)
    per_epoch = steps_per_epoch(train_data, config.batch_size)
    total_steps = config.epochs * per_epoch

    model = ArticulationNet(net_config)
    tx = make_optimizer(config, per_epoch)
    schedule = learning_rate_schedule(config, per_epoch)
    configs = run_configs(config, net_config)
    manager = checkpoint_manager(out_dir / "checkpoints", config.keep_checkpoints)
    init_key, step_key = jax.random.split(jax.random.key(config.seed))
    state = restore_latest(manager, abstract_state(model, tx, train_data.num_points, parallel), configs)
    resumed_from = None if state is None else int(state.step)
    if state is None:
        state = create_state(model, tx, init_key, train_data.num_points, parallel)
        if init_variables is not None:  # a warm start: these weights, a fresh optimiser and schedule
            state = warm_started(state, init_variables, parallel)
    (out_dir / CONFIG_JSON).write_text(json.dumps({**configs, "commit": git_commit(), "device": device_description(),
                                                   "resumed_from": resumed_from}, indent=1))
    train_step = make_train_step(model, tx, config, parallel)
    eval_step = make_eval_step(model, config, parallel)

    step = int(state.step)
    history = _read_history(out_dir / METRICS, before_epoch=step // per_epoch)
    _write_history(out_dir / METRICS, history)
    step_key = jax.device_put(step_key, parallel.replicated)
    stopped, timer_ready, fit_began = None, False, time.perf_counter()
    for epoch in range(step // per_epoch, config.epochs):
        start = step - epoch * per_epoch
        seg_only = epoch < config.seg_only_epochs
        flag = jax.device_put(np.asarray(seg_only), parallel.replicated)
        sums, epoch_steps, began, timed_steps = None, 0, time.perf_counter(), 0
        clock = began
        for batch in epoch_batches(train_data, config.batch_size, config.seed, epoch, start=start):
            state, metrics = train_step(state, parallel.put_batch(batch), step_key, flag)
            step += 1
            sums, epoch_steps = metrics if sums is None else _add(sums, metrics), epoch_steps + 1
            if not timer_ready:  # the first step of a process includes compilation: time from after it
                jax.block_until_ready(metrics)
                clock, timer_ready = time.perf_counter(), True
            else:
                timed_steps += 1
            if step % config.checkpoint_every == 0 or step == total_steps:
                save_checkpoint(manager, state, configs)
            if progress_fn is not None and (step % LOG_EVERY == 0 or step - epoch * per_epoch == per_epoch):
                rate = timed_steps * config.batch_size / max(time.perf_counter() - clock, 1e-9)
                progress_fn(step, {"event": "step", "epoch": epoch + 1, "epochs": config.epochs,
                                   "epoch_step": step - epoch * per_epoch, "steps_per_epoch": per_epoch,
                                   "loss": float(metrics["loss"]), "samples_per_s": rate})
            if stop_after_steps is not None and step >= stop_after_steps and step < total_steps:
                stopped = "steps"
                break
            if time_budget_s is not None and time.perf_counter() - fit_began > time_budget_s and step < total_steps:
                if step % config.checkpoint_every:  # (a multiple was saved above)
                    save_checkpoint(manager, state, configs)
                stopped = "time"
                break
        if stopped:
            break
        jax.block_until_ready(state)
        now = time.perf_counter()
        seconds, samples_per_s = now - began, timed_steps * config.batch_size / max(now - clock, 1e-9)
        train = {k: float(v) / epoch_steps for k, v in jax.device_get(sums).items()}
        validation = evaluate(eval_step, state, validation_data, config.batch_size, parallel)
        validation["seconds"] = time.perf_counter() - now
        record = {"epoch": epoch + 1, "step": step, "lr": float(schedule(step - 1)), "seg_only": seg_only,
                  "train_steps": epoch_steps, **{f"train_{k}": v for k, v in train.items()},
                  **{f"val_{k}": v for k, v in validation.items()},
                  "samples_per_s": samples_per_s, "seconds": seconds}
        history.append(record)
        with open(out_dir / METRICS, "a") as handle:
            handle.write(json.dumps(record) + "\n")
        if progress_fn is not None:
            progress_fn(step, {"event": "epoch", **record})
    manager.wait_until_finished()
    manager.close()
    return FitResult(state, net_config, history, stopped, resumed_from)


def _as_data(source) -> ArticulationData:
    return source if isinstance(source, ArticulationData) else load_dataset(source)


@jax.jit
def _add(a: dict, b: dict) -> dict:
    """Running sums of the step metrics, kept on the device (one small dispatch a step, no host sync)."""
    return jax.tree.map(lambda x, y: x + y, a, b)


def _read_history(path: Path, before_epoch: int) -> list[dict]:
    """Finished epochs of an earlier (interrupted) run; lines of the epoch being redone are dropped."""
    if not path.exists():
        return []
    lines = [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return [line for line in lines if line["epoch"] <= before_epoch]


def _write_history(path: Path, history: list[dict]) -> None:
    path.write_text("".join(json.dumps(line) + "\n" for line in history))
