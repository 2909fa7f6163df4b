"""Per-point labels, derived in one place from the ground-truth joints and the geom ids the rays hit.

For every point: class (0 static, 1 revolute, 2 prismatic), movable-part instance id (0 static, 1..K), offset to its
part's centroid (centroid of that part's *visible* points), projection vector to its part's joint axis, and the
part's oriented axis direction. Static points get zero vectors. Pure JAX: jit/vmap over samples.
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct

from gamma_jax import kinematics
from gamma_jax.types import JointType


@struct.dataclass
class PointLabels:
    cls: jax.Array  # (N,) int32: 0 static, 1 revolute, 2 prismatic
    instance: jax.Array  # (N,) int32: 0 static, k = 1..K movable part
    offset: jax.Array  # (N, 3) from the point to its part's visible centroid
    projection: jax.Array  # (N, 3) from the point to its foot on the part's joint axis
    direction: jax.Array  # (N, 3) the part's oriented joint axis


def geom_part_table(model: mujoco.MjModel, part_bodies: Sequence[int]) -> np.ndarray:
    """(ngeom,) part index per geom: k (1-based) if the geom's body is part k's body or below it, else 0.

    A knob on a door moves with the door, so it belongs to the door's part: the nearest part body up the tree wins.
    """
    body_part = np.zeros(model.nbody, dtype=np.int32)
    lookup = {int(b): k + 1 for k, b in enumerate(part_bodies)}
    for body in range(model.nbody):
        walk = body
        while walk > 0 and walk not in lookup:
            walk = int(model.body_parentid[walk])
        body_part[body] = lookup.get(walk, 0)
    return body_part[model.geom_bodyid]


def label_points(
    points: jax.Array,
    valid: jax.Array,
    geom: jax.Array,
    geom_part: jax.Array,
    part_type: jax.Array,
    part_axis: jax.Array,
    part_origin: jax.Array,
) -> PointLabels:
    """Labels for (N, 3) `points` hit on geoms `geom` (N,), masked by `valid` (N,).

    `geom_part` (ngeom,) maps geoms to parts (see `geom_part_table`); `part_type` (K,) holds 1/2 per part;
    `part_axis`/`part_origin` (K, 3) are each part's oriented axis and a point on it, in the points' frame and at
    the joint state the points were rendered in.
    """
    num_parts = part_type.shape[0]
    instance = jnp.where(valid & (geom >= 0), geom_part[jnp.clip(geom, 0)], 0).astype(jnp.int32)
    # Row 0 of every per-part table is the static "part": zero axis, type 0.
    types = jnp.concatenate([jnp.zeros((1,), jnp.int32), part_type.astype(jnp.int32)])
    axes = jnp.concatenate([jnp.zeros((1, 3), points.dtype), kinematics.safe_normalize(part_axis)])
    origins = jnp.concatenate([jnp.zeros((1, 3), points.dtype), part_origin.astype(points.dtype)])
    counts = jax.ops.segment_sum(valid.astype(points.dtype), instance, num_segments=num_parts + 1)
    sums = jax.ops.segment_sum(points * valid[:, None], instance, num_segments=num_parts + 1)
    centroids = sums / jnp.maximum(counts, 1.0)[:, None]
    moving = (instance > 0)[:, None]
    offset = jnp.where(moving, centroids[instance] - points, 0.0)
    # A prismatic joint has a direction but no line: its axis is taken through the part's visible centroid, so
    # p + v still collapses each part onto one line (what the clustering feature [p + v, p + o] relies on).
    line_points = jnp.where((types == int(JointType.PRISMATIC))[:, None], centroids, origins)
    foot = jax.vmap(lambda p, u, q: kinematics.point_to_axis_projection(p[None], u, q)[0])(
        points, axes[instance], line_points[instance]
    )
    projection = jnp.where(moving, foot, 0.0)
    direction = jnp.where(moving, axes[instance], 0.0)
    return PointLabels(
        cls=types[instance], instance=instance, offset=offset, projection=projection, direction=direction
    )
