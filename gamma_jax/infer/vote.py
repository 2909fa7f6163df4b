"""Per-cluster voting on the accelerator: the estimators of `gamma_jax.infer.cluster` for K clusters at once.

Every function takes per-point arrays (N, ...) and `cid` (N,) int: the point's cluster in [0, K), or -1 for none,
and returns fixed-shape (K, ...) arrays (zeros for an empty cluster), so a whole cloud, or a vmapped batch of clouds,
is voted in one jitted call. Medians (coordinate-wise, as `np.median`: the mean of the two middle values for an
even count) come from one sort by (cluster, value) of all N points, not one sort per cluster, so the cost does not
grow with K. Float32 on the device where the host path is float64: the values agree to float32 rounding.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.infer.cluster import InferConfig


def segment_key(cid: jax.Array, k: int) -> jax.Array:
    """cid with -1 (and anything outside [0, k)) mapped to k, the 'no cluster' key sorted last."""
    return jnp.where((cid >= 0) & (cid < k), cid, k).astype(jnp.int32)


def segment_sizes(cid: jax.Array, k: int) -> jax.Array:
    return jnp.bincount(segment_key(cid, k), length=k + 1)[:k]


def segment_sum(values: jax.Array, cid: jax.Array, k: int) -> jax.Array:
    """(K, ...) sums of `values` (N, ...) per cluster; points of no cluster dropped."""
    return jax.ops.segment_sum(values, segment_key(cid, k), num_segments=k + 1)[:k]


def segment_median(values: jax.Array, cid: jax.Array, k: int) -> jax.Array:
    """(K, C) coordinate-wise median of `values` (N, C) over each cluster's points (np.median's convention)."""
    key = segment_key(cid, k)
    values = jnp.where(jnp.isfinite(values), values, 0.0)
    keys = jnp.broadcast_to(key[None, :], values.shape[::-1])
    _, ordered = jax.lax.sort((keys, values.T), dimension=1, num_keys=2)  # (C, N)
    sizes = segment_sizes(cid, k)
    starts = jnp.cumsum(sizes) - sizes
    lo = starts + jnp.maximum(sizes - 1, 0) // 2
    hi = starts + sizes // 2
    n = values.shape[0]
    median = 0.5 * (ordered[:, jnp.minimum(lo, n - 1)] + ordered[:, jnp.minimum(hi, n - 1)])
    return jnp.where(sizes[:, None] > 0, median.T, 0.0)


def rank_in_segment(sort_value: jax.Array, cid: jax.Array, k: int) -> jax.Array:
    """(N,) position of each point among its cluster's points ordered by `sort_value`, ties by index (a stable
    argsort, as `np.argsort(kind="stable")` on the cluster's rows in index order)."""
    n = sort_value.shape[0]
    key = segment_key(cid, k)
    sorted_key, _, order = jax.lax.sort((key, sort_value, jnp.arange(n, dtype=jnp.int32)), num_keys=3)
    sizes = segment_sizes(cid, k)
    starts = jnp.concatenate([jnp.cumsum(sizes) - sizes, jnp.array([0])])
    position = jnp.arange(n, dtype=jnp.int32) - starts[sorted_key]
    return jnp.zeros(n, jnp.int32).at[order].set(position)


def unit(v: jax.Array, eps: float = 1e-12) -> jax.Array:
    norm = jnp.linalg.norm(v, axis=-1, keepdims=True)
    return jnp.where(norm > eps, v / jnp.maximum(norm, eps), 0.0)


def _top_eigenvectors(u: jax.Array, weight: jax.Array, cid: jax.Array, k: int) -> jax.Array:
    """(K, 3) top eigenvector of sum_i w_i u_i u_i^T per cluster."""
    outer = (u[:, :, None] * u[:, None, :]) * weight[:, None, None]
    return jnp.linalg.eigh(segment_sum(outer, cid, k))[1][..., -1]


