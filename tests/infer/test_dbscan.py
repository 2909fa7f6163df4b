"""The accelerator DBSCAN (gamma_jax.infer.dbscan) against scikit-learn's on the same float32 features.

What equality means here: core points get exactly sklearn's partition, every border point lands in a cluster of a
core point within eps, and, because the border rule (lowest cluster key among the adjacent ones) is the order in
which sklearn expands its clusters, the labels are sklearn's labels themselves, ids included; each test checks all
three. The grouped / subset mode is checked against the host's `cluster.dbscan_labels` group by group.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from sklearn.cluster import DBSCAN
from sklearn.datasets import make_blobs

from gamma_jax.infer import cluster
from gamma_jax.infer.dbscan import (dbscan, dbscan_labels, group_dbscan, scaled_min_samples_table, subset_table)


def blobs_with_noise(seed: int, count: int = 500, dims: int = 3, noise: int = 150) -> np.ndarray:
    points, _ = make_blobs(count, n_features=dims, centers=6, cluster_std=0.35, random_state=seed)
    scatter = np.random.default_rng(seed).uniform(-12, 12, (noise, dims))
    return np.concatenate([points, scatter]).astype(np.float32)  # both sides cluster the same float32 values


def assert_same_as_sklearn(features: np.ndarray, labels: np.ndarray, eps: float, min_samples: int) -> None:
    reference = DBSCAN(eps=eps, min_samples=min_samples).fit(features.astype(np.float64))
    core = np.zeros(len(features), bool)
    core[reference.core_sample_indices_] = True
    expected = reference.labels_
    # 1. core points: the same partition (a bijection between cluster ids)
    pairs = set(zip(expected[core], labels[core]))
    assert len(pairs) == len(set(expected[core])) == len(set(labels[core]))
    # 2. border points: in a cluster of an adjacent core point; noise is noise
    distance = np.linalg.norm(features[:, None].astype(np.float64) - features[None], axis=-1)
    for i in np.flatnonzero(~core):
        adjacent = set(labels[(distance[i] <= eps) & core])
        assert (labels[i] in adjacent) if adjacent else labels[i] == -1, i
    # 3. and in fact sklearn's labels, ids included
    np.testing.assert_array_equal(labels, expected)


@pytest.mark.parametrize("eps,min_samples", [(0.4, 5), (0.6, 12), (0.25, 3), (1.2, 40)])
@pytest.mark.parametrize("seed", [0, 1])
def test_blobs_with_noise_match_sklearn(seed, eps, min_samples):
    features = blobs_with_noise(seed)
    labels = dbscan_labels(features, eps, min_samples)
    assert labels.max() >= 1 and np.any(labels == -1)  # several clusters and some noise: not a trivial case
    assert_same_as_sklearn(features, labels, eps, min_samples)


def test_elongated_chain_needs_many_propagation_rounds():
    """A 1-D chain of 400 points 0.9 eps apart is one cluster (diameter 400 hops): the fixed point is reached."""
    features = np.stack([np.arange(400) * 0.9, np.zeros(400)], axis=1).astype(np.float32)[::-1].copy()
    labels = dbscan_labels(features, 1.0, 2)
    assert_same_as_sklearn(features, labels, 1.0, 2)
    assert set(labels) == {0}


@pytest.mark.parametrize("order", ["b_first", "a_first"])
def test_border_point_between_two_clusters_takes_the_first_expanded(order):
    """Point 2.0 is within eps of a core of both clusters but core itself in neither: sklearn gives it the cluster
    expanded first (the one with the lowest-index core point), and so does the device."""
    a = [0.0, 0.3, 0.6, 1.0]
    b = [3.0, 3.3, 3.6, 4.0]
    values = [2.0] + (b + a if order == "b_first" else a + b)
    features = np.asarray(values, np.float32)[:, None]
    labels = dbscan_labels(features, 1.0, 4)
    assert_same_as_sklearn(features, labels, 1.0, 4)
    first = labels[1]
    assert labels[0] == first == 0


def test_mask_pads_a_fixed_shape():
    """Masked rows are noise and nobody's neighbour: padding a cloud to a fixed size changes no label."""
    features = blobs_with_noise(3, count=300, noise=50)
    padded = np.concatenate([features, np.zeros((70, 3), np.float32)])
    mask = np.arange(len(padded)) < len(features)
    labels = np.asarray(dbscan(jnp.asarray(padded), 0.5, 6, jnp.asarray(mask)))
    np.testing.assert_array_equal(labels[:len(features)], DBSCAN(eps=0.5, min_samples=6).fit_predict(features))
    assert np.all(labels[len(features):] == -1)


