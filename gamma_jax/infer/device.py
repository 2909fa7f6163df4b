"""`estimate_articulation` on the accelerator (`InferConfig.clusterer="jax"`): one jitted, vmappable function from a
cloud and its network outputs to fixed-shape part arrays, then a thin host conversion into `ArticulationEstimate`.

Why: clustering and voting on the host were most of the cloud -> model latency, and evaluation sweeps had to bring
every batch back to the CPU. `device_estimate` / `device_estimate_batch` keep the whole step on the device, fused
with the network when called from `gamma_jax.infer.predict`; `DeviceEstimate` is a pytree of fixed shapes, so a
sweep can keep (and score) it there too.

It computes what `gamma_jax.infer.estimate.estimate_articulation` computes, step for step: the same finite mask,
argmax class and softmax, the authors' frame from the finite points, the 6-D feature (its p + v half dropped when
`projection_weight` is 0: zero columns change no distance), one DBSCAN per predicted moving class (or one over all
moving points) with the host's subset mode (`gamma_jax.infer.dbscan`), the type vote (ties: revolute), and the
estimators of `gamma_jax.infer.vote`. Clusters are numbered as the host numbers its parts (class, then sklearn's
cluster id), the first `InferConfig.max_clusters` kept (more are dropped with a warning at conversion; the count
found is `num_clusters`), and ordered by confidence with ties in that order, as the host's stable sort. Differences
are float32 rounding (the host is float64): axes and origins agree to ~1e-6, and a point whose distance lies
within rounding of eps could fall on the other side (tests/infer/test_device_estimate.py checks equality).
"""

from __future__ import annotations

import functools
import warnings

import jax
import jax.numpy as jnp
import numpy as np

from flax import struct

from gamma_jax.data.normalize import MIN_SCALE
from gamma_jax.infer import vote
from gamma_jax.infer.cluster import InferConfig
from gamma_jax.infer.dbscan import group_dbscan, scaled_min_samples_table, subset_table
from gamma_jax.infer.split import max_children, split_order_keys
from gamma_jax.infer.types import ArticulationEstimate, PartEstimate, empty_estimate
from gamma_jax.model.network import NetOutput
from gamma_jax.types import JointType


@struct.dataclass
class DeviceEstimate:
    """Fixed-shape estimate of a cloud ((B,) leading batch axis when batched); K = InferConfig.max_clusters.
    Parts k < num_parts are real, ordered by confidence; the rest are zeros with `valid` False."""

    point_class: jax.Array  # (N,) int32 argmax class
    part_label: jax.Array  # (N,) int32 part index of each point, -1 for none
    num_clusters: jax.Array  # () int32 clusters found (more than K: the rest were dropped)
    num_moving: jax.Array  # () int32 finite points predicted moving
    num_nonfinite: jax.Array  # () int32 points with non-finite inputs or outputs
    valid: jax.Array  # (K,) bool
    joint_type: jax.Array  # (K,) int32 (1 revolute, 2 prismatic)
    axis: jax.Array  # (K, 3)
    origin: jax.Array  # (K, 3)
    confidence: jax.Array  # (K,)
    type_vote: jax.Array  # (K,)
    num_points: jax.Array  # (K,) int32
    feature: jax.Array | None = None  # (K, F) mean point feature, when the outputs carry them


@struct.dataclass
class Tables:
    """Host-made lookup tables (device arrays, passed as arguments rather than compiled in): the subsets that the
    host path draws with numpy, the subset's min_samples and the near-axis counts, each by group / part size."""

    subsets: jax.Array
    scaled_min_samples: jax.Array
    near_axis_counts: jax.Array


@functools.lru_cache(maxsize=8)
def device_tables(num_points: int, config: InferConfig) -> Tables:
    """The `Tables` for clouds of `num_points` under `config` (made once per pair; in-memory only)."""
    max_points = config.max_cluster_points
    min_samples = config.min_samples(num_points)
    subsetting = bool(max_points) and num_points > max_points
    subsets = subset_table(num_points, max_points) if subsetting else np.zeros((1, 1), np.int32)
    scaled = scaled_min_samples_table(num_points, min_samples, max_points) if subsetting else np.zeros(1, np.int32)
    return Tables(jnp.asarray(subsets), jnp.asarray(scaled), jnp.asarray(vote.near_axis_counts(num_points, config)))


def _cloud_frame(points, finite):
    lo = jnp.min(jnp.where(finite[:, None], points, jnp.inf), axis=0)
    hi = jnp.max(jnp.where(finite[:, None], points, -jnp.inf), axis=0)
    ok = jnp.any(finite)
    centre = jnp.where(ok, 0.5 * (lo + hi), 0.0)
    scale = jnp.where(ok, jnp.maximum(jnp.max(hi - lo), MIN_SCALE), 1.0)
    return centre, scale


