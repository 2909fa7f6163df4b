"""Train the articulation network end to end: data (shards or rendered into memory), warm start, fit, export.

    run = resolve("cpu", {"train": {"epochs": "4"}})          # presets from gamma_jax.configs, --set overrides
    train(run.train, "out/train/cpu", net_config=run.net, data_config=run.data)

renders the data preset's missing shards (or, with `DataSource.in_memory`, every cloud into host memory: the
accelerator path), warm-starts from `TrainConfig.init_from` for a new run, trains (resuming from
`out/train/cpu/checkpoints` when present) and writes `out/train/cpu/inference/`: the variables, the NetConfig and
`record.json` (the three configs, the data's seeds and counts, commit, device, epochs, final validation metrics).
A run stopped by its `deadline_s` saves a checkpoint and still exports what it has (`"finished": false`); the next
call with the same arguments resumes.
"""

from __future__ import annotations

import dataclasses
import json
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from gamma_jax.configs import get, override, to_dict
from gamma_jax.data.config import DataConfig
from gamma_jax.model.config import NetConfig
from gamma_jax.training.config import TrainConfig
from gamma_jax.training.loop import ProgressFn, fit

INFERENCE = "inference"
SECTIONS = ("train", "net", "data")  # what `resolve` (and `gamma-jax train --set`) configures


@dataclasses.dataclass(frozen=True)
class RunConfigs:
    """The three configs of a training run."""

    train: TrainConfig
    net: NetConfig
    data: DataConfig


def resolve(preset: str | TrainConfig, overrides: Mapping[str, Mapping[str, Any]] | None = None) -> RunConfigs:
    """A training preset (or config) with the network and data presets it names, each with `overrides[section]`
    applied ({"train" | "net" | "data": {dotted field: value}}). "train" goes first, so `train.net=cpu` chooses the
    network preset that the "net" overrides then change."""
    overrides = overrides or {}
    unknown = sorted(set(overrides) - set(SECTIONS))
    if unknown:
        raise ValueError(f"training configs have sections {SECTIONS}, not {unknown}")
    config = get("train", preset) if isinstance(preset, str) else preset
    config = override(config, overrides.get("train"), where="train")
    net = get("net", config.net, overrides.get("net"))
    data = get("data", config.data.preset, overrides.get("data"))
    return RunConfigs(config, net, data)


def train(config: TrainConfig, out_dir: str | os.PathLike, *, net_config: NetConfig | None = None,
          data_config: DataConfig | None = None, deadline_s: float | None = None,
          stop_after_steps: int | None = None, progress_fn: ProgressFn | None = None, verbose: bool = False,
          devices=None) -> dict:
    """Train `config` into `out_dir` (see the module docstring) and return a summary dict. `net_config` and
    `data_config` default to the presets `config` names; `deadline_s` stops training (checkpoint and export saved)
    once that many seconds have passed since this call began, data rendering included; `stop_after_steps` is a
    simulated kill for tests (nothing saved, nothing exported); `verbose` shows the renderers' progress bars."""
    from gamma_jax.provenance import device_description, git_commit
    from gamma_jax.training.checkpoint import save_inference_checkpoint

    began = time.perf_counter()
    out_dir = Path(out_dir)
    net_config = net_config or get("net", config.net)
    data_config = data_config or get("data", config.data.preset)
    train_data, validation_data, data_info = load_data(config, data_config, verbose=verbose)
    if progress_fn is not None:
        progress_fn(0, {"event": "data", **data_info})
    init_variables = None
    if config.init_from is not None and not _has_checkpoints(out_dir):
        init_variables = warm_start_variables(config.init_from, net_config)
    budget = None if deadline_s is None else max(deadline_s - (time.perf_counter() - began), 0.0)
    result = fit(config, out_dir, net_config=net_config, train_data=train_data, validation_data=validation_data,
                 stop_after_steps=stop_after_steps, time_budget_s=budget, devices=devices,
                 init_variables=init_variables, progress_fn=progress_fn)
    final = result.history[-1] if result.history else None
    summary = {"out": str(out_dir), "step": int(result.state.step), "finished": not result.interrupted,
               "stopped": result.stopped, "resumed_from": result.resumed_from,
               "seconds": time.perf_counter() - began}
    if result.stopped == "steps" or int(result.state.step) == 0:
        return summary
    record = {"configs": {"train": to_dict(config), "net": to_dict(result.net_config),
                          "data": _data_config_record(config, data_config)},
              "data": data_info, "commit": git_commit(), "device": device_description(),
              "epochs": final["epoch"] if final else 0, "epochs_planned": config.epochs,
              "steps": int(result.state.step), "finished": not result.interrupted, "resumed_from": result.resumed_from,
              "init_from": config.init_from, "seconds": summary["seconds"], "final": final}
    variables = {"params": result.state.params, "batch_stats": result.state.batch_stats}
    summary["inference"] = str(save_inference_checkpoint(out_dir / INFERENCE, result.net_config, variables, record))
    if final:
        summary.update({k: final[k] for k in ("epoch", "train_loss", "train_seg_accuracy", "val_loss",
                                              "val_seg_accuracy", "val_mean_iou")})
    return summary


