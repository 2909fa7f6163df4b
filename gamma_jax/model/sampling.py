"""PointNet++ sampling and grouping in JAX: farthest point sampling, ball query, gathers, 3-NN interpolation.

All functions take batched clouds `(B, N, 3)` float32, are jit-able, and follow the semantics of the PointNet++
CUDA ops that GAMMA's code uses:

- farthest point sampling starts at index 0 and repeatedly takes the point farthest from the chosen set (ties go to
  the lowest index);
- ball query returns, per centre, the first `k` point indices *in index order* with squared distance `< r^2`,
  padded with the first one found (all zeros if none is found);
- three-NN interpolation weights the three nearest known points by `1 / (distance + 1e-8)`, normalised.

Distances are computed component-wise `(dx^2 + dy^2) + dz^2` in float32: XLA fuses this into one elementwise
kernel (no `(B, S, N, 3)` difference tensor), and unlike the `|a|^2 + |b|^2 - 2ab` matmul form it has no
cancellation error at small radii. Index results pass through `lax.optimization_barrier`: without it XLA (seen on
CPU) fuses the whole distance + top_k computation into each consumer gather and repeats it. Pairwise work is split into chunks of at most `max_pairs` (cloud, query, point)
triples so that B = 16, N = 10000 stays within a few hundred MB.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
from jax import lax

DEFAULT_MAX_PAIRS = 1 << 26


# --------------------------------------------------------------------------------------------------------- gathers

def gather_points(values, indices):
    """`values[b, indices[b, ...]]`: (B, N, C) gathered by (B, ...) int indices -> (B, ..., C)."""
    return jax.vmap(lambda v, i: v[i])(values, indices)


def squared_distances(queries, points):
    """(B, Q, 3) x (B, N, 3) -> (B, Q, N) squared Euclidean distances, component-wise in float32."""
    diff = [queries[:, :, None, axis] - points[:, None, :, axis] for axis in range(3)]
    return (diff[0] * diff[0] + diff[1] * diff[1]) + diff[2] * diff[2]


def _map_query_chunks(fn, queries, num_points: int, max_pairs: int):
    """Apply `fn(query_chunk (B, q, 3)) -> pytree of (B, q, ...)` over chunks of queries, at most `max_pairs` pairs."""
    batch, num_queries, _ = queries.shape
    chunk = max(1, max_pairs // max(1, batch * num_points))
    if num_queries <= chunk:
        return fn(queries)
    num_chunks = -(-num_queries // chunk)
    padded = jnp.pad(queries, ((0, 0), (0, num_chunks * chunk - num_queries), (0, 0)), mode="edge")
    chunks = jnp.moveaxis(padded.reshape(batch, num_chunks, chunk, 3), 1, 0)
    out = lax.map(fn, chunks)
    return jax.tree.map(lambda a: jnp.moveaxis(a, 0, 1).reshape(batch, num_chunks * chunk, *a.shape[3:])
                        [:, :num_queries], out)


# --------------------------------------------------------------------------------------- farthest point sampling

def fps_loop(points, num_samples: int, *, unroll: int = 8):
    """Exact farthest point sampling, one `lax.fori_loop` step per sample: (B, N, 3) -> (B, num_samples) int32."""
    batch, num_points, _ = points.shape
    x, y, z = points[..., 0], points[..., 1], points[..., 2]

    def step(i, state):
        min_dist, last, chosen = state
        chosen = lax.dynamic_update_slice(chosen, last[:, None], (0, i))
        centre = [jnp.take_along_axis(c, last[:, None], axis=1) for c in (x, y, z)]
        dx, dy, dz = x - centre[0], y - centre[1], z - centre[2]
        min_dist = jnp.minimum(min_dist, (dx * dx + dy * dy) + dz * dz)
        return min_dist, jnp.argmax(min_dist, axis=1).astype(jnp.int32), chosen

    state = (jnp.full((batch, num_points), jnp.inf, points.dtype), jnp.zeros((batch,), jnp.int32),
             jnp.zeros((batch, num_samples), jnp.int32))
    return lax.fori_loop(0, num_samples, step, state, unroll=max(1, min(unroll, num_samples)))[2]


def _fps_kernel(x_ref, y_ref, z_ref, out_ref, *, num_points: int, num_samples: int, use_argmax: bool):
    """Pallas body: one cloud per program; coordinates and running distances live in registers across the loop."""
    padded = x_ref.shape[-1]
    x, y, z = x_ref[0, :], y_ref[0, :], z_ref[0, :]
    point_index = lax.broadcasted_iota(jnp.int32, (padded,), 0)
    sample_index = lax.broadcasted_iota(jnp.int32, (out_ref.shape[-1],), 0)
    min_dist = jnp.where(point_index < num_points, jnp.inf, -1.0).astype(jnp.float32)

    def step(i, state):
        min_dist, chosen, last, cx, cy, cz = state
        chosen = jnp.where(sample_index == i, last, chosen)
        dx, dy, dz = x - cx, y - cy, z - cz
        min_dist = jnp.minimum(min_dist, (dx * dx + dy * dy) + dz * dz)
        if use_argmax:  # one (value, index) block reduction, ties to the lowest index
            last = jnp.argmax(min_dist).astype(jnp.int32)
        else:  # two plain reductions, same result
            last = jnp.min(jnp.where(min_dist == jnp.max(min_dist), point_index, padded))
        return min_dist, chosen, last, x_ref[0, last], y_ref[0, last], z_ref[0, last]

    zero = jnp.zeros((), jnp.int32)
    state = (min_dist, jnp.zeros(sample_index.shape, jnp.int32), zero, x_ref[0, 0], y_ref[0, 0], z_ref[0, 0])
    out_ref[0, :] = lax.fori_loop(0, num_samples, step, state)[1]


def fps_fused(points, num_samples: int, *, interpret: bool = False, num_warps: int | None = None,
              use_argmax: bool = True):
    """Exact farthest point sampling as one Pallas (Triton) kernel, one program per cloud.

    Same indices as `fps_loop` (up to floating-point contraction of the distance on the GPU). The whole serial loop
    runs on one SM without returning to the host, which removes XLA's per-iteration kernel launches. `interpret=True`
    runs the kernel body with plain JAX (for tests on CPU). `use_argmax=False` picks the farthest point with a max
    and a masked min reduction instead of one argmax reduction (same indices).
    """
    from jax.experimental import pallas as pl
    from jax.experimental.pallas import triton as pltriton

    batch, num_points, _ = points.shape
    padded = max(16, pl.next_power_of_2(num_points))
    padded_samples = max(16, pl.next_power_of_2(num_samples))
    coords = [jnp.pad(points[..., axis].astype(jnp.float32), ((0, 0), (0, padded - num_points)))
              for axis in range(3)]
    if num_warps is None:
        num_warps = int(min(16, max(4, padded // 1024)))  # 16 was fastest for N = 10000 on an H200
    kernel = functools.partial(_fps_kernel, num_points=num_points, num_samples=num_samples, use_argmax=use_argmax)
    row = pl.BlockSpec((1, padded), lambda b: (b, 0))
    out = pl.pallas_call(
        kernel,
        out_shape=jax.ShapeDtypeStruct((batch, padded_samples), jnp.int32),
        grid=(batch,),
        in_specs=[row, row, row],
        out_specs=pl.BlockSpec((1, padded_samples), lambda b: (b, 0)),
        interpret=interpret,
        compiler_params=None if interpret else pltriton.CompilerParams(num_warps=num_warps, num_stages=1),
        name="farthest_point_sample",
    )(*coords)
    return out[:, :num_samples]


def farthest_point_sample(points, num_samples: int, *, mode: str = "exact", unroll: int = 8,
                          strided_min_points: int = 4096, strided_ratio: int = 2):
    """(B, N, 3) -> (B, num_samples) int32 indices of farthest-point-sampled centroids; `mode` as NetConfig.fps."""
    if mode not in ("exact", "fused", "strided"):
        raise ValueError(f"unknown fps mode {mode!r}")
    num_points = points.shape[1]
    if num_samples > num_points:
        raise ValueError(f"cannot sample {num_samples} centroids from {num_points} points")
    points = lax.stop_gradient(points)
    if mode == "strided" and num_points > strided_min_points:
        stride = max(1, num_points // (strided_ratio * num_samples))
        if stride > 1:
            subset = points[:, ::stride]
            return farthest_point_sample(subset, num_samples, mode="exact", unroll=unroll) * stride
    if mode == "fused" and jax.default_backend() == "gpu":
        return fps_fused(points, num_samples)
    return fps_loop(points, num_samples, unroll=unroll)


# --------------------------------------------------------------------------------------------------- ball query

def _first_within(dist2, radius: float, num_samples: int):
    """(B, Q, N) squared distances -> (B, Q, k) first indices (index order) with dist2 < radius^2, padded."""
    num_points = dist2.shape[-1]
    # float32 keys N - j (exact below 2^24): XLA's top_k is fast on float keys (int keys fall back to sorting)
    rank = (num_points - lax.broadcasted_iota(jnp.int32, dist2.shape, 2)).astype(jnp.float32)
    key = jnp.where(dist2 < radius * radius, rank, 0.0)
    k = min(num_samples, num_points)
    top, index = lax.optimization_barrier(lax.top_k(key, k))  # keys descend, so found indices ascend
    found = top > 0
    first = jnp.where(found[..., :1], index[..., :1], 0)
    index = jnp.where(found, index, first).astype(jnp.int32)
    if k < num_samples:
        index = jnp.concatenate([index, jnp.broadcast_to(first, (*first.shape[:-1], num_samples - k))], axis=-1)
    return index


def _first_within_cumsum(dist2, radius: float, num_samples: int):
    """Same result as `_first_within` by a running count: the i-th hit is where the count first reaches i + 1."""
    count = jnp.cumsum(dist2 < radius * radius, axis=-1, dtype=jnp.int32)
    wanted = jnp.arange(1, num_samples + 1, dtype=jnp.int32)
    search = jax.vmap(jax.vmap(lambda row: jnp.searchsorted(row, wanted, side="left").astype(jnp.int32)))
    index = search(count)
    total = count[..., -1:]
    index = jnp.where(wanted <= total, index, index[..., :1])
    return jnp.where(total > 0, index, 0)


BALL_QUERY_METHODS = {"top_k": _first_within, "cumsum": _first_within_cumsum}


def ball_query(points, centres, radii, num_samples, *, max_pairs: int = DEFAULT_MAX_PAIRS, method: str = "auto"):
    """Multi-radius ball query with the PointNet++ CUDA semantics.

    points (B, N, 3), centres (B, S, 3), radii / num_samples sequences of equal length (or scalars) ->
    tuple of (B, S, num_samples[i]) int32 (a single array for scalar arguments). One distance computation serves
    every radius; memory is bounded by `max_pairs` (B * chunk * N). `method` "top_k" takes the k largest of the
    keys `N - j` of points within the radius; "cumsum" binary-searches a running count of hits; same indices.
    "auto" takes cumsum on GPU and top_k elsewhere, the faster of the two on each (timings in
    experiments/results/bench_model_h200.md and bench_model_h100.md).
    """
    if method == "auto":
        method = "cumsum" if jax.default_backend() == "gpu" else "top_k"
    first_within = BALL_QUERY_METHODS[method]
    single = not isinstance(radii, (tuple, list))
    radii = (radii,) if single else tuple(radii)
    num_samples = (num_samples,) if single else tuple(num_samples)
    points = lax.stop_gradient(points)
    centres = lax.stop_gradient(centres)

    def query(chunk):
        dist2 = squared_distances(chunk, points)
        return tuple(first_within(dist2, r, k) for r, k in zip(radii, num_samples))

    out = lax.optimization_barrier(_map_query_chunks(query, centres, points.shape[1], max_pairs))
    return out[0] if single else out


# ---------------------------------------------------------------------------------------- 3-NN interpolation

def _nearest_by_argmin(dist2, k: int):
    """k nearest by k argmin passes, masking each winner: plain reductions, fast on GPU; ties to the lowest index."""
    iota = lax.broadcasted_iota(jnp.int32, dist2.shape, dist2.ndim - 1)
    values, indices = [], []
    for _ in range(k):
        index = jnp.argmin(dist2, axis=-1).astype(jnp.int32)
        values.append(jnp.take_along_axis(dist2, index[..., None], axis=-1)[..., 0])
        indices.append(index)
        dist2 = jnp.where(iota == index[..., None], jnp.inf, dist2)
    return jnp.stack(values, axis=-1), jnp.stack(indices, axis=-1)


def _nearest_by_top_k(dist2, k: int):
    neg_dist2, index = lax.top_k(-dist2, k)
    return -neg_dist2, index.astype(jnp.int32)


def three_nn(queries, known, *, max_pairs: int = DEFAULT_MAX_PAIRS, method: str = "auto"):
    """(B, Q, 3) x (B, S, 3) -> (distances (B, Q, 3), indices (B, Q, 3)) of the three nearest known points.

    With fewer than three known points the nearest ones repeat (their weights then count twice, harmlessly).
    `method` "argmin" (three masked argmin passes) or "top_k"; "auto" takes argmin on GPU (XLA's GPU top_k was
    several times slower there) and top_k elsewhere. Same indices either way.
    """
    queries = lax.stop_gradient(queries)
    known = lax.stop_gradient(known)
    k = min(3, known.shape[1])
    if method == "auto":
        method = "argmin" if jax.default_backend() == "gpu" else "top_k"
    select = {"argmin": _nearest_by_argmin, "top_k": _nearest_by_top_k}[method]

    def nearest(chunk):
        dist2, index = select(squared_distances(chunk, known), k)
        return jnp.sqrt(jnp.maximum(dist2, 0.0)), index

    # the barrier keeps XLA from fusing (and so repeating) the distance + top_k work into every consumer gather
    dist, index = lax.optimization_barrier(_map_query_chunks(nearest, queries, known.shape[1], max_pairs))
    if k < 3:
        pad = 3 - k
        dist = jnp.concatenate([dist, jnp.repeat(dist[..., :1], pad, axis=-1)], axis=-1)
        index = jnp.concatenate([index, jnp.repeat(index[..., :1], pad, axis=-1)], axis=-1)
    return dist, index


def interpolation_weights(dist):
    """Inverse-distance weights `1 / (d + 1e-8)`, normalised over the last axis."""
    recip = 1.0 / (dist + 1e-8)
    return recip / jnp.sum(recip, axis=-1, keepdims=True)


def three_nn_interpolate(queries, known, known_features, *, max_pairs: int = DEFAULT_MAX_PAIRS):
    """Features of `known` points (B, S, C) interpolated onto `queries` (B, Q, 3) -> (B, Q, C).

    Gradients flow into `known_features` only (weights depend on input geometry).
    """
    dist, index = three_nn(queries, known, max_pairs=max_pairs)
    weights = lax.stop_gradient(interpolation_weights(dist)).astype(known_features.dtype)
    out = 0.0
    for j in range(3):
        out = out + weights[..., j, None] * gather_points(known_features, index[..., j])
    return out
