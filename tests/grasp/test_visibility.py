"""Seen free space: the swept palm's occlusion on a wall of known depth, and the proposals' free-space test on the
bar-handle scene with a plate hiding the space beside one handle."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.grasp.proposals import grasp_palm_occlusion, propose, surface_cloud
from gamma_jax.grasp.visibility import palm_occlusion_jit, palm_samples, range_image
from tests.helpers.handles import CONFIG, handle_scene

TOL, BIN = 0.02, 0.005


def _wall(z: float = 1.0, half: float = 0.4, spacing: float = 0.004):
    g = np.arange(-half, half + 1e-9, spacing)
    x, y = np.meshgrid(g, g)
    return np.stack([x.ravel(), y.ravel(), np.full(x.size, z)], 1).astype(np.float32)


def _occlusion(points, position, approach, depth=0.02):
    approach = np.asarray(approach, float) / np.linalg.norm(approach)
    closing = np.cross(approach, [0.0, 1.0, 0.0]) if abs(approach[1]) < 0.9 else np.array([1.0, 0, 0])
    closing /= np.linalg.norm(closing)
    rotation = np.stack([closing, np.cross(approach, closing), approach], 1)[None].astype(np.float32)
    return float(palm_occlusion_jit(jnp.asarray(points), jnp.ones(len(points), bool), jnp.zeros(3),
                                    jnp.asarray(np.asarray(position, np.float32)[None]), jnp.asarray(rotation),
                                    jnp.full(1, depth, jnp.float32), CONFIG, sweep=CONFIG.approach_sweep,
                                    bin_size=BIN, tolerance=TOL)[0])


def test_range_image_keeps_the_nearest_depth_of_each_ray():
    near, far = _wall(1.0), _wall(1.5)
    image, frame = range_image(jnp.asarray(np.concatenate([far, near])), jnp.ones(2 * len(near), bool),
                               jnp.zeros(3), BIN)
    np.testing.assert_allclose(np.asarray(frame[2]), [0, 0, 1], atol=1e-6)  # the mean ray
    seen = np.asarray(image)[np.isfinite(np.asarray(image))]
    assert seen.size > 100 and np.allclose(seen, 1.0, atol=1e-5)  # the far wall is hidden everywhere


def test_a_palm_in_front_of_the_wall_is_seen_free_and_one_behind_it_is_occluded():
    wall = _wall(1.0)
    # the hand comes from the camera: its palm lies between the camera and the wall
    assert _occlusion(wall, [0.0, 0.0, 0.98], [0, 0, 1]) == 0.0
    # the same hand behind the wall, coming from farther away: the camera never saw that space
    assert _occlusion(wall, [0.0, 0.0, 1.3], [0, 0, -1]) == 1.0
    # a sideways approach along the wall's face, in front of it: free
    assert _occlusion(wall, [0.0, 0.0, 0.9], [1, 0, 0]) == 0.0
    # no points at all in those rays (beyond the wall's edge): unknown counts as free
    assert _occlusion(wall, [3.0, 0.0, 1.3], [0, 0, -1]) == 0.0


def test_palm_samples_fill_the_swept_palm_box():
    samples = np.asarray(palm_samples(CONFIG, jnp.array([0.02]), 0.15))[0]
    face = 0.02 - CONFIG.finger_length
    assert np.isclose(samples[:, 2].max(), face) and np.isclose(samples[:, 2].min(), face - CONFIG.palm_height - 0.15)
    assert np.isclose(np.abs(samples[:, 0]).max(), CONFIG.palm_width / 2)
    assert np.isclose(np.abs(samples[:, 1]).max(), CONFIG.palm_depth / 2)


def _plate_scene():
    """The handle scene and a plate between the camera and the panel, right of handle 1 (x >= -0.02): the space
    behind the plate, beside the handle, was never seen."""
    points, normals, labels = handle_scene()
    g = np.arange(-0.02, 0.3, 0.003)
    x, y = np.meshgrid(g, np.arange(-0.2, 0.2, 0.003))
    plate = np.stack([x.ravel(), y.ravel(), np.full(x.size, 0.35)], 1)
    hidden = (points[:, 0] / points[:, 2] * 0.35 >= -0.02)  # panel and handle points behind the plate
    points = np.concatenate([points[~hidden], plate]).astype(np.float32)
    labels = np.concatenate([labels[~hidden], np.full(len(plate), 3)])
    assert (labels == 1).sum() > 50  # handle 1 stays visible
    return points, labels


def test_the_free_space_test_drops_grasps_whose_palm_is_behind_a_seen_surface():
    points, labels = _plate_scene()
    strict = dataclasses.replace(CONFIG, max_palm_occlusion=0.2)
    key = jax.random.key(0)
    loose = propose(key, points, dataclasses.replace(CONFIG, max_palm_occlusion=1.0), part=1, labels=labels)
    kept = propose(key, points, strict, part=1, labels=labels)
    cloud = surface_cloud(points, CONFIG, part=1, labels=labels)

    def occlusion(proposals):
        valid = np.asarray(proposals.valid) & (np.asarray(proposals.kind) == 0)
        occ = np.asarray(grasp_palm_occlusion(cloud, proposals.position, proposals.rotation, proposals.depth, CONFIG))
        return occ[valid]

    before, after = occlusion(loose), occlusion(kept)
    assert (before > 0.2).sum() >= 3, "the plate should hide the swept palm of some grasps"
    assert after.size > 0 and np.all(after <= 0.2 + 1e-6)
    assert (before <= 0.2).sum() > 0
