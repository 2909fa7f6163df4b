"""Cloud (metres, camera frame) -> network outputs in metres -> ArticulationEstimate, with trained weights.

`load_predictor()` reads the shipped checkpoint (or any exported / training-run checkpoint); a `Predictor` runs many
clouds through the network in one jitted call: the authors' normalisation on the device, the forward pass, and the
length outputs (offset, projection) scaled back to metres. Clustering and voting then run per cloud on the host
(`InferConfig.clusterer="sklearn"`), or, with "jax", in the same jitted call as the network (`Predictor.estimate`):
cloud in, fixed-shape part arrays out, one transfer each way.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.data.frames import input_rotation, rotate_vectors
from gamma_jax.data.normalize import denormalize_lengths, normalize_cloud
from gamma_jax.infer.cluster import InferConfig
from gamma_jax.infer.device import to_estimate, to_estimates
from gamma_jax.infer.estimate import estimate_articulation, estimate_batch
from gamma_jax.infer.types import ArticulationEstimate
from gamma_jax.model.config import NetConfig
from gamma_jax.model.network import NetOutput, check_cloud, forward

from gamma_jax.assets import SHIPPED_CHECKPOINTS  # package data: found in a wheel install too
RAW_LIMIT_M = 1e3  # clouds come in metres (normalised on the device); a kilometre-wide one is a units bug


@dataclasses.dataclass(frozen=True, eq=False)
class Predictor:
    """Trained network variables and their config; call it on clouds (B, N, 3) or (N, 3) in metres."""

    net_config: NetConfig
    variables: dict
    source: str
    permutations: int = 1  # test-time ensemble over orderings of the cloud (see permutation_ensemble)

    def __post_init__(self):
        if isinstance(self.permutations, bool) or not isinstance(self.permutations, int) or self.permutations < 1:
            raise ValueError(f"Predictor.permutations must be an int >= 1, got {self.permutations!r}")

    def _prepare(self, points, up):
        """(batch (B, N, 3) float32, rotations (B, 3, 3), whether `points` was one cloud), checked."""
        checked = check_cloud(points, self.net_config, max_abs=RAW_LIMIT_M)  # shape, dtype, NaN/inf, too few points
        single = checked.ndim == 2
        batch = checked[None] if single else checked
        if up is not None and self.net_config.input_frame == "level":
            up = np.asarray(up, np.float64)
            if up.shape not in ((3,), (batch.shape[0], 3)):
                raise ValueError(f"up must have shape (3,) or ({batch.shape[0]}, 3), got {up.shape}")
        return batch, input_rotation(self.net_config.input_frame, up, batch.shape[:1]), single

    def estimate(self, points, infer_config: InferConfig, up=None):
        """Network + clustering + voting in one jitted device call (any `infer_config.clusterer`): clouds (B, N, 3)
        or (N, 3) in metres -> a DeviceEstimate (gamma_jax.infer.device) batched like `points`, left on the device
        (convert with `device.to_estimate(s)`, or score it there)."""
        from gamma_jax.infer.device import device_tables

        batch, rotation, single = self._prepare(points, up)
        result = _network_estimator(self.net_config, infer_config, self.permutations)(
            self.variables, jnp.asarray(batch), jnp.asarray(rotation), device_tables(batch.shape[1], infer_config))
        return jax.tree.map(lambda value: value[0], result) if single else result

    def __call__(self, points, up=None) -> NetOutput:
        """The network's outputs as numpy, lengths in metres, vectors in the camera frame, batched like `points`
        (`evaluate_modeling`'s predict_fn is the Predictor itself). `up`: the world's up direction in the camera frame, (3,) or (B, 3); needed by networks that take
        gravity-levelled clouds (`net_config.input_frame == "level"`), ignored by camera-frame ones."""
        batch, rotation, single = self._prepare(points, up)
        outputs = jax.device_get(_network(self.net_config, self.permutations)(self.variables, jnp.asarray(batch),
                                                                             jnp.asarray(rotation)))
        return jax.tree.map(lambda value: value[0], outputs) if single else outputs


def permutation_ensemble(net_config: NetConfig, variables, normalised, out: NetOutput, permutations: int) -> NetOutput:
    """`out` with its segmentation logits and axis directions averaged over the network run on `permutations`
    orderings of each cloud (the first is `out`'s own; the others fixed pseudo-random, so results are
    deterministic). The network's sampling (FPS from the first point, ball queries) depends on the order, so each
    ordering is a slightly different look at the same cloud. Directions are averaged as they come: their sign is
    learnt (opening direction), so the mean is also a vote on it. Offsets and projections stay the first run's.
    On 48 validation views (experiments/results/test_time_permutations/, gamma_gpu): K = 1 / 4 / 8 gave AP75 70.8 /
    70.8 / 71.3, origin 3.34 / 3.01 / 2.92, axis 1.29 / 1.71 / 1.51 deg (the axis mean moves with one or two
    outlier parts, so it is noise here); averaging offsets and projections too raised AP75 (72.1 at K = 4) but
    cost origin accuracy (3.75). Small gains for K network runs: opt-in (`Predictor.permutations`, default 1)."""
    batch, n = normalised.shape[:2]
    others = permutations - 1
    orders = jnp.stack([jax.random.permutation(jax.random.fold_in(jax.random.key(0), k), n)
                        for k in range(1, permutations)])  # (K-1, N)
    inverse = jnp.argsort(orders, axis=-1)
    extra = forward(net_config, variables, normalised[:, orders].reshape(batch * others, n, 3), train=False)

    def back_summed(values):  # (B (K-1), N, C) in each ordering -> (B, N, C) summed, in the cloud's own order
        values = values.reshape(batch, others, n, -1)
        return jnp.take_along_axis(values, inverse[None, :, :, None], axis=2).sum(1)

    return out.replace(seg_logits=(out.seg_logits + back_summed(extra.seg_logits)) / permutations,
                       direction=(out.direction + back_summed(extra.direction)) / permutations)


def _run_network(net_config: NetConfig, permutations: int = 1):
    def run(variables, points, rotation):
        # rotation: input-from-camera (B, 3, 3); the vector outputs turn back with its transpose
        normalised, _, scale = normalize_cloud(rotate_vectors(points, rotation))
        out = forward(net_config, variables, normalised, train=False)
        if permutations > 1:
            out = permutation_ensemble(net_config, variables, normalised, out, permutations)
        back = rotation.swapaxes(-1, -2)
        return out.replace(offset=rotate_vectors(denormalize_lengths(out.offset, scale), back),
                           projection=rotate_vectors(denormalize_lengths(out.projection, scale), back),
                           direction=rotate_vectors(out.direction, back))
    return run


@functools.lru_cache(maxsize=4)
def _network(net_config: NetConfig, permutations: int = 1):
    return jax.jit(_run_network(net_config, permutations))


@functools.lru_cache(maxsize=8)
def _network_estimator(net_config: NetConfig, infer_config: InferConfig, permutations: int = 1):
    """jit(network, then `device.estimate_on_device` vmapped over the batch)."""
    from gamma_jax.infer.device import estimate_on_device

    run = _run_network(net_config, permutations)

    def fused(variables, points, rotation, tables):
        outputs = run(variables, points, rotation).replace(global_feature=None)
        return jax.vmap(lambda p, o: estimate_on_device(p, o, tables, infer_config))(points, outputs)
    return jax.jit(fused)


def load_predictor(checkpoint: str | os.PathLike | None = None, *, fps: str | None = None,
                   permutations: int = 1) -> Predictor:
    """A Predictor from `checkpoint` (default: the shipped weights, see `default_checkpoint`); `fps` picks the
    sampling mode ("exact", "fused" (same indices, one GPU kernel), "strided") without changing the weights;
    `permutations` > 1 averages the network over that many orderings of each cloud (`permutation_ensemble`)."""
    from gamma_jax.training.checkpoint import load_checkpoint

    path = Path(checkpoint) if checkpoint is not None else default_checkpoint()
    if not path.exists():
        hint = " (the shipped weights: gamma_jax/assets/checkpoints)" if checkpoint is None else ""
        raise FileNotFoundError(f"{path}: no checkpoint{hint}")
    net_config, variables = load_checkpoint(path)
    if fps is not None:
        net_config = dataclasses.replace(net_config, fps=fps)
    return Predictor(net_config=net_config, variables=variables, source=record_path(path), permutations=permutations)


def record_path(path: str | os.PathLike) -> str:
    """How a record names a checkpoint: relative to this package's folder's parent when inside it (the shipped
    weights: `gamma_jax/assets/checkpoints/NAME`, the same from a checkout or an install), else relative to the
    working directory when below it, else as given."""
    path = Path(path).resolve()
    for base in (Path(__file__).resolve().parents[2], Path.cwd().resolve()):
        if path.is_relative_to(base):
            return str(path.relative_to(base))
    return str(path)


def default_checkpoint() -> Path:
    """The shipped weights: the gpu-preset network when it has been trained and committed, else the cpu one."""
    for path in SHIPPED_CHECKPOINTS:
        if path.exists():
            return path
    return SHIPPED_CHECKPOINTS[0]


def predict(points, predictor: Predictor, infer_config: InferConfig = InferConfig(), *,
            up=None) -> ArticulationEstimate:
    """One cloud (N, 3) in metres (camera frame) -> its ArticulationEstimate (parts, joint types, axes, origins,
    confidences), in the camera frame. `up`: the world's up in the camera frame, for level-frame networks.
    With `infer_config.clusterer == "jax"` the network and the clustering run as one device call."""
    if infer_config.clusterer == "jax":
        return to_estimate(predictor.estimate(points, infer_config, up=up), infer_config)
    return estimate_articulation(np.asarray(points, np.float32), predictor(points, up=up), config=infer_config)


def predict_batch(points, predictor: Predictor, infer_config: InferConfig = InferConfig(), *,
                  up=None) -> list[ArticulationEstimate]:
    """`predict` for a batch of clouds (B, N, 3): one network call, then clustering per cloud on the host
    ("sklearn") or fused with the network in one vmapped device call ("jax")."""
    if infer_config.clusterer == "jax":
        return to_estimates(predictor.estimate(points, infer_config, up=up), infer_config)
    return estimate_batch(np.asarray(points, np.float32), predictor(points, up=up), config=infer_config)
