"""Sensor realism and training augmentation on batches of labelled clouds: pure, jit-able, explicit PRNG keys.

Two switches, both frozen dataclass configs:
- `SensorConfig`: what a real depth camera does to a cloud, in the camera frame (metres, OpenCV: z = depth). Depth
  noise moves each point along its own camera ray with std `a + b z^2` (structured-light / ToF sensors grow
  quadratically with depth); dropout removes a fraction of the points (holes, dark or specular surfaces). Off for
  training by default, on for robustness sweeps (`SensorConfig.realistic()`).
- `AugmentConfig`: the paper's training augmentation, in the normalised frame: Gaussian noise (std 0.03) on a random
  5-30% of the points, and a 10% random drop.

A batch is a `gamma_jax.data.sample.Sample` with a leading batch axis: `points` (B, N, 3) and their `labels`; its
per-cloud `weight` passes through. Shapes never change: dropped points are refilled by duplicating random kept
points, labels and all, so a batch stays rectangular and every point keeps its own labels.

Moving a point by `delta` keeps its class and instance; its targets follow so that the quantities the network is
taught stay put: `p + o` (the part centroid) and `p + v` (the foot on the joint axis, for prismatic parts the axis
through the visible centroid, as in `gamma_jax.sim.labels`). Hence `o' = o - delta` and `v' = v - delta_perp`, where
`delta_perp` is the part of `delta` orthogonal to the axis direction. Static points keep zero targets.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp

from gamma_jax.data.sample import Sample

MIN_DEPTH = 1e-6


@dataclasses.dataclass(frozen=True)
class SensorConfig:
    """Depth-sensor effects in the camera frame: noise std `depth_noise_base + depth_noise_quadratic * z^2` metres
    along each point's ray, and `dropout` (fraction of points) dropped and refilled."""

    depth_noise_base: float = 0.0
    depth_noise_quadratic: float = 0.0
    dropout: float = 0.0

    @classmethod
    def off(cls) -> "SensorConfig":
        return cls()

    @classmethod
    def realistic(cls) -> "SensorConfig":
        """A consumer RGB-D camera (Kinect-style axial noise model, Nguyen et al. 2012): ~3 mm at 1 m, ~2 cm at 3 m;
        5% of the points lost."""
        return cls(depth_noise_base=0.0012, depth_noise_quadratic=0.0019, dropout=0.05)

    @property
    def enabled(self) -> bool:
        return self.depth_noise_base > 0 or self.depth_noise_quadratic > 0 or self.dropout > 0


@dataclasses.dataclass(frozen=True)
class AugmentConfig:
    """The paper's training augmentation in the normalised frame: isotropic Gaussian noise of std `noise_std` on a
    random fraction (uniform in `noise_fraction`) of each cloud's points, then `drop_fraction` of them dropped."""

    noise_std: float = 0.0
    noise_fraction: tuple[float, float] = (0.0, 0.0)
    drop_fraction: float = 0.0

    @classmethod
    def off(cls) -> "AugmentConfig":
        return cls()

    @classmethod
    def paper(cls) -> "AugmentConfig":
        return cls(noise_std=0.03, noise_fraction=(0.05, 0.3), drop_fraction=0.1)

    @property
    def enabled(self) -> bool:
        return (self.noise_std > 0 and self.noise_fraction[1] > 0) or self.drop_fraction > 0


def displace_points(batch: Sample, delta: jax.Array) -> Sample:
    """Move the points by `delta` (B, N, 3) and recompute offset / projection so `p + o` and `p + v` stay fixed."""
    labels = batch.labels
    moving = (labels.instance > 0)[..., None]
    along = jnp.sum(delta * labels.direction, axis=-1, keepdims=True) * labels.direction
    return batch.replace(points=batch.points + delta, labels=labels.replace(
        offset=jnp.where(moving, labels.offset - delta, labels.offset),
        projection=jnp.where(moving, labels.projection - (delta - along), labels.projection)))