def _cluster_ids(keys, group, num_groups: int, k: int, span: int = 1):
    """Cluster (order) keys -> ids 0.. in the host's part order (group, then key), -1 for noise or beyond k; and the
    count. Keys lie below N (1 + span) (`group_dbscan`: split children above N)."""
    n = keys.shape[0]
    width = n * (span + 1)
    none = num_groups * width
    sort_key = jnp.where(keys >= 0, jnp.maximum(group, 0) * width + keys, none).astype(jnp.int32)
    ordered = jnp.sort(sort_key)
    first = jnp.concatenate([jnp.ones(1, bool), ordered[1:] != ordered[:-1]]) & (ordered < none)
    rank = jnp.cumsum(first) - 1
    position = jnp.clip(jnp.searchsorted(ordered, sort_key, side="left"), 0, n - 1)
    cid = jnp.where(keys >= 0, rank[position], -1).astype(jnp.int32)
    return jnp.where(cid < k, cid, -1), jnp.sum(first).astype(jnp.int32)


def _estimate(points, outputs: NetOutput, tables: Tables, config: InferConfig) -> DeviceEstimate:
    n, k = points.shape[0], config.max_clusters
    points = points.astype(jnp.float32)
    logits, offset, projection, direction = (getattr(outputs, name).astype(jnp.float32) for name in (
        "seg_logits", "offset", "projection", "direction"))
    finite = jnp.all(jnp.isfinite(jnp.concatenate([points, logits, offset, projection, direction], axis=1)), axis=1)
    clean = lambda x: jnp.where(finite[:, None], x, 0.0)
    finite_logits = jnp.isfinite(logits)
    point_class = jnp.argmax(jnp.where(finite_logits, logits, -jnp.inf), axis=1).astype(jnp.int32)
    point_class = jnp.where(jnp.any(finite_logits, axis=1), point_class, 0)
    probs = jax.nn.softmax(clean(logits), axis=1)
    if config.moving_threshold > 0:  # as the host: moving by the summed moving probability
        moves = finite & (probs[:, 1] + probs[:, 2] >= config.moving_threshold)
        point_class = jnp.where(moves, jnp.where(probs[:, 2] > probs[:, 1], 2, 1), 0).astype(jnp.int32)
    moving = finite & (point_class != 0)
    points, offset, projection, direction = (clean(x) for x in (points, offset, projection, direction))
    centre, scale = _cloud_frame(points, finite)
    centroid_feature = points + offset - centre
    feature = centroid_feature if config.projection_weight == 0 else jnp.concatenate(
        [config.projection_weight * (points + projection - centre), centroid_feature], axis=1)
    feature = jnp.where(finite[:, None], feature / scale, 0.0)
    num_groups = 2 if config.per_class else 1
    group = jnp.where(moving, point_class - 1 if config.per_class else 0, -1)
    split, span = None, 1
    if config.split_fraction > 0:
        split = functools.partial(split_order_keys, fraction=config.split_fraction,
                                  separation=config.split_separation, eps=config.split_eps_fraction * config.eps)
        span = max_children(config.split_fraction)
    keys = group_dbscan(feature, group, num_groups=num_groups, eps=config.eps, min_samples=config.min_samples(n),
                        max_points=config.max_cluster_points, subsets=tables.subsets,
                        scaled=tables.scaled_min_samples, split=split, split_span=span)
    cid, num_clusters = _cluster_ids(keys, group, num_groups, k, span)

    sizes = vote.segment_sizes(cid, k)
    votes = [vote.segment_sum((point_class == c).astype(jnp.int32), cid, k) for c in (1, 2)]
    joint_type = jnp.where(votes[1] > votes[0], 2, 1).astype(jnp.int32)
    denominator = jnp.maximum(sizes, 1).astype(jnp.float32)
    type_vote = jnp.where(joint_type == 1, votes[0], votes[1]) / denominator
    voted_prob = jnp.take_along_axis(probs, joint_type[jnp.clip(cid, 0, k - 1)][:, None], axis=1)[:, 0]
    size_term = jnp.minimum(1.0, sizes / (config.full_size_fraction * n))
    confidence = jnp.clip(vote.segment_sum(voted_prob, cid, k) / denominator * size_term, 0.0, 1.0)
    centroids = vote.segment_median(points + offset, cid, k)
    axes = vote.estimate_axes(direction, cid, k, config)
    origins = vote.estimate_origins(points + projection, projection, axes, centroids, cid, k, config,
                                    tables.near_axis_counts)
    part_features = None
    if outputs.point_features is not None:
        part_features = vote.segment_sum(outputs.point_features.astype(jnp.float32), cid, k) / denominator[:, None]

    valid = jnp.arange(k) < jnp.minimum(num_clusters, k)
    _, _, order = jax.lax.sort((jnp.where(valid, 0, 1), jnp.where(valid, -confidence, 0.0),
                                jnp.arange(k, dtype=jnp.int32)), num_keys=3)
    inverse = jnp.zeros(k, jnp.int32).at[order].set(jnp.arange(k, dtype=jnp.int32))
    take = lambda x: None if x is None else jnp.where(valid[order].reshape((k,) + (1,) * (x.ndim - 1)), x[order], 0)
    return DeviceEstimate(
        point_class=point_class, part_label=jnp.where(cid >= 0, inverse[jnp.maximum(cid, 0)], -1),
        num_clusters=num_clusters, num_moving=jnp.sum(moving).astype(jnp.int32),
        num_nonfinite=jnp.sum(~finite).astype(jnp.int32), valid=valid[order], joint_type=take(joint_type),
        axis=take(axes), origin=take(origins), confidence=take(confidence), type_vote=take(type_vote),
        num_points=take(sizes).astype(jnp.int32), feature=take(part_features))