def principal_axes(directions: jax.Array, cid: jax.Array, k: int, trim_deg: float) -> jax.Array:
    """(K, 3) `cluster.principal_axis` per cluster: top eigenvector of the unit d's outer products, refined twice on
    the points within trim_deg (folded) unless fewer than 3 remain, oriented by the inliers' majority sign."""
    u = unit(directions)
    nonzero = jnp.any(u != 0.0, axis=-1) & (segment_key(cid, k) < k)
    axis = _top_eigenvectors(u, nonzero.astype(u.dtype), cid, k)
    inliers, done = nonzero, jnp.zeros(k, bool)
    cosine = np.float32(np.cos(np.radians(trim_deg)))
    safe = jnp.clip(cid, 0, k - 1)
    for _ in range(2):
        keep = nonzero & (jnp.abs(jnp.sum(u * axis[safe], axis=-1)) >= cosine)
        done = done | (segment_sum(keep.astype(jnp.int32), cid, k) < 3)
        inliers = jnp.where(done[safe], inliers, keep)
        axis = jnp.where(done[:, None], axis, _top_eigenvectors(u, inliers.astype(u.dtype), cid, k))
    dots = jnp.sum(u * axis[safe], axis=-1)
    votes = segment_sum((jnp.sign(dots) * inliers).astype(jnp.int32), cid, k)
    total = jnp.sign(segment_sum(dots * inliers, cid, k))
    sign = jnp.where(votes != 0, jnp.sign(votes), jnp.where(total != 0, total, 1.0))
    any_direction = segment_sum(nonzero.astype(jnp.int32), cid, k) > 0
    return jnp.where(any_direction[:, None], sign[:, None] * axis, 0.0)


def median_axes(directions: jax.Array, cid: jax.Array, k: int, trim_deg: float) -> jax.Array:
    """(K, 3) `cluster.median_axis`: the normalised coordinate-wise median of d, else the principal axis."""
    axis = unit(segment_median(directions, cid, k))
    fallback = principal_axes(directions, cid, k, trim_deg)
    return jnp.where(jnp.any(axis != 0.0, axis=-1, keepdims=True), axis, fallback)


def estimate_axes(directions, cid, k: int, config: InferConfig) -> jax.Array:
    if config.axis_estimator == "principal":
        return principal_axes(directions, cid, k, config.trim_deg)
    return median_axes(directions, cid, k, config.trim_deg)


def near_axis_counts(num_points: int, config: InferConfig) -> np.ndarray:
    """(num_points + 1,) int32: how many feet `cluster._near_axis` keeps for a part of m points, computed with the
    host's own float64 formula (its ceil of fraction * m must not be redone in float32)."""
    return np.asarray([min(m, max(config.near_axis_min_points, int(np.ceil(config.near_axis_fraction * m))))
                       for m in range(num_points + 1)], np.int32)


def estimate_origins(feet, projections, axes, centroids, cid, k: int, config: InferConfig,
                     keep_counts: jax.Array) -> jax.Array:
    """(K, 3) `cluster.estimate_origin` per cluster: feet p + v (N, 3), their v, the clusters' axes and centroids;
    `keep_counts` = `near_axis_counts(N, config)` (used by the near-axis estimator)."""
    safe = jnp.clip(cid, 0, k - 1)
    axis, centroid = axes[safe], centroids[safe]
    member = cid
    if config.origin_estimator == "near_axis":
        perpendicular = projections - jnp.sum(projections * axis, -1, keepdims=True) * axis
        rank = rank_in_segment(jnp.linalg.norm(perpendicular, axis=-1), cid, k)
        sizes = segment_sizes(cid, k)
        member = jnp.where(rank < keep_counts[sizes][safe], cid, -1)
    if config.origin_estimator in ("orthogonal_median", "near_axis"):
        along = jnp.sum((feet - centroid) * axis, -1, keepdims=True)
        point = segment_median(feet - along * axis, member, k)
    else:
        point = segment_median(feet, member, k)
    return point + jnp.sum((centroids - point) * axes, -1, keepdims=True) * axes
