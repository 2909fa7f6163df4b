"""The train state, the optimiser, and the jitted train / eval steps, data-parallel over a device mesh.

Every random draw of a step (sensor effects, augmentation, dropout) comes from `fold_in(base_key, step)`, so a
step's result depends only on the state and the batch, never on where a run was interrupted. Batches are sharded
along their leading axis over the mesh axis "data"; the state is replicated. With one device this is plain jit.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax import struct
from jax.sharding import Mesh, NamedSharding, PartitionSpec as P

from gamma_jax.data.augment import apply_sensor, augment
from gamma_jax.data.loader import normalize_batch
from gamma_jax.data.sample import Sample
from gamma_jax.model.losses import articulation_loss
from gamma_jax.model.network import ArticulationNet
from gamma_jax.training.config import TrainConfig
from gamma_jax.types import NUM_CLASSES


@struct.dataclass
class TrainState:
    step: jax.Array  # int32 scalar: optimiser steps taken
    params: Any
    batch_stats: Any
    opt_state: Any


@dataclasses.dataclass(frozen=True)
class Parallel:
    """A 1-D mesh over the local devices: batches split along "data", everything else replicated."""

    mesh: Mesh

    @classmethod
    def over(cls, devices=None) -> "Parallel":
        devices = jax.devices() if devices is None else devices
        return cls(Mesh(np.asarray(devices), ("data",)))

    @property
    def num_devices(self) -> int:
        return self.mesh.devices.size

    @property
    def batch(self) -> NamedSharding:
        return NamedSharding(self.mesh, P("data"))

    @property
    def replicated(self) -> NamedSharding:
        return NamedSharding(self.mesh, P())

    def check_batch_size(self, batch_size: int) -> None:
        if batch_size % self.num_devices:
            raise ValueError(f"batch size {batch_size} does not divide over {self.num_devices} devices; "
                             f"use a multiple of {self.num_devices}")

    def put_batch(self, batch: Sample) -> Sample:
        return jax.device_put(batch, self.batch)


def learning_rate_schedule(config: TrainConfig, steps_per_epoch: int) -> optax.Schedule:
    """Linear warm-up from lr/100 to lr over `warmup_epochs`, then cosine to lr * final_lr_fraction at the end."""
    total = config.epochs * steps_per_epoch
    warmup = min(int(round(config.warmup_epochs * steps_per_epoch)), max(total - 1, 0))
    return optax.warmup_cosine_decay_schedule(
        init_value=config.learning_rate / 100, peak_value=config.learning_rate, warmup_steps=warmup,
        decay_steps=max(total, warmup + 1), end_value=config.learning_rate * config.final_lr_fraction)


def make_optimizer(config: TrainConfig, steps_per_epoch: int) -> optax.GradientTransformation:
    return optax.adam(learning_rate_schedule(config, steps_per_epoch))


def init_state(model: ArticulationNet, tx: optax.GradientTransformation, key: jax.Array,
               num_points: int) -> TrainState:
    """Fresh parameters, BatchNorm statistics and optimiser state (pure: jit- and eval_shape-able)."""
    k_cloud, k_params = jax.random.split(key)
    cloud = jax.random.uniform(k_cloud, (2, num_points, 3), jnp.float32, -0.5, 0.5)
    variables = model.init({"params": k_params}, cloud, train=False)
    params = variables["params"]
    return TrainState(step=jnp.zeros((), jnp.int32), params=params, batch_stats=variables.get("batch_stats", {}),
                      opt_state=tx.init(params))


def create_state(model, tx, key, num_points, parallel: Parallel) -> TrainState:
    """`init_state` compiled straight into replicated device arrays."""
    return jax.jit(init_state, static_argnums=(0, 1, 3), out_shardings=parallel.replicated)(
        model, tx, key, num_points)


def abstract_state(model, tx, num_points, parallel: Parallel) -> TrainState:
    """Shapes, dtypes and (replicated) shardings of the state, for restoring checkpoints without initialising."""
    shapes = jax.eval_shape(lambda k: init_state(model, tx, k, num_points), jax.random.key(0))
    return jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype, sharding=parallel.replicated), shapes)


def prepare_batch(batch: Sample, key: jax.Array, config: TrainConfig, train: bool) -> Sample:
    """Camera-frame batch -> sensor effects (if on) -> authors' normalisation -> training augmentation (if train)."""
    k_sensor, k_augment = jax.random.split(key)
    batch = apply_sensor(batch, k_sensor, config.sensor)
    batch, _, _ = normalize_batch(batch)
    return augment(batch, k_augment, config.augment) if train else batch