def dropout_index(key: jax.Array, num_points: int, fraction: float) -> jax.Array:
    """(N,) source index per output point: round(fraction * N) random points are replaced by random kept ones;
    kept points stay in place."""
    num_drop = int(round(fraction * num_points))
    num_drop = min(num_drop, num_points - 1)
    if num_drop <= 0:
        return jnp.arange(num_points)
    k_perm, k_fill = jax.random.split(key)
    order = jax.random.permutation(k_perm, num_points)
    kept, dropped = order[: num_points - num_drop], order[num_points - num_drop:]
    refill = kept[jax.random.randint(k_fill, (num_drop,), 0, num_points - num_drop)]
    return jnp.arange(num_points).at[dropped].set(refill)


def resample_points(batch: Sample, index: jax.Array) -> Sample:
    """Gather the points and every label of the batch with `index` (B, N): points and their labels move together."""
    def gather(values):
        return jnp.take_along_axis(values, index.reshape(index.shape + (1,) * (values.ndim - 2)), axis=1)

    return batch.replace(points=gather(batch.points), labels=jax.tree.map(gather, batch.labels))


def random_dropout(batch: Sample, key: jax.Array, fraction: float) -> Sample:
    """Drop `fraction` of each cloud's points and refill them with duplicates of random kept points."""
    batch_size, num_points = batch.points.shape[:2]
    if int(round(fraction * num_points)) <= 0:
        return batch
    keys = jax.random.split(key, batch_size)
    index = jax.vmap(lambda k: dropout_index(k, num_points, fraction))(keys)
    return resample_points(batch, index)


def depth_noise(batch: Sample, key: jax.Array, base: float, quadratic: float) -> Sample:
    """Move each point along its camera ray so that its depth z changes by N(0, (base + quadratic z^2)^2)."""
    points = batch.points
    depth = jnp.maximum(points[..., 2:3], MIN_DEPTH)
    sigma = base + quadratic * depth**2
    depth_change = sigma * jax.random.normal(key, depth.shape, points.dtype)
    return displace_points(batch, points * (depth_change / depth))


def partial_gaussian_noise(batch: Sample, key: jax.Array, std: float, fraction: tuple[float, float]) -> Sample:
    """Isotropic noise of `std` on a random subset of each cloud: every point is picked with a per-cloud probability
    drawn uniformly from `fraction`."""
    points = batch.points
    k_frac, k_pick, k_noise = jax.random.split(key, 3)
    share = jax.random.uniform(k_frac, points.shape[:1] + (1,), points.dtype, fraction[0], fraction[1])
    picked = jax.random.uniform(k_pick, points.shape[:2], points.dtype) < share
    noise = std * jax.random.normal(k_noise, points.shape, points.dtype)
    return displace_points(batch, jnp.where(picked[..., None], noise, 0.0))


def apply_sensor(batch: Sample, key: jax.Array, config: SensorConfig) -> Sample:
    """Sensor effects on camera-frame clouds (metres); the identity when `config` is off."""
    if not config.enabled:
        return batch
    k_noise, k_drop = jax.random.split(key)
    if config.depth_noise_base > 0 or config.depth_noise_quadratic > 0:
        batch = depth_noise(batch, k_noise, config.depth_noise_base, config.depth_noise_quadratic)
    return random_dropout(batch, k_drop, config.dropout)


def augment(batch: Sample, key: jax.Array, config: AugmentConfig) -> Sample:
    """The paper's training augmentation on normalised clouds; the identity when `config` is off."""
    if not config.enabled:
        return batch
    k_noise, k_drop = jax.random.split(key)
    if config.noise_std > 0 and config.noise_fraction[1] > 0:
        batch = partial_gaussian_noise(batch, k_noise, config.noise_std, config.noise_fraction)
    return random_dropout(batch, k_drop, config.drop_fraction)
