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
