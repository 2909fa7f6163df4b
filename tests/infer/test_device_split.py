"""The device split of chained clusters (gamma_jax.infer.split) against the host's `cluster.split_chained` with
DBSCAN-made children: the same labels, in the host's numbering, on blobs that DBSCAN chains (two and three parts, a
separate one beside them), with and without the subset mode; the cases do split (a check that cannot pass on
DBSCAN alone); and the whole device estimate equals the host's with `split_method="dbscan"`."""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gamma_jax.infer import InferConfig, estimate_articulation
from gamma_jax.infer.cluster import dbscan_labels
from gamma_jax.infer.dbscan import group_dbscan, scaled_min_samples_table, subset_table
from gamma_jax.infer.device import _cluster_ids
from gamma_jax.infer.split import max_children, split_order_keys
from tests.helpers.synthetic import noisy_outputs, synthetic_scene

EPS, MIN_SAMPLES, FRACTION, SEPARATION, EPS_FRACTION = 0.075, 10, 0.2, 0.1, 0.5


def chained_blobs(seed: int, count: int, gap: float, n: int = 720, sd: float = 0.012) -> np.ndarray:
    """`count` Gaussian blobs `gap` apart on a line (DBSCAN at EPS chains them) and one far blob."""
    rng = np.random.default_rng(seed)
    centres = [[i * gap, 0.0, 0.0] for i in range(count)] + [[0.7, 0.5, 0.0]]
    points = np.concatenate([rng.normal(c, sd, (n // len(centres), 3)) for c in centres])
    rng.shuffle(points)
    return points.astype(np.float32)


@functools.partial(jax.jit, static_argnames=("num_groups", "max_points"))
def _device_ids(points, group, subsets, scaled, *, num_groups: int, max_points: int):
    split = functools.partial(split_order_keys, fraction=FRACTION, separation=SEPARATION, eps=EPS_FRACTION * EPS)
    keys = group_dbscan(points, group, num_groups=num_groups, eps=EPS, min_samples=MIN_SAMPLES, max_points=max_points,
                        subsets=subsets, scaled=scaled, split=split, split_span=max_children(FRACTION))
    return _cluster_ids(keys, group, num_groups, 64, max_children(FRACTION))[0]


def device_labels(points: np.ndarray, max_points: int, groups: np.ndarray | None = None) -> np.ndarray:
    n = len(points)
    group = np.zeros(n, np.int32) if groups is None else groups
    subsets = subset_table(n, max_points) if max_points else np.zeros((1, 1), np.int32)
    scaled = scaled_min_samples_table(n, MIN_SAMPLES, max_points) if max_points else np.zeros(1, np.int32)
    return np.asarray(_device_ids(jnp.asarray(points), jnp.asarray(group), jnp.asarray(subsets), jnp.asarray(scaled),
                                  num_groups=int(group.max()) + 1, max_points=max_points))


def host_labels(points: np.ndarray, max_points: int, split: bool = True) -> np.ndarray:
    return dbscan_labels(points.astype(np.float64), EPS, MIN_SAMPLES, max_points, FRACTION if split else 0.0,
                         SEPARATION, "dbscan", EPS_FRACTION)


@pytest.mark.parametrize("max_points", [0, 300])
def test_device_split_equals_the_host_and_does_split(max_points):
    split_cases = three_way = 0
    for seed in range(6):
        for count in (2, 3):
            points = chained_blobs(seed, count, gap=0.10 + 0.01 * (seed % 3))
            host = host_labels(points, max_points)
            np.testing.assert_array_equal(device_labels(points, max_points), host)
            plain = host_labels(points, max_points, split=False)
            split_cases += host.max() > plain.max()
            three_way += host.max() - plain.max() >= 2
    assert split_cases >= 6 and three_way >= 1  # the cases exercise the split, not DBSCAN alone


def test_groups_number_their_split_children_after_their_own_clusters():
    """Two groups (the two moving classes): the host numbers group 0's parts (children last), then group 1's."""
    first, second = chained_blobs(0, 2, 0.12), chained_blobs(1, 2, 0.12) + np.float32([3.0, 0.0, 0.0])
    points = np.concatenate([first, second])
    groups = np.repeat(np.int32([0, 1]), [len(first), len(second)])
    labels = device_labels(points, 0, groups)
    a, b = host_labels(first, 0), host_labels(second, 0)
    assert a.max() == 2 and b.max() == 2  # each group: the chained pair split in two, and the far blob
    np.testing.assert_array_equal(labels[: len(first)], a)
    np.testing.assert_array_equal(labels[len(first):], np.where(b >= 0, b + a.max() + 1, -1))


def test_whole_device_estimate_equals_the_host_with_the_dbscan_split():
    scene = synthetic_scene(1024)
    config = InferConfig(split_method="dbscan", split_eps_fraction=0.6, split_separation=0.1)
    for outputs in (noisy_outputs(scene), noisy_outputs(scene, seed=3, length_noise=0.05)):
        host = estimate_articulation(scene["points"], outputs, config=config)
        device = estimate_articulation(scene["points"], outputs, config=dataclasses.replace(config, clusterer="jax"))
        assert host.parts, host.message
        assert len(device.parts) == len(host.parts)
        for ours, theirs in zip(device.parts, host.parts):
            assert ours.joint_type == theirs.joint_type
            np.testing.assert_array_equal(ours.point_indices, theirs.point_indices)
            np.testing.assert_allclose(ours.axis, theirs.axis, atol=1e-4)
            np.testing.assert_allclose(ours.origin, theirs.origin, atol=1e-4)


def test_split_settings_are_checked():
    assert InferConfig(clusterer="jax", split_method="dbscan").split_fraction == 0.2
    for bad in ({"split_method": "optics"}, {"split_eps_fraction": 0.0}, {"split_eps_fraction": 1.0},
                {"clusterer": "jax", "split_method": "hdbscan"}):
        with pytest.raises(ValueError):
            InferConfig(**bad)
