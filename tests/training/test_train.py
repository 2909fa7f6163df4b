"""Loader and training: shards -> deterministic batches; a tiny network visibly learns on real rendered clouds;
a resumed run ends bit-identical to an uninterrupted one; the 2-device sharded step; config-mismatch errors."""

from __future__ import annotations

import dataclasses
import fcntl
import hashlib
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gamma_jax.data.generate import generate_split
from gamma_jax.data.loader import (epoch_batches, epoch_permutation, eval_batches, from_arrays, load_dataset,
                                   normalize_batch, steps_per_epoch)
from gamma_jax.data.sample import Sample
from gamma_jax.data.shards import ShardError, read_shard, write_shard
from gamma_jax.model.network import apply_model
from gamma_jax.configs import from_dict, names, to_dict
from gamma_jax.training.checkpoint import load_checkpoint, read_record
from gamma_jax.training.config import ConfigMismatchError, TrainConfig, default_recipe
from gamma_jax.training.config import get_config as get_train_config
from gamma_jax.training.loop import fit
from gamma_jax.training.progress import ConsoleProgress
from gamma_jax.training.run import train
from gamma_jax.training.step import learning_rate_schedule
from tests.helpers import REPO
from tests.helpers.tiny import tiny_data_config, tiny_net, tiny_train_config, two_train_steps