def load_data(config: TrainConfig, data_config: DataConfig, *, verbose: bool = False):
    """(train, validation, info): the ArticulationData of both splits and a record of where they came from (data
    preset, seeds, objects, clouds, render seconds). Shard directories are rendered where missing when the
    DataSource says `generate_missing` (resumable; a directory of another config is refused)."""
    from gamma_jax.data.loader import load_dataset

    source, began = config.data, time.perf_counter()
    info: dict[str, Any] = {"preset": data_config.name, "seed": data_config.seed, "states": data_config.states,
                            "views": data_config.views, "in_memory": source.in_memory,
                            "validation_every": source.validation_every}
    splits = {}
    for split, directory in (("train", source.train_dir), ("validation", source.validation_dir)):
        if source.in_memory:
            from gamma_jax.data.online import render_pool

            data = load_dataset(render_pool(data_config, split, progress=verbose))
            entry = {"source": "memory", "seed": data_config.seed}
        else:
            _ensure_shards(source, data_config, split, directory, verbose)
            data = load_dataset(directory)
            entry = {"source": str(directory), **_manifest_entry(directory)}
        if split == "validation" and source.validation_every > 1:
            data = dataclasses.replace(data, arrays={k: v[::source.validation_every] for k, v in data.arrays.items()})
        entry.update(objects=len(np.unique(data.arrays["object"])), clouds=data.num_samples)
        splits[split], info[split] = data, entry
    info["render_s"] = time.perf_counter() - began
    return splits["train"], splits["validation"], info


def warm_start_variables(path: str | os.PathLike, net_config: NetConfig) -> dict:
    """{params, batch_stats} of the checkpoint at `path` (its network must match `net_config`'s architecture)."""
    from gamma_jax.training.checkpoint import load_checkpoint

    if not Path(path).exists():
        raise FileNotFoundError(f"train.init_from={path}: no checkpoint there (train the run it continues first, "
                                f"e.g. `gamma-jax train --config gpu` before `--config gpu_finetune`)")
    return load_checkpoint(path, expected=net_config)[1]


def _ensure_shards(source, data_config: DataConfig, split: str, directory: str, verbose: bool) -> None:
    if source.generate_missing:
        from gamma_jax.data.generate import generate_split

        generate_split(data_config, split, directory, progress=verbose)  # renders only what is missing
    elif not any(Path(directory).glob("shard_*.npz")):
        raise FileNotFoundError(f"{directory}: no shards; render them with `gamma-jax data generate --config "
                                f"{source.preset} --split {split} --out {directory}`")


def _manifest_entry(directory: str) -> dict:
    manifest = Path(directory) / "manifest.json"
    if not manifest.exists():
        return {}
    data = json.loads(manifest.read_text())
    return {"preset": data["config"]["name"], "seed": data["seed"], "commit": data.get("commit")}


def _data_config_record(config: TrainConfig, data_config: DataConfig) -> dict | None:
    """The data config the clouds were made with: this run's, or (existing shards) the one their manifest names."""
    if config.data.in_memory or config.data.generate_missing:
        return to_dict(data_config)
    manifest = Path(config.data.train_dir) / "manifest.json"
    return json.loads(manifest.read_text())["config"] if manifest.exists() else None


def _has_checkpoints(out_dir: Path) -> bool:
    return any(p.name.isdigit() for p in (out_dir / "checkpoints").glob("*"))
