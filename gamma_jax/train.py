"""Train the articulation network: a thin shell over `gamma_jax.training` (data check, fit, inference export).

`train("cpu", "out/train/cpu")` renders the cpu data preset's train and validation shards if they are missing,
trains (resuming from `out/train/cpu/checkpoints` if present), and writes `out/train/cpu/inference/`: the variables,
the NetConfig and a record (configs, data seeds, commit, device, epochs, final validation metrics).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

from gamma_jax.model.config import NetConfig
from gamma_jax.training.checkpoint import run_configs, save_inference_checkpoint
from gamma_jax.training.config import TrainConfig, get_config
from gamma_jax.training.loop import fit

INFERENCE = "inference"


def ensure_data(config: TrainConfig, progress: bool = True) -> None:
    """Render the train / validation shards of `config.data.preset` where the directories hold none."""
    from gamma_jax.data.config import get_config as get_data_config
    from gamma_jax.data.generate import generate_split

    for split, directory in (("train", config.data.train_dir), ("validation", config.data.validation_dir)):
        if any(Path(directory).glob("shard_*.npz")):
            continue
        if not config.data.generate_missing:
            raise FileNotFoundError(f"{directory}: no shards; render them with `gamma-jax data generate --config "
                                    f"{config.data.preset} --split {split} --out {directory}`")
        generate_split(get_data_config(config.data.preset), split, directory, progress=progress)


def data_record(config: TrainConfig) -> dict:
    """Seeds and presets of the data a run trained on, from the shard directories' manifests."""
    record = {}
    for split, directory in (("train", config.data.train_dir), ("validation", config.data.validation_dir)):
        manifest = Path(directory) / "manifest.json"
        entry = {"dir": str(directory)}
        if manifest.exists():
            data = json.loads(manifest.read_text())
            entry.update(preset=data["config"]["name"], seed=data["seed"], objects=len(data["objects"]),
                         commit=data.get("commit"))
        record[split] = entry
    return record


def train(config: TrainConfig | str, out_dir: str | os.PathLike, *, net_config: NetConfig | None = None,
          stop_after_steps: int | None = None, progress: bool = True) -> dict:
    """Train `config` (a TrainConfig or preset name; `net_config` overrides its network preset) into `out_dir`,
    export the result to `out_dir/inference`, and return a summary dict."""
    from gamma_jax.provenance import device_description, git_commit

    config = get_config(config) if isinstance(config, str) else config
    out_dir = Path(out_dir)
    began = time.perf_counter()
    ensure_data(config, progress=progress)
    result = fit(config, out_dir, net_config=net_config, stop_after_steps=stop_after_steps, progress=progress)
    summary = {"out": str(out_dir), "step": int(result.state.step), "interrupted": result.interrupted,
               "resumed_from": result.resumed_from, "seconds": time.perf_counter() - began}
    if result.interrupted or not result.history:
        return summary
    final = result.history[-1]
    record = {"configs": run_configs(config, result.net_config), "data": data_record(config),
              "commit": git_commit(), "device": device_description(), "epochs": final["epoch"],
              "steps": final["step"], "final": final}
    variables = {"params": result.state.params, "batch_stats": result.state.batch_stats}
    summary["inference"] = str(save_inference_checkpoint(out_dir / INFERENCE, result.net_config, variables, record))
    summary.update({k: final[k] for k in ("epoch", "train_loss", "train_seg_accuracy", "val_loss",
                                          "val_seg_accuracy", "val_mean_iou")})
    return summary
