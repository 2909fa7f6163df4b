"""DBSCAN on the accelerator: fixed-shape, jitted and vmappable, with scikit-learn's labels.

Why: on the host, clustering and voting were most of a cloud's cloud -> model latency (28.9 of 37.4 ms on one H100
in a 2026 snapshot; `experiments/bench_latency.py` remakes the record), and every evaluation batch had to come back
to the CPU to be clustered. Here the
same partition comes out of a few dense array passes over an N x N (or subset-sized) neighbour matrix.

The rules, each chosen so that the labels equal `sklearn.cluster.DBSCAN(eps, min_samples).fit_predict` exactly (not
only up to a permutation of the cluster ids):
- neighbours: squared Euclidean distance <= eps^2, from direct differences (no |a|^2 + |b|^2 - 2ab expansion, whose
  cancellation and TF32 matmuls on GPUs would move points across the eps boundary); a point is its own neighbour;
- core: neighbour count >= min_samples (sklearn's convention: the point itself counts);
- clusters: connected components of the core points under the eps relation, by min-label propagation with pointer
  jumping (`lax.while_loop` to the fixed point); a cluster's key is the index of its first (lowest-index) core point;
- border points (not core, within eps of a core point): the cluster with the lowest key among the adjacent ones.
  sklearn expands clusters one after the other in the order of their first core point and a border point keeps
  the first cluster that reaches it, which is this same rule; so the ids, numbered in key order, equal sklearn's;
- noise: -1.
Features are float32 on the device and float64 in sklearn: a pair whose distance lies within float32 rounding of eps
may be judged differently (measure-zero for continuous features; the equality tests pin seeds and sizes).

`group_dbscan` runs one DBSCAN per group of points at once (per predicted class in GAMMA: neighbours must share the
group) and reproduces `gamma_jax.infer.cluster.dbscan_labels`' subset mode (`max_cluster_points`): a group larger
than the limit runs DBSCAN on the same subset numpy draws there (a host-made table of subsets by group size, see
`subset_table`), with min_samples scaled alike, and every point of the group takes its nearest core point's cluster
within eps. Each group then has at most `max_points` DBSCAN points, so the neighbour matrix is
(groups x max_points)^2 whatever the cloud size.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

NOISE = -1


def squared_distances(a: jax.Array, b: jax.Array) -> jax.Array:
    """(M, K) |a_i - b_j|^2 for rows a (M, F), b (K, F): direct differences, summed one feature at a time (an
    (M, K, F) broadcast-and-reduce runs ~30x slower on XLA's CPU backend; on a GPU both fuse)."""
    return sum(jnp.square(a[:, f][:, None] - b[:, f][None, :]) for f in range(a.shape[1]))


def within_eps(a: jax.Array, b: jax.Array, eps: float) -> jax.Array:
    """(M, K) bool: |a_i - b_j|^2 <= eps^2."""
    return squared_distances(a, b) <= jnp.float32(eps) ** 2


def connected_cores(adjacency: jax.Array, core: jax.Array) -> jax.Array:
    """(M,) int32: for each core point the lowest index of its connected component among the core points (edges:
    `adjacency` between two cores); M (a sentinel) for non-core points. Min-label propagation over the neighbours
    plus two pointer jumps a round (a label is always a core of the same component, so L[L] is too), until no
    label changes: rounds grow with the logarithm of a cluster's diameter in eps hops, not the diameter."""
    m = core.shape[0]
    edges = adjacency & core[:, None] & core[None, :]
    start = jnp.where(core, jnp.arange(m, dtype=jnp.int32), m)

    def jump(labels):
        return jnp.where(labels < m, labels[jnp.minimum(labels, m - 1)], m)

    def step(state):
        labels, _ = state
        neighbour = jnp.min(jnp.where(edges, labels[None, :], m), axis=1)
        new = jump(jump(jnp.minimum(labels, neighbour)))
        return new, jnp.any(new != labels)

    labels, _ = jax.lax.while_loop(lambda state: state[1], step, (start, jnp.array(True)))
    return labels


def dbscan_keys(features: jax.Array, valid: jax.Array, group: jax.Array, min_samples: jax.Array, eps: float):
    """Cluster keys of DBSCAN over the rows (M, F) with `valid`; neighbours must share `group` (M,); `min_samples`
    per row (M,) (its group's). Returns (keys (M,) int32: the row index of the cluster's lowest core row, NOISE for
    noise and invalid rows; core (M,) bool; adjacency (M, M) bool)."""
    m = features.shape[0]
    adjacency = within_eps(features, features, eps) & valid[:, None] & valid[None, :] \
        & (group[:, None] == group[None, :])
    core = valid & (jnp.sum(adjacency, axis=1) >= min_samples)
    labels = connected_cores(adjacency, core)
    border = jnp.min(jnp.where(adjacency & core[None, :], labels[None, :], m), axis=1)
    keys = jnp.where(core, labels, border)
    return jnp.where(valid & (keys < m), keys, NOISE).astype(jnp.int32), core, adjacency


def consecutive(keys: jax.Array) -> jax.Array:
    """Cluster keys -> ids 0, 1, ... in key order (sklearn's numbering), NOISE kept."""
    m = keys.shape[0]
    is_key = jnp.zeros(m + 1, bool).at[jnp.where(keys >= 0, keys, m)].set(True)[:m]
    ids = jnp.cumsum(is_key) - 1
    return jnp.where(keys >= 0, ids[jnp.maximum(keys, 0)], NOISE).astype(jnp.int32)


@functools.partial(jax.jit, static_argnames=("eps", "min_samples"))
def dbscan(features: jax.Array, eps: float, min_samples: int, mask: jax.Array | None = None) -> jax.Array:
    """sklearn-numbered DBSCAN labels (M,) int32 of `features` (M, F); rows outside `mask` are noise and nobody's
    neighbours (pad clouds to a fixed M with it). Non-finite rows are treated as masked (sklearn raises on them;
    `dbscan_labels` below does too)."""
    features = jnp.asarray(features, jnp.float32)
    valid = jnp.all(jnp.isfinite(features), axis=1)
    if mask is not None:
        valid = valid & mask
    features = jnp.where(valid[:, None], features, 0.0)
    zeros = jnp.zeros(features.shape[0], jnp.int32)
    keys, _, _ = dbscan_keys(features, valid, zeros, jnp.full_like(zeros, min_samples), eps)
    return consecutive(keys)


def dbscan_labels(features, eps: float, min_samples: int) -> np.ndarray:
    """Host convenience with sklearn's contract: (M, F) finite features -> labels (M,) int64. ValueError on NaN/inf
    or a wrong shape, as `sklearn.cluster.DBSCAN` raises."""
    features = np.asarray(features, np.float32)
    if features.ndim != 2:
        raise ValueError(f"features have shape {features.shape}; expected (M, F)")
    if not np.all(np.isfinite(features)):
        raise ValueError(f"features hold {int(np.sum(~np.isfinite(features)))} NaN/inf values; DBSCAN needs finite "
                         "features (mask such rows out with `dbscan(..., mask=...)`)")
    if len(features) == 0:
        return np.zeros(0, np.int64)
    return np.asarray(dbscan(features, float(eps), int(min_samples)), np.int64)


# ------------------------------------------------------------------------------------------------ subset mode ---

@functools.lru_cache(maxsize=8)
def subset_table(num_points: int, max_points: int) -> np.ndarray:
    """(num_points - max_points, max_points) int16 (int32 above 32767 points): row c - max_points - 1 holds the
    sorted subset that `cluster.dbscan_labels` draws for a group of c > max_points points (`default_rng(0).choice(c,
    max_points, replace=False)`), for every c up to num_points. Made once per (cloud size, limit) in a process on
    the host (1-2 s and 18 MB at 10000 / 1000 on the 2-core CPU), then passed to the device as an argument (not a
    compiled-in constant)."""
    rows = [np.sort(np.random.default_rng(0).choice(c, max_points, replace=False))
            for c in range(max_points + 1, num_points + 1)]
    dtype = np.int16 if num_points <= np.iinfo(np.int16).max else np.int32
    return np.asarray(rows, dtype).reshape(len(rows), max_points)


def scaled_min_samples_table(num_points: int, min_samples: int, max_points: int) -> np.ndarray:
    """(num_points + 1,) int32: the subset's min_samples for a group of c points, `max(2, round(min_samples *
    max_points / c))` with Python's rounding exactly as the host path computes it (index 0 unused)."""
    return np.asarray([0] + [max(2, int(round(min_samples * max_points / c))) for c in range(1, num_points + 1)],
                      np.int32)


def _subset_members(group, counts, table, max_points: int):
    """(N,) bool: a point of a group with more than max_points points is in that group's drawn subset."""
    n = group.shape[0]
    num_groups = counts.shape[0]
    onehot = group[:, None] == jnp.arange(num_groups)[None, :]
    rank = jnp.sum(jnp.where(onehot, jnp.cumsum(onehot, axis=0) - 1, 0), axis=1)  # position within its group
    rows = table[jnp.clip(counts - max_points - 1, 0, table.shape[0] - 1)].astype(jnp.int32)  # (G, max_points)
    marks = jax.vmap(lambda row: jnp.zeros(n, bool).at[row].set(True))(rows)  # (G, N) by rank
    return marks[jnp.maximum(group, 0), rank]


def group_dbscan(features: jax.Array, group: jax.Array, *, num_groups: int, eps: float, min_samples: int,
                 max_points: int, subsets: jax.Array, scaled: jax.Array, split=None, split_span: int = 1) -> jax.Array:
    """Cluster keys (N,) int32 (the cloud index of the cluster's lowest core point; NOISE) of one DBSCAN per group
    (`group` (N,) in [0, num_groups), -1: not clustered), as `cluster.dbscan_labels` on each group's rows in index
    order: a group of fewer than min_samples points is all noise; above `max_points` (0: never) the subset mode.
    `subsets` = `subset_table(N, max_points)`, `scaled` = `scaled_min_samples_table(...)` (dummies when unused).
    `split` (`gamma_jax.infer.split.split_order_keys` with its settings bound) splits chained clusters of the DBSCAN
    rows first; a split cluster's child j >= 1 then has the key N + c `split_span` + j - 1 (c its cluster's key), so
    that keys sort in the host's part order (the keys are then order keys, not all of them point indices)."""
    n = features.shape[0]
    counts = jnp.sum(group[:, None] == jnp.arange(num_groups)[None, :], axis=0)
    eligible = (group >= 0) & (counts[jnp.maximum(group, 0)] >= min_samples)
    subsetting = bool(max_points) and n > max_points
    if subsetting:
        big = counts > max_points  # (G,)
        in_big = big[jnp.maximum(group, 0)]
        member = jnp.where(in_big, _subset_members(group, counts, subsets, max_points), True)
        group_min = jnp.where(big, scaled[jnp.minimum(counts, n)], min_samples)
        slots = min(n, num_groups * max_points)
    else:
        member, group_min, slots = jnp.ones(n, bool), jnp.full(num_groups, min_samples), n
    chosen = eligible & member
    index = jnp.flatnonzero(chosen, size=slots, fill_value=n)  # ascending: slot order keeps the cloud's order
    valid = index < n
    safe = jnp.minimum(index, n - 1)
    slot_group = jnp.where(valid, group[safe], -1)
    slot_min = group_min[jnp.maximum(slot_group, 0)]
    keys, core, _ = dbscan_keys(features[safe], valid, slot_group, slot_min, eps)
    if split is not None:
        keys = split(features[safe], keys, slot_min)
    child = keys >= slots  # order keys of split children (slot domain) -> the same in the cloud's domain
    cluster = jnp.clip(jnp.where(child, (keys - slots) // split_span, keys), 0, slots - 1)
    cloud_keys = jnp.where(child, n + index[cluster] * split_span + (keys - slots) % split_span, index[cluster])
    cloud_keys = jnp.where(keys >= 0, cloud_keys, NOISE)
    out = jnp.full(n, NOISE, jnp.int32).at[jnp.where(valid, index, n)].set(cloud_keys, mode="drop")
    if subsetting:  # every point of a subsetted group: the nearest core point's cluster, when within eps
        d2 = squared_distances(features, features[safe])
        d2 = jnp.where(core[None, :] & (slot_group[None, :] == group[:, None]), d2, jnp.inf)
        best = jnp.min(d2, axis=1)  # then the first slot at that distance: two plain reductions, not an argmin
        nearest = jnp.min(jnp.where(d2 == best[:, None], jnp.arange(slots, dtype=jnp.int32), slots - 1), axis=1)
        near = jnp.where(best <= jnp.float32(eps) ** 2, cloud_keys[nearest], NOISE)
        out = jnp.where(eligible & in_big, near, out)
    return jnp.where(eligible, out, NOISE).astype(jnp.int32)
