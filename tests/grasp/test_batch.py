"""Batches of clouds (`grasp.batch`): proposals and grasp scores from one program each give every trial what it
gets alone, padded batches included, and mismatched inputs are named."""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
import pytest

from gamma_jax.grasp.affordance import grasp_scores
from gamma_jax.grasp.batch import grasp_scores_batch, propose_batch, sample_batch, stack_clouds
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
    padded = propose_batch(keys, surfaces, CONFIG, size=5)  # two copies of the last cloud ride along, dropped
    assert len(padded) == 3
    for row, (key, cloud) in enumerate(zip(keys, surfaces)):
        alone = sample(key, cloud, CONFIG)
        assert int(np.asarray(alone.valid).sum()) > 0
        for got in (jax.tree.map(lambda leaf: leaf[row], batch), padded[row]):
            np.testing.assert_array_equal(np.asarray(got.valid), np.asarray(alone.valid))
            np.testing.assert_array_equal(np.asarray(got.contact_index), np.asarray(alone.contact_index))
            np.testing.assert_allclose(np.asarray(got.position), np.asarray(alone.position), atol=1e-5)
    small = surface_cloud(handle_scene()[0][:900], CONFIG)
    with pytest.raises(ProposalError, match="cloud 1 is padded to 1024 points, cloud 0 to 8192"):
        stack_clouds([surfaces[0], small])
    with pytest.raises(ProposalError, match=r"one key a cloud .* got keys \(2,\) for cloud points \(3, 8192, 3\)"):
        sample_batch(jax.numpy.stack(keys[:2]), stack_clouds(surfaces), CONFIG)
    with pytest.raises(ProposalError, match="2 keys for 3 clouds"):
        propose_batch(keys[:2], surfaces, CONFIG)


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
