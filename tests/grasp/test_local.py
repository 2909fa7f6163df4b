"""The scorer's local-geometry feature on the bar-handle scene: the pads' region holds the grasped handle's points,
the scalars are the proposal's own, and moving the hand away empties the grid."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.grasp.local import CELLS, GRID, LOCAL_WIDTH, local_feature
from gamma_jax.grasp.proposals import propose
from tests.helpers.handles import CONFIG, handle_scene


def _feature(points, labels, proposals, shift=0.0):
    valid = np.asarray(proposals.valid) & (np.asarray(proposals.kind) == 0)
    pick = lambda a: jnp.asarray(np.asarray(a)[valid])  # noqa: E731
    position = pick(proposals.position) + shift
    return np.asarray(local_feature(jnp.asarray(points, jnp.float32), jnp.ones(len(points), bool),
                                    jnp.asarray(labels == 1), jnp.zeros(3), position, pick(proposals.rotation),
                                    pick(proposals.depth), pick(proposals.alignment), CONFIG)), valid


def test_local_feature_sees_the_grasped_handle_between_the_pads():
    points, _, labels = handle_scene()
    proposals = propose(jax.random.key(0), points, CONFIG, part=1, labels=labels)
    feature, valid = _feature(points, labels, proposals)
    assert feature.shape == (valid.sum(), LOCAL_WIDTH) and valid.sum() > 5
    part_grid = feature[:, :CELLS].reshape(-1, *GRID)
    # the handle lies between the pads: the central closing-axis bins, at and just behind the fingertips
    centre = part_grid[:, GRID[0] // 2 - 1:GRID[0] // 2 + 1].sum(axis=(1, 2, 3))
    assert np.all(centre > 0)
    depth, align0, align1, occlusion = feature[:, -4:].T
    np.testing.assert_allclose(depth, np.asarray(proposals.depth)[valid] / CONFIG.finger_length, rtol=1e-5)
    np.testing.assert_allclose(align0, np.asarray(proposals.alignment)[valid, 0], rtol=1e-5)
    np.testing.assert_allclose(align1, np.asarray(proposals.alignment)[valid, 1], rtol=1e-5)
    assert np.all((occlusion >= 0) & (occlusion <= CONFIG.max_palm_occlusion))
    # the same hands a metre to the side: nothing in their grids
    far, _ = _feature(points, labels, proposals, shift=jnp.array([1.0, 0.0, 0.0]))
    assert np.all(far[:, :2 * CELLS] == 0)