def test_nan_features_raise_like_sklearn_or_are_masked_in_the_jitted_core():
    features = blobs_with_noise(4, count=200, noise=20)
    features[7, 1] = np.nan
    with pytest.raises(ValueError, match="NaN/inf"):
        dbscan_labels(features, 0.5, 5)
    with pytest.raises(ValueError):
        DBSCAN(eps=0.5, min_samples=5).fit(features)
    labels = np.asarray(dbscan(jnp.asarray(features), 0.5, 5))  # the jitted core: a non-finite row is noise
    keep = np.ones(len(features), bool)
    keep[7] = False
    assert labels[7] == -1
    np.testing.assert_array_equal(labels[keep], DBSCAN(eps=0.5, min_samples=5).fit_predict(features[keep]))
    with pytest.raises(ValueError, match="expected"):
        dbscan_labels(features[0], 0.5, 5)
    assert dbscan_labels(np.zeros((0, 3)), 0.5, 5).shape == (0,)


# jitted, as device.estimate_on_device runs it (op by op, each call paid for 60-90 one-op compiles)
jitted_group_dbscan = jax.jit(group_dbscan, static_argnames=("num_groups", "eps", "min_samples", "max_points"))


def _host_group_keys(features, group, eps, min_samples, max_points):
    """The host path, group by group: cluster.dbscan_labels, as one negative id per (group, label), -1 noise."""
    keys = np.full(len(features), -1)
    for g in np.unique(group[group >= 0]):
        rows = np.flatnonzero(group == g)
        if len(rows) < min_samples:
            continue
        labels = cluster.dbscan_labels(features[rows], eps, min_samples, max_points)
        for label in np.unique(labels[labels >= 0]):
            keys[rows[labels == label]] = -2 - 1000 * g - label  # placeholders, compared as partitions
    return keys


@pytest.mark.parametrize("max_points", [0, 120, 400])
def test_grouped_and_subset_mode_match_the_host(max_points):
    """Two groups (as GAMMA's two moving classes) and unclustered rows; above max_points a group clusters the host's
    numpy-drawn subset and the rest join their nearest core point within eps."""
    rng = np.random.default_rng(5)
    features = blobs_with_noise(5, count=600, noise=100)
    group = rng.choice([-1, 0, 1], len(features), p=[0.2, 0.5, 0.3])
    eps, min_samples = 0.5, 8
    n = len(features)
    subsets = subset_table(n, max_points) if max_points else np.zeros((1, 1), np.int32)
    scaled = scaled_min_samples_table(n, min_samples, max_points) if max_points else np.zeros(1, np.int32)
    keys = np.asarray(jitted_group_dbscan(jnp.asarray(features), jnp.asarray(group), num_groups=2, eps=eps,
                                   min_samples=min_samples, max_points=max_points, subsets=jnp.asarray(subsets),
                                   scaled=jnp.asarray(scaled)))
    host = _host_group_keys(features, group, eps, min_samples, max_points)
    np.testing.assert_array_equal(keys == -1, host == -1)
    pairs = set(zip(host[host != -1], keys[keys != -1]))
    assert len(pairs) == len(set(host[host != -1])) == len(set(keys[keys != -1]))
    assert len(pairs) >= 4
    for key in set(keys[keys >= 0]):  # a key is the cloud index of one of its cluster's core points
        assert keys[key] == key


def test_a_group_smaller_than_min_samples_is_all_noise():
    features = blobs_with_noise(6, count=200, noise=0)
    group = np.zeros(len(features), int)
    group[:7] = 1  # 7 points of group 1 < min_samples 8, even if they sit inside a dense blob
    keys = np.asarray(jitted_group_dbscan(jnp.asarray(features), jnp.asarray(group), num_groups=2, eps=0.5,
                                   min_samples=8, max_points=0, subsets=jnp.zeros((1, 1), jnp.int32),
                                   scaled=jnp.zeros(1, jnp.int32)))
    assert np.all(keys[:7] == -1) and np.any(keys[7:] >= 0)


def test_subset_table_is_the_host_draw():
    table = subset_table(50, 20)
    assert table.shape == (30, 20)
    for count in (21, 35, 50):
        np.testing.assert_array_equal(
            table[count - 21], np.sort(np.random.default_rng(0).choice(count, 20, replace=False)))
    scaled = scaled_min_samples_table(50, 9, 20)
    assert [scaled[c] for c in (21, 36, 40, 50)] == [max(2, round(9 * 20 / c)) for c in (21, 36, 40, 50)]
