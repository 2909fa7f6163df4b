"""The tiny data / network / training configs the training tests (and their subprocesses) share: 512-point clouds,
two SA levels, a few epochs; everything compiles and runs in seconds on the CPU."""

from __future__ import annotations

import dataclasses

from gamma_jax.data.config import cpu_config as cpu_data_config
from gamma_jax.model.config import NetConfig, SALevel
from gamma_jax.sim.camera import Intrinsics
from gamma_jax.training.config import DataSource
from gamma_jax.training.config import cpu_config as cpu_train_config


def tiny_data_config():
    """One object a category, 4 states x 2 views, 64x64 rays -> 512 points: 32 clouds a split."""
    cfg = cpu_data_config()
    render = dataclasses.replace(cfg.render, intrinsics=Intrinsics(64, 64), num_points=512)
    return dataclasses.replace(cfg, render=render, states=4, views=2,
                               objects_per_category={"train": 1, "validation": 1, "unseen-instances": 1,
                                                     "unseen-categories": 1})


def tiny_net():
    """Two SA levels on 512 points: compiles in seconds on the CPU."""
    return NetConfig(name="test", num_points=512, head_width=32, dropout=0.1,
                     sa_levels=(SALevel(64, (0.1, 0.2), (8, 16), ((16, 16), (16, 16))),
                                SALevel(16, (0.2, 0.4), (8, 16), ((32, 32), (32, 32)))),
                     fp_mlps=((32,), (32, 32)))


def tiny_train_config(data_dirs, **changes):
    data = DataSource(preset="cpu", train_dir=data_dirs["train"], validation_dir=data_dirs["validation"],
                      generate_missing=False)
    base = dataclasses.replace(cpu_train_config(), name="test", data=data, batch_size=4, epochs=8,
                               seg_only_epochs=1, warmup_epochs=1.0, learning_rate=3e-3, checkpoint_every=5,
                               seed=7)
    return dataclasses.replace(base, **changes)


def two_train_steps(data_dirs, devices=None, **changes) -> dict:
    """Two train steps of the tiny config (with `changes` to it) from a fresh state, data-parallel over `devices`
    (default: all): the losses, the names of the metrics, where the batch and the state live, and the parameters'
    absolute sum. The sharded-training test runs it on one device in the test process and on two in a
    subprocess."""
    import jax
    import jax.numpy as jnp
    import numpy as np

    from gamma_jax.data.loader import epoch_batches, load_dataset
    from gamma_jax.model.network import ArticulationNet
    from gamma_jax.training.step import Parallel, create_state, make_optimizer, make_train_step

    config = tiny_train_config(data_dirs, **changes)
    data = load_dataset(data_dirs["train"])
    model, tx = ArticulationNet(tiny_net()), make_optimizer(config, 8)
    batches = list(epoch_batches(data, 4, config.seed, 0))[:2]
    parallel = Parallel.over(devices)
    state = create_state(model, tx, jax.random.key(0), data.num_points, parallel)
    step = make_train_step(model, tx, config, parallel)
    losses = []
    for batch in batches:
        placed = parallel.put_batch(batch)
        state, metrics = step(state, placed, jax.device_put(jax.random.key(1), parallel.replicated),
                              jax.device_put(np.asarray(False), parallel.replicated))
        losses.append(float(metrics["loss"]))
    return {"losses": losses, "metrics": sorted(metrics), "batch_devices": len(placed.points.sharding.device_set),
            "shard_rows": sorted({s.data.shape[0] for s in placed.points.addressable_shards}),
            "param_devices": len(jax.tree.leaves(state.params)[0].sharding.device_set),
            "params": float(sum(jnp.sum(jnp.abs(p)) for p in jax.tree.leaves(state.params)))}