def confusion_matrix(logits: jax.Array, labels: jax.Array, weight: jax.Array) -> jax.Array:
    """(NUM_CLASSES, NUM_CLASSES) weighted counts [true class, predicted class] over all points."""
    predicted = jnp.argmax(logits, axis=-1)
    flat = labels * NUM_CLASSES + predicted
    weights = jnp.broadcast_to(weight[:, None], labels.shape)
    return jax.ops.segment_sum(weights.ravel(), flat.ravel(), num_segments=NUM_CLASSES**2).reshape(
        NUM_CLASSES, NUM_CLASSES)


def make_train_step(model: ArticulationNet, tx: optax.GradientTransformation, config: TrainConfig,
                    parallel: Parallel) -> Callable:
    """jitted `(state, batch, base_key, seg_only) -> (state, metrics)`; `seg_only` is a traced bool, so the
    segmentation-only epochs and the full loss share one compiled program."""

    def step(state: TrainState, batch: Sample, base_key: jax.Array, seg_only: jax.Array):
        key = jax.random.fold_in(base_key, state.step)
        k_data, k_dropout = jax.random.split(key)
        batch = prepare_batch(batch, k_data, config, train=True)

        def loss_fn(params):
            output, updates = model.apply({"params": params, "batch_stats": state.batch_stats}, batch.points,
                                          train=True, rngs={"dropout": k_dropout}, mutable=["batch_stats"])
            full_loss, parts = articulation_loss(output, batch.labels, seg_only=False, points=batch.points,
                                                 **config.loss_weights())
            return jnp.where(seg_only, parts["seg_loss"], full_loss), (parts, updates)

        (loss, (parts, updates)), grads = jax.value_and_grad(loss_fn, has_aux=True)(state.params)
        deltas, opt_state = tx.update(grads, state.opt_state, state.params)
        new_state = state.replace(step=state.step + 1, params=optax.apply_updates(state.params, deltas),
                                  batch_stats=updates["batch_stats"], opt_state=opt_state)
        metrics = {"loss": loss, "seg_accuracy": parts["accuracy"],
                   **{k: v for k, v in parts.items() if k.endswith("_loss")}}
        return new_state, metrics

    replicated = parallel.replicated
    return jax.jit(step, in_shardings=(replicated, parallel.batch, replicated, replicated),
                   out_shardings=(replicated, replicated), donate_argnums=0)


def make_eval_step(model: ArticulationNet, config: TrainConfig, parallel: Parallel) -> Callable:
    """jitted `(state, batch) -> sums`: loss parts summed over the real samples (each cloud's loss on its own, so
    padding samples, `batch.weight == 0`, change nothing), their count, and the class confusion matrix. No
    augmentation; the sensor effects of `config.sensor` (off by default) apply, with a fixed key."""

    def step(state: TrainState, batch: Sample):
        batch = prepare_batch(batch, jax.random.key(0), config, train=False)
        output = model.apply({"params": state.params, "batch_stats": state.batch_stats}, batch.points,
                             train=False)
        weight = batch.weight

        def one_cloud(out, targets, points):
            add_batch = lambda x: x[None]  # noqa: E731
            return articulation_loss(jax.tree.map(add_batch, out), jax.tree.map(add_batch, targets),
                                     seg_only=False, points=points[None], **config.loss_weights())[1]

        parts = jax.vmap(one_cloud)(output, batch.labels, batch.points)
        sums = {k: jnp.sum(v * weight) for k, v in parts.items() if k == "loss" or k.endswith("_loss")}
        sums["count"] = jnp.sum(weight)
        sums["confusion"] = confusion_matrix(output.seg_logits, batch.labels.cls, weight)
        return sums

    return jax.jit(step, in_shardings=(parallel.replicated, parallel.batch), out_shardings=parallel.replicated)
