"""Synthetic labelled clouds: a door-and-drawer cabinet in shard format, and oracle network outputs from its labels."""

from __future__ import annotations

import numpy as np

from gamma_jax import kinematics
from gamma_jax.model.network import NetOutput
from gamma_jax.types import NUM_CLASSES, JointType


def panel(rng, count, x, y, z):
    """`count` points uniformly on an axis-aligned box region (a degenerate range gives a plane)."""
    return np.stack([rng.uniform(*x, count), rng.uniform(*y, count), rng.uniform(*z, count)], axis=1)


def synthetic_scene(num_points: int = 2048, seed: int = 0, door_angle_deg: float = 35.0, drawer_out: float = 0.15,
                    category: str = "cabinet") -> dict:
    """A shard-format sample in a camera frame (x right, y down, z forward): a static cabinet body, a door
    (revolute about a vertical hinge line at its left edge, swung toward the camera) and a drawer (prismatic,
    pulled toward the camera). Labels derived like gamma_jax.sim.labels (prismatic line through the centroid)."""
    rng = np.random.default_rng(seed)
    z0 = 1.2  # the cabinet's front plane
    n_door, n_drawer = num_points // 4, num_points // 4
    n_static = num_points - n_door - n_drawer
    body = np.concatenate([
        panel(rng, n_static // 3, (-0.32, -0.31), (-0.3, 0.3), (z0, z0 + 0.5)),  # left side
        panel(rng, n_static // 3, (0.31, 0.32), (-0.3, 0.3), (z0, z0 + 0.5)),  # right side
        panel(rng, n_static - 2 * (n_static // 3), (-0.32, 0.32), (-0.32, -0.31), (z0, z0 + 0.5)),  # top
    ])
    hinge = np.array([-0.3, 0.0, z0])
    door_axis = np.array([0.0, 1.0, 0.0])  # rotation about +y (down) by +angle swings the door's free edge to -z
    door_rest = panel(rng, n_door, (-0.3, 0.0), (-0.3, 0.3), (z0, z0 + 0.02))
    angle = np.radians(door_angle_deg)
    door = np.asarray(kinematics.revolute_trajectory(door_rest, door_axis, hinge, angle), np.float64)
    assert np.mean(door[:, 2]) < z0  # increasing the joint value opens the door toward the camera (-z)
    drawer_axis = np.array([0.0, 0.0, -1.0])
    drawer = np.concatenate([
        panel(rng, n_drawer // 2, (0.02, 0.3), (0.02, 0.3), (z0, z0 + 0.01)),  # front
        panel(rng, n_drawer - n_drawer // 2, (0.02, 0.3), (0.02, 0.03), (z0, z0 + 0.3)),  # top rim of the box
    ]) + drawer_out * drawer_axis
    points = np.concatenate([body, door, drawer])
    instance = np.concatenate([np.zeros(len(body), int), np.ones(n_door, int), np.full(n_drawer, 2)])
    part_type = np.array([JointType.REVOLUTE, JointType.PRISMATIC])
    part_axis = np.stack([door_axis, drawer_axis])
    drawer_centroid = drawer.mean(axis=0)
    part_origin = np.stack([hinge, drawer_centroid])
    offset = np.zeros_like(points)
    projection = np.zeros_like(points)
    direction = np.zeros_like(points)
    for k in (1, 2):
        mask = instance == k
        offset[mask] = points[mask].mean(axis=0) - points[mask]
        projection[mask] = np.asarray(kinematics.point_to_axis_projection(points[mask], part_axis[k - 1],
                                                                          part_origin[k - 1]))
        direction[mask] = part_axis[k - 1]
    cls = np.where(instance == 0, 0, part_type[np.maximum(instance - 1, 0)])
    rest = np.concatenate([body, door_rest, drawer - drawer_out * drawer_axis])
    return {
        "points": points.astype(np.float32), "cls": cls.astype(np.int8), "instance": instance.astype(np.int8),
        "offset": offset.astype(np.float32), "projection": projection.astype(np.float32),
        "direction": direction.astype(np.float32), "part_type": part_type.astype(np.int8),
        "part_axis": part_axis.astype(np.float32), "part_origin": part_origin.astype(np.float32),
        "diagonal": np.float64(np.linalg.norm(rest.max(0) - rest.min(0))), "category": np.array(category),
        "object": np.array(f"{category}_synthetic_{seed}"),
    }


def noisy_outputs(sample: dict, seed: int = 1, length_noise: float = 0.005, direction_noise: float = 0.05,
                  logit: float = 4.0):
    """Oracle outputs from the labels, plus Gaussian noise, as the network's NetOutput (no features)."""
    rng = np.random.default_rng(seed)
    n = len(sample["points"])
    logits = logit * np.eye(NUM_CLASSES)[sample["cls"].astype(int)] + rng.normal(0.0, 0.3, (n, NUM_CLASSES))
    moving = (sample["cls"] != 0)[:, None]
    noise = lambda scale: rng.normal(0.0, scale, (n, 3)) * moving
    return NetOutput(logits, sample["offset"] + noise(length_noise), sample["projection"] + noise(length_noise),
                     sample["direction"] + noise(direction_noise))