def estimate_on_device(points, outputs: NetOutput, tables: Tables, config: InferConfig) -> DeviceEstimate:
    """One cloud (N, 3) and its NetOutput (N, ...) -> DeviceEstimate; traceable (call it inside your own jit/vmap,
    e.g. after the network). `tables` = `device_tables(N, config)`."""
    return _estimate(points, outputs, tables, config)


@functools.partial(jax.jit, static_argnames=("config",))
def device_estimate(points, outputs: NetOutput, tables: Tables, config: InferConfig) -> DeviceEstimate:
    """Jitted `estimate_on_device` of one cloud."""
    return _estimate(points, outputs, tables, config)


@functools.partial(jax.jit, static_argnames=("config",))
def device_estimate_batch(points, outputs: NetOutput, tables: Tables, config: InferConfig) -> DeviceEstimate:
    """Jitted, vmapped `estimate_on_device` over a batch of clouds (B, N, 3) of one size; the result stays on the
    device, batched."""
    return jax.vmap(lambda p, o: _estimate(p, o, tables, config))(points, outputs)


def to_estimate(result: DeviceEstimate, config: InferConfig) -> ArticulationEstimate:
    """The host `ArticulationEstimate` of one cloud's DeviceEstimate (fetched to numpy first), with the host
    path's messages for empty estimates. Warns when more than max_clusters clusters were found."""
    result = jax.device_get(result)
    n = len(result.point_class)
    point_class = np.asarray(result.point_class, np.int64)
    moving, nonfinite, found = int(result.num_moving), int(result.num_nonfinite), int(result.num_clusters)
    if moving == 0:
        return empty_estimate(point_class, f"no moving points: all {n} points were predicted static"
                              + ("" if nonfinite == 0 else f" or had non-finite outputs ({nonfinite})"))
    if found > config.max_clusters:
        warnings.warn(f"{found} clusters found, only the first {config.max_clusters} kept (InferConfig.max_clusters)",
                      RuntimeWarning, stacklevel=2)
    labels = np.asarray(result.part_label)
    parts = tuple(PartEstimate(
        joint_type=JointType(int(result.joint_type[j])), axis=np.asarray(result.axis[j], np.float64),
        origin=np.asarray(result.origin[j], np.float64), point_indices=np.flatnonzero(labels == j).astype(np.int64),
        confidence=float(result.confidence[j]), type_vote=float(result.type_vote[j]),
        feature=None if result.feature is None else np.asarray(result.feature[j], np.float64))
        for j in range(len(result.valid)) if result.valid[j])
    if not parts:
        return empty_estimate(point_class, f"no cluster: DBSCAN (eps={config.eps}, min_samples="
                              f"{config.min_samples(n)}) found none among the {moving} moving points of {n}")
    return ArticulationEstimate(parts=parts, point_class=point_class, message="")


def to_estimates(result: DeviceEstimate, config: InferConfig) -> list[ArticulationEstimate]:
    """`to_estimate` of each cloud of a batched DeviceEstimate (one device-to-host copy for the batch)."""
    result = jax.device_get(result)
    return [to_estimate(jax.tree.map(lambda x: x[b], result), config) for b in range(len(result.point_class))]
