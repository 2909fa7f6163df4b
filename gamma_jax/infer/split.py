"""The split of chained clusters on the accelerator: `gamma_jax.infer.cluster.split_chained` with DBSCAN-made
children (`InferConfig.split_method="dbscan"`), fixed-shape and jitted inside `gamma_jax.infer.dbscan.group_dbscan`.

Why: DBSCAN chains two neighbouring parts into one cluster wherever their smeared centroid votes touch; re-clustering
each cluster at a smaller radius finds the density valley between them. The host's default asks HDBSCAN for the
children, which has no fixed-shape form; DBSCAN at `split_eps_fraction` x eps does, and on validation the two score
alike (experiments/results/ablate_split_methods/).

The host rules, each reproduced (tests/infer/test_device_split.py checks labels against the host's):
- a cluster is tried when it has >= 4 max(2, min_samples) rows and fraction x rows >= 2;
- its children: DBSCAN(eps_split, max(2, min_samples)) on its rows; a child counts when it holds >= fraction of them;
- it splits when >= 2 children count and their coordinate-wise medians lie pairwise >= separation apart;
- every row of a split cluster joins the child of its nearest row among the counted children's rows;
- numbering: the first child (lowest row) keeps the cluster's place; the other children come after every original
  cluster of the group, in cluster order then child order (the host gives them labels above the group's largest).
Rows here are one group's DBSCAN rows (the slots of `group_dbscan`); the result is an order key a row: c (the
cluster's key, a row index) for an unsplit cluster and a first child, and M + c J + j - 1 for child j >= 1 of
cluster c (J = `max_children`), so that sorting the keys gives the host's part order. Float32 where the host is
float64: a distance within rounding of a threshold may fall on the other side (measure zero for continuous votes).
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp

from gamma_jax.infer.dbscan import NOISE, dbscan_keys, squared_distances
from gamma_jax.infer.vote import segment_median


def max_children(fraction: float) -> int:
    """The most children of >= `fraction` of a cluster's rows each that a cluster can have."""
    return int(math.floor(1.0 / fraction)) + 1


def split_order_keys(features: jax.Array, keys: jax.Array, min_samples: jax.Array, *, fraction: float,
                     separation: float, eps: float) -> jax.Array:
    """(M,) int32 order keys (module docstring; NOISE kept) of the rows (M, F) whose DBSCAN cluster keys are `keys`
    (M,) (the cluster's lowest core row, NOISE), `min_samples` (M,) the DBSCAN min_samples of each row's group."""
    m = features.shape[0]
    index = jnp.arange(m, dtype=jnp.int32)
    clustered = keys >= 0
    cluster = jnp.maximum(keys, 0)
    counts = jnp.zeros(m, jnp.int32).at[jnp.where(clustered, keys, m)].add(1, mode="drop")  # by cluster key
    least = jnp.maximum(2, min_samples)
    size = counts[cluster]
    tried = clustered & (size >= 4 * least) & (size.astype(jnp.float32) * fraction >= 2.0)

    sub, _, _ = dbscan_keys(features, tried, jnp.where(tried, keys, -1), least, eps)  # children: keys by row
    in_child = sub >= 0
    child_size = jnp.zeros(m, jnp.int32).at[jnp.where(in_child, sub, m)].add(1, mode="drop")
    counted_row = in_child & (child_size[jnp.maximum(sub, 0)] >= fraction * size.astype(jnp.float32))
    counted_root = counted_row & (sub == index)  # one row a counted child: its lowest core row
    children = jnp.zeros(m, jnp.int32).at[jnp.where(counted_root, keys, m)].add(1, mode="drop")

    medians = segment_median(features, jnp.where(counted_row, sub, -1), m)  # (M, F) by child key
    same_cluster = (keys[:, None] == keys[None, :]) & clustered[:, None]
    pairs = counted_root[:, None] & counted_root[None, :] & same_cluster & (index[:, None] != index[None, :])
    closest = jnp.min(jnp.where(pairs, squared_distances(medians, medians), jnp.inf), axis=1)  # by root
    closest = jnp.full(m, jnp.inf).at[jnp.where(counted_root, keys, m)].min(closest, mode="drop")  # by cluster
    splits = (children >= 2) & (closest >= jnp.float32(separation) ** 2)
    split_row = clustered & splits[cluster]

    d2 = jnp.where(same_cluster & counted_row[None, :], squared_distances(features, features), jnp.inf)
    best = jnp.min(d2, axis=1)
    nearest = jnp.min(jnp.where(d2 == best[:, None], index[None, :], m - 1), axis=1)
    child = sub[nearest]  # the child key of each row of a split cluster
    rank = jnp.sum(counted_root[None, :] & same_cluster & (index[None, :] < index[:, None]), axis=1)  # by root
    j = rank[jnp.maximum(child, 0)]
    spread = m + cluster * max_children(fraction) + j - 1
    order = jnp.where(split_row & (j > 0), spread, keys)
    return jnp.where(clustered, order, NOISE).astype(jnp.int32)