@pytest.fixture(scope="session")
def tiny_data():
    """{split: shard dir} rendered once into the tests' cache (generation resumes, so later runs reuse it). A file
    lock serialises the pytest-xdist workers: two generating into one folder would discard each other's temp files."""
    cfg = tiny_data_config()
    tag = hashlib.sha1(json.dumps(dataclasses.asdict(cfg), sort_keys=True, default=str).encode()).hexdigest()[:10]
    base = REPO / ".cache" / "test_train" / tag
    base.mkdir(parents=True, exist_ok=True)
    dirs = {}
    with open(base / "generate.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        for split in ("train", "validation"):
            generate_split(cfg, split, base / split, progress=False)
            dirs[split] = str(base / split)
    return dirs


def test_loader_stacks_shards_and_names_bad_ones(tiny_data, tmp_path):
    data = load_dataset(tiny_data["train"])
    assert data.num_samples == 32 and data.num_points == 512
    assert data.arrays["points"].shape == (32, 512, 3) and data.arrays["cls"].dtype == np.int8
    assert [data.categories[c] for c in np.unique(data.arrays["category"])] == ["cabinet", "door", "microwave",
                                                                                "refrigerator"]
    assert len(data.objects) == 4 and np.bincount(data.arrays["object"]).tolist() == [8, 8, 8, 8]
    shard = read_shard(os.path.join(tiny_data["train"], "shard_00000.npz"))
    np.testing.assert_array_equal(data.arrays["points"][:8], shard["points"])
    # the same clouds handed over in memory (as the online renderer does) load the same way
    memory = from_arrays({**{k: shard[k] for k in shard}, "category": shard["category"]})
    np.testing.assert_array_equal(memory.arrays["offset"], shard["offset"])
    assert memory.categories[memory.arrays["category"][0]] == str(shard["category"])
    with pytest.raises(ValueError, match="lack keys"):
        from_arrays({"points": shard["points"]})

    bad = tmp_path / "bad"
    shutil.copytree(tiny_data["train"], bad)
    (bad / "shard_00002.npz").write_bytes(b"not a zip")
    with pytest.raises(ShardError, match="shard_00002"):
        load_dataset(bad)
    meta = {k: shard[k] for k in ("object", "category", "split", "source", "seed", "diagonal")}
    fewer = {k: (v[:, :256] if v.ndim >= 2 and v.shape[1] == 512 else v) for k, v in shard.items() if k not in meta}
    write_shard(bad / "shard_00002.npz", fewer, meta)
    with pytest.raises(ShardError, match=r"shard_00002.*256 points.*shard_00000.*512"):
        load_dataset(bad)
    with pytest.raises(FileNotFoundError, match="no shard"):
        load_dataset(tmp_path / "empty")


def test_epoch_batches_are_deterministic_and_drop_the_remainder(tiny_data):
    data = load_dataset(tiny_data["train"])
    assert steps_per_epoch(data, 5) == 6
    first = [b.points for b in epoch_batches(data, 5, seed=3, epoch=1)]
    again = [b.points for b in epoch_batches(data, 5, seed=3, epoch=1)]
    assert len(first) == 6 and all((a == b).all() for a, b in zip(first, again))
    batch = next(epoch_batches(data, 5, seed=3, epoch=1))
    order = epoch_permutation(data.num_samples, 3, 1)[:5]  # the rows of the first batch, labels and all
    np.testing.assert_array_equal(batch.labels.offset, data.arrays["offset"][order])
    assert batch.points.shape == (5, data.num_points, 3) and batch.weight is None
    points = first
    resumed = [b.points for b in epoch_batches(data, 5, seed=3, epoch=1, start=4)]
    assert len(resumed) == 2 and all((a == b).all() for a, b in zip(points[4:], resumed))
    other = [b.points for b in epoch_batches(data, 5, seed=3, epoch=2)]
    assert not all((a == b).all() for a, b in zip(points, other))
    seen = np.concatenate(points).reshape(30, -1)
    assert len(np.unique(seen, axis=0)) == 30  # no sample twice within an epoch
    padded = list(eval_batches(data, 5))
    assert len(padded) == 7 and padded[-1].weight.tolist() == [1, 1, 0, 0, 0]
    with pytest.raises(ValueError, match="less than one batch"):
        steps_per_epoch(data, 64)


def test_normalize_batch_puts_clouds_and_targets_in_the_authors_frame(tiny_data):
    data = load_dataset(tiny_data["train"])
    batch = next(epoch_batches(data, 4, seed=0, epoch=0))
    out, centre, scale = jax.device_get(normalize_batch(batch))
    extent = out.points.max(1) - out.points.min(1)
    np.testing.assert_allclose(extent.max(-1), 1.0, rtol=1e-5)
    np.testing.assert_allclose(out.points.max(1) + out.points.min(1), 0.0, atol=1e-5)
    scale, centre = scale[:, None, None], centre[:, None, :]
    # centroids and axis feet map like points; directions stay unit vectors
    np.testing.assert_allclose(out.points + out.labels.offset,
                               (batch.points + batch.labels.offset - centre) / scale, atol=1e-5)
    moving = batch.labels.cls > 0
    np.testing.assert_allclose(out.points[moving] + out.labels.projection[moving],
                               ((batch.points + batch.labels.projection - centre) / scale)[moving], atol=1e-5)
    np.testing.assert_array_equal(out.labels.direction, batch.labels.direction)
    assert out.labels.cls.dtype == np.int32 and out.labels.instance.dtype == np.int32


# ----------------------------------------------------------------------------------------------------- training

@pytest.fixture(scope="module")
def trained(tiny_data, tmp_path_factory):
    """One uninterrupted run of the tiny config (8 epochs of 8 steps), shared by the tests below."""
    out = tmp_path_factory.mktemp("uninterrupted")
    config = tiny_train_config(tiny_data)
    events, console = [], ConsoleProgress(out, title="tiny")  # the command line's callback draws curves.png

    def progress_fn(step, metrics):
        events.append((step, dict(metrics)))
        # every event but the first 7 epochs' ends, where the console would redraw curves.png (matplotlib: 2-5 s a
        # figure on 2 cores): the last epoch's redraw (from all of metrics.jsonl) is the one checked below
        if metrics.get("event") != "epoch" or metrics["epoch"] == config.epochs:
            console(step, metrics)

    summary = train(config, out, net_config=tiny_net(), progress_fn=progress_fn)
    console.close()
    summary["events"] = events
    return config, out, summary


@pytest.mark.slow
def test_tiny_network_visibly_learns(trained):
    config, out, summary = trained
    history = [json.loads(line) for line in (out / "metrics.jsonl").read_text().splitlines()]
    assert [h["epoch"] for h in history] == list(range(1, 9)) and history[-1]["step"] == 64
    assert history[0]["seg_only"] and not history[1]["seg_only"]
    first, last = history[0], history[-1]
    assert last["train_seg_loss"] < 0.7 * first["train_seg_loss"]
    assert last["train_seg_accuracy"] > first["train_seg_accuracy"] + 0.3
    full = history[1:]  # the regression heads train from epoch 2 on
    for part in ("offset_loss", "projection_loss", "direction_loss"):
        assert full[-1][f"train_{part}"] < full[0][f"train_{part}"], part
    # on the unseen validation objects: the segmentation loss falls and doors start to be found
    assert last["val_seg_loss"] < 0.9 * first["val_seg_loss"]
    assert first["val_iou_revolute"] < 0.05 and last["val_iou_revolute"] > 0.1
    assert all(np.isfinite(h["train_loss"]) and h["samples_per_s"] > 0 for h in history)
    assert 0 < last["lr"] < 0.5 * max(h["lr"] for h in history)  # cosine decay toward lr/100
    assert (out / "curves.png").stat().st_size > 10_000
    assert summary["epoch"] == 8 and summary["val_seg_accuracy"] == last["val_seg_accuracy"]
    # progress arrives through the callback: the data, every 10th step and each epoch's end, with the epoch's line
    kinds = [metrics["event"] for _, metrics in summary["events"]]
    assert kinds[0] == "data" and kinds.count("epoch") == 8
    steps = [step for step, metrics in summary["events"] if metrics["event"] == "step"]
    assert all(s % 10 == 0 or s % 8 == 0 for s in steps) and 10 in steps and 64 in steps
    epochs = [metrics for _, metrics in summary["events"] if metrics["event"] == "epoch"]
    assert [{k: v for k, v in e.items() if k != "event"} for e in epochs] == history


@pytest.mark.slow
def test_stopped_and_killed_runs_resume_to_identical_parameters(trained, tmp_path):
    """One run stopped three ways, each resumed from where it left off, ends bit-identical to the uninterrupted run:
    a time-boxed call (the GPU machine's 10-minute commands) saves where it stops and the next call continues; a
    run killed mid-epoch (nothing saved at the kill) resumes from its last periodic checkpoint. (One chained run
    instead of one uninterrupted-length run per way of stopping: each costs a full training of the tiny net.)"""
    config, out, _ = trained
    timed = fit(config, tmp_path, net_config=tiny_net(), time_budget_s=0.0)
    assert timed.stopped == "time" and int(timed.state.step) == 1
    killed = fit(config, tmp_path, net_config=tiny_net(), stop_after_steps=23)  # killed mid-epoch
    assert killed.resumed_from == 1  # the time-boxed call's checkpoint
    assert killed.stopped == "steps" and int(killed.state.step) == 23 and len(killed.history) == 2
    resumed = fit(config, tmp_path, net_config=tiny_net())
    assert resumed.resumed_from == 20 and not resumed.interrupted  # last checkpoint before the kill
    _, reference = load_checkpoint(out)
    _, variables = load_checkpoint(tmp_path)
    for a, b in zip(jax.tree.leaves(reference), jax.tree.leaves(variables), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    assert [h["epoch"] for h in resumed.history] == list(range(1, 9))
    lines = (tmp_path / "metrics.jsonl").read_text().splitlines()
    assert [json.loads(line)["epoch"] for line in lines] == list(range(1, 9))


@pytest.mark.slow
def test_checkpoints_refuse_another_config_and_export_for_inference(trained, tmp_path):
    config, out, summary = trained
    wider = dataclasses.replace(tiny_net(), head_width=48)
    with pytest.raises(ConfigMismatchError, match=r"net\.head_width: 32 in the checkpoint, 48 here"):
        fit(config, out, net_config=wider)
    with pytest.raises(ConfigMismatchError, match=r"train\.batch_size"):
        fit(dataclasses.replace(config, batch_size=8), out, net_config=tiny_net())
    with pytest.raises(ConfigMismatchError, match=r"net\.sa_levels"):
        load_checkpoint(out, expected=dataclasses.replace(tiny_net(), sa_levels=tiny_net().sa_levels[:1],
                                                          fp_mlps=((32,),)))
    net_config, from_training = load_checkpoint(out / "checkpoints", expected=tiny_net())
    assert net_config == tiny_net() and set(from_training) == {"params", "batch_stats"}
    exported = Path(summary["inference"])
    net_config, variables = load_checkpoint(exported)
    assert net_config == tiny_net()
    for a, b in zip(jax.tree.leaves(from_training), jax.tree.leaves(variables), strict=True):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    record = read_record(exported)
    assert record["epochs"] == 8 and record["data"]["train"]["seed"] == tiny_data_config().seed and record["finished"]
    assert from_dict(TrainConfig, record["configs"]["train"]) == config  # the record's configs load back
    assert record["final"]["val_mean_iou"] == summary["val_mean_iou"] and record["device"] and record["commit"]
    assert sum(f.stat().st_size for f in exported.rglob("*") if f.is_file()) < 2_000_000
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        load_checkpoint(tmp_path / "nothing")
    # inference with the exported variables reproduces the validation accuracy of the last epoch
    data = load_dataset(config.data.validation_dir)
    batch, _, _ = normalize_batch(Sample.from_arrays(data.arrays))
    output = apply_model(net_config, variables, batch.points)  # jitted: one program, not one per op
    accuracy = float(jnp.mean(jnp.argmax(output.seg_logits, -1) == batch.labels.cls))
    assert accuracy == pytest.approx(summary["val_seg_accuracy"], abs=1e-6)


def test_missing_data_is_reported_with_the_command_to_make_it(tmp_path):
    config = tiny_train_config({"train": str(tmp_path / "train"), "validation": str(tmp_path / "validation")})
    with pytest.raises(FileNotFoundError, match="gamma-jax data generate --config cpu --split train"):
        train(config, tmp_path / "run", net_config=tiny_net())


SHARDED = r"""
import json, sys
import jax
from tests.helpers.tiny import two_train_steps
from gamma_jax.training.step import Parallel
result = {"devices": len(jax.devices()), "two": two_train_steps(json.loads(sys.argv[1]))}
try:
    Parallel.over().check_batch_size(3)
except ValueError as error:
    result["error"] = str(error)
print("RESULT" + json.dumps(result))
"""


@pytest.mark.slow
def test_data_parallel_over_two_devices_matches_one(tiny_data):
    """The same two train steps on one device (here: the programs `trained` compiled) and split over two host
    devices (a subprocess: the device count is fixed when JAX starts) give the same losses and parameters."""
    env = {**os.environ, "JAX_PLATFORMS": "cpu", "XLA_FLAGS": "--xla_force_host_platform_device_count=2",
           "JAX_COMPILATION_CACHE_DIR": jax.config.jax_compilation_cache_dir,  # reruns reuse its compiles
           "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": str(jax.config.jax_persistent_cache_min_compile_time_secs)}
    run = subprocess.run([sys.executable, "-c", SHARDED, json.dumps(tiny_data)], cwd=REPO, env=env,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads(run.stdout.split("RESULT")[-1])
    assert result["devices"] == 2
    one, two = two_train_steps(tiny_data, jax.devices()[:1]), result["two"]
    assert one["batch_devices"] == 1 and one["shard_rows"] == [4]
    assert "separation_loss" not in one["metrics"]  # the authors' loss unless asked
    assert two["batch_devices"] == 2 and two["shard_rows"] == [2]  # each device holds half the batch
    assert two["param_devices"] == 2  # the state is replicated
    assert all(np.isfinite(two["losses"]))
    np.testing.assert_allclose(two["losses"], one["losses"], rtol=1e-4)
    assert two["params"] == pytest.approx(one["params"], rel=1e-5)
    assert "batch size 3 does not divide over 2 devices" in result["error"]


def test_the_separation_term_trains_when_asked(tiny_data):
    """separation_weight > 0 adds the centroid-vote separation term to the training step (a metric of its own,
    finite losses); the default step has no such term."""
    result = two_train_steps(tiny_data, jax.devices()[:1], separation_weight=0.5)
    assert "separation_loss" in result["metrics"] and all(np.isfinite(result["losses"]))
    assert np.isfinite(result["params"])


def test_presets_round_trip_through_json_and_schedule_warms_up_then_decays():
    cpu, paper = get_train_config("cpu"), get_train_config("paper")
    assert default_recipe() == ("cpu",)  # JAX_PLATFORMS=cpu in the tests
    assert (paper.batch_size, paper.seg_only_epochs, paper.warmup_epochs, paper.learning_rate) == (16, 5, 10.0, 1e-3)
    assert cpu.augment.enabled and not cpu.sensor.enabled and cpu.seg_only_epochs < cpu.epochs
    for config in map(get_train_config, names("train")):
        assert from_dict(TrainConfig, json.loads(json.dumps(to_dict(config)))) == config
    with pytest.raises(ValueError, match="unknown train config"):
        get_train_config("tpu")
    schedule = learning_rate_schedule(paper, steps_per_epoch=100)
    assert float(schedule(0)) == pytest.approx(1e-5, rel=1e-4)
    assert float(schedule(1000)) == pytest.approx(1e-3, rel=1e-4)  # end of the 10 warm-up epochs
    assert float(schedule(10_000)) == pytest.approx(1e-5, rel=1e-3)  # cosine down to lr / 100
