"""Batches of clouds (`grasp.batch`): proposals and grasp scores from one program each give every trial what it
gets alone, padded batches included, and mismatched inputs are named."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from gamma_jax.grasp.affordance import grasp_scores
from gamma_jax.grasp.batch import grasp_scores_batch, propose_clouds, sample_batch, stack_clouds
from gamma_jax.grasp.features import example_inputs
from gamma_jax.grasp.proposals import ProposalError, sample, surface_cloud
from gamma_jax.grasp.scorer import ScorerConfig, init_scorer
from gamma_jax.types import JointType
from tests.helpers.handles import CONFIG, handle_scene


@pytest.fixture(scope="module")
def clouds():
    """Three handle scenes (7765-7786 points, all padded to 8192), each handle as the part, with their own keys."""
    rows = []
    for seed, part in ((0, 1), (1, 2), (2, 1)):
        points, _, labels = handle_scene(seed=seed)
        rows.append((points, labels == part, surface_cloud(points, CONFIG, part=part, labels=labels),
                     jax.random.key(seed + 10)))
    return rows


def test_a_batch_of_clouds_samples_what_each_cloud_samples_alone(clouds):
    keys, surfaces = [row[3] for row in clouds], [row[2] for row in clouds]
    batch = sample_batch(jax.numpy.stack(keys), stack_clouds(surfaces), CONFIG)
    for row, (key, cloud) in enumerate(zip(keys, surfaces)):
        alone = sample(key, cloud, CONFIG)
        got = jax.tree.map(lambda leaf: leaf[row], batch)
        assert int(np.asarray(alone.valid).sum()) > 0
        np.testing.assert_array_equal(np.asarray(got.valid), np.asarray(alone.valid))
        np.testing.assert_array_equal(np.asarray(got.contact_index), np.asarray(alone.contact_index))
        np.testing.assert_allclose(np.asarray(got.position), np.asarray(alone.position), atol=1e-5)
    small = surface_cloud(handle_scene()[0][:900], CONFIG)
    with pytest.raises(ProposalError, match="cloud 1 is padded to 1024 points, cloud 0 to 8192"):
        stack_clouds([surfaces[0], small])
    with pytest.raises(ProposalError, match=r"one key a cloud .* got keys \(2,\) for cloud points \(3, 8192, 3\)"):
        sample_batch(jax.numpy.stack(keys[:2]), stack_clouds(surfaces), CONFIG)


@dataclasses.dataclass
class _Part:  # the PartEstimate fields the scorer reads
    point_indices: np.ndarray
    feature: np.ndarray
    joint_type: int
    axis: np.ndarray
    origin: np.ndarray


@dataclasses.dataclass
class _Outputs:
    global_feature: np.ndarray


def test_a_batch_of_trials_scores_what_each_trial_scores_alone(clouds):
    """One local-feature call and one scorer call over three trials (padded to four) equal three single calls."""
    config = ScorerConfig.cpu()
    params = init_scorer(config, example_inputs(16, 8), jax.random.key(0))
    rng = np.random.default_rng(0)
    size = min(len(points) for points, *_ in clouds)  # one point count for the batch
    points, parts, outputs, proposals, ups = [], [], [], [], []
    for b, (cloud_points, mask, cloud, key) in enumerate(clouds):
        points.append(np.asarray(cloud_points[:size], np.float32))
        indices = np.flatnonzero(mask[:size])
        parts.append(_Part(indices, rng.normal(size=8).astype(np.float32),
                           int(JointType.REVOLUTE if b % 2 else JointType.PRISMATIC), np.array([0.0, 0.0, 1.0]),
                           np.array([0.1 * b, 0.0, 0.5])))
        outputs.append(_Outputs(rng.normal(size=16).astype(np.float32)))
        proposals.append(sample(key, cloud, CONFIG))
        ups.append(np.array([0.0, -1.0, 0.0]))
    batch = grasp_scores_batch((config, params), np.stack(points), outputs, parts, proposals, np.stack(ups),
                               "level", CONFIG, size=4)
    assert len(batch) == 3
    for b in range(3):
        alone = grasp_scores((config, params), points[b], outputs[b], parts[b], proposals[b], ups[b], "level", CONFIG)
        assert batch[b].shape == alone.shape == (proposals[b].num,)
        np.testing.assert_allclose(batch[b], alone, atol=1e-5)
        assert np.ptp(alone) > 1e-4  # the trials' inputs differ: a scorer that ignored them would pass the equality
    assert not np.allclose(batch[0], batch[1], atol=1e-4)
    with pytest.raises(ValueError, match="3 clouds, 2 outputs"):
        grasp_scores_batch((config, params), np.stack(points), outputs[:2], parts, proposals, np.stack(ups), "level",
                           CONFIG)


def test_device_normals_agree_with_the_host_estimate(clouds):
    """The brute-force device kNN + float32 eigh gives the cKDTree + float64 normals and variation, padding zeroed."""
    from gamma_jax.grasp.normals import estimate_normals, estimate_normals_device

    points = np.asarray(clouds[0][0], np.float64)
    host_normals, host_variation = estimate_normals(points, 16)
    size = -(-len(points) // 512) * 512
    padded = np.pad(points, ((0, size - len(points)), (0, 0)))
    valid = np.arange(size) < len(points)
    normals, variation = (np.asarray(a) for a in estimate_normals_device(
        jax.numpy.asarray(padded, jax.numpy.float32), jax.numpy.asarray(valid), jax.numpy.zeros(3), k=16))
    flat = host_variation < 0.01  # a normal means something away from edges and corners
    cosine = np.sum(normals[:len(points)] * host_normals, axis=1)
    assert flat.mean() > 0.5
    assert np.quantile(cosine[flat], 0.01) > np.cos(np.radians(2.0))
    assert np.mean(cosine > 0.0) > 0.995  # oriented toward the viewpoint, as the host orients them
    np.testing.assert_allclose(variation[:len(points)], host_variation, atol=2e-3)
    assert not normals[len(points):].any() and not variation[len(points):].any()


def test_a_device_batch_of_clouds_matches_the_host_path(clouds):
    """`propose_clouds` with device normals: the same surface clouds as the host builds (normals within a few
    degrees, the same masks and padding), proposals on the part, and errors named per cloud."""
    from gamma_jax.grasp.batch import surface_clouds_device
    from gamma_jax.grasp.normals import CloudError

    size = min(len(points) for points, *_ in clouds)
    points = np.stack([np.asarray(row[0][:size], np.float32) for row in clouds])
    masks = np.stack([row[1][:size] for row in clouds])
    device_config = dataclasses.replace(CONFIG, device_batch=True)
    stacked = surface_clouds_device(points, masks, device_config)
    for b in range(3):
        host = surface_cloud(points[b], CONFIG, part=masks[b])
        np.testing.assert_array_equal(np.asarray(stacked.valid[b]), np.asarray(host.valid))
        np.testing.assert_array_equal(np.asarray(stacked.part[b]), np.asarray(host.part))
        cosine = np.sum(np.asarray(stacked.normals[b]) * np.asarray(host.normals), axis=1)[np.asarray(host.valid)]
        assert np.median(cosine) > 0.999
    keys = [row[3] for row in clouds]
    device = propose_clouds(keys, points, masks, device_config, size=5)  # two copies of the last cloud, dropped
    unpadded = propose_clouds(keys, points, masks, device_config)
    host = propose_clouds(keys, points, masks, CONFIG, size=5)  # the host ignores the size: cloud by cloud
    assert len(device) == len(host) == 3
    for b in range(3):
        np.testing.assert_array_equal(np.asarray(device[b].contact_index), np.asarray(unpadded[b].contact_index))
        ours, theirs = np.asarray(device[b].valid), np.asarray(host[b].valid)
        assert ours.sum() > 0 and abs(int(ours.sum()) - int(theirs.sum())) <= max(3, theirs.sum() // 5)
        assert masks[b][np.asarray(device[b].contact_index)[ours, 0]].all()  # the seen contact is on the part
    empty = masks.copy()
    empty[1] = False
    with pytest.raises(ProposalError, match="cloud 1: the part selects no points"):
        surface_clouds_device(points, empty, device_config)
    bad = points.copy()
    bad[2, 5] = np.nan
    with pytest.raises(CloudError, match="cloud 2 has 1 of"):
        surface_clouds_device(bad, masks, device_config)
    with pytest.raises(ProposalError, match="2 keys for 3 clouds"):
        propose_clouds(keys[:2], points, masks, device_config)
    with pytest.raises(ProposalError, match="bool part masks"):
        propose_clouds(keys, points, masks.astype(np.int32), CONFIG)
