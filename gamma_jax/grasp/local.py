"""Local geometry of a grasp: what the cloud looks like in the hand's own frame, for the affordance scorer.

The paper's three features say where the grasp sits on the part and how the part moves; none says what the pads
will actually close on (a bar handle they wrap, a panel edge they pinch, a corner they may slip off). This feature
does: the cloud's points counted in a grid over the hand's closing region, in the hand frame of `grasp.types`
(x closing, y lateral, z approach; origin at the grasp centre, z measured from the fingertips), separately for the
part's points and every other point, as log(1 + count). Plus four scalars the sampler already knows: the fingertip
depth past the closing line (over the finger length), the two contact alignments and the swept palm's occlusion
(`grasp.visibility`). Lengths are metres: the hand has one size whatever the object's.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from gamma_jax.grasp.hand import hand_coordinates
from gamma_jax.grasp.visibility import palm_occlusion

GRID = (8, 4, 6)  # bins along closing x, lateral y, approach z
CELLS = GRID[0] * GRID[1] * GRID[2]
LOCAL_WIDTH = 2 * CELLS + 4  # part and other-point grids, then depth, two alignments, palm occlusion


def _grid_bounds(hand):
    """(low, high) of the grid in the hand frame, z relative to the fingertips."""
    half_x = hand.max_opening / 2 + hand.finger_thickness + 0.01
    low = jnp.array([-half_x, -0.03, -hand.finger_length - 0.02])
    high = jnp.array([half_x, 0.03, 0.03])
    return low, high


def _occupancy(x, y, z, part, valid, hand):
    """(2 * CELLS,) log(1 + count) of part / other points in the grid; coordinates of one pose (N,)."""
    low, high = _grid_bounds(hand)
    local = jnp.stack([x, y, z], -1)
    cell = jnp.floor((local - low) / (high - low) * jnp.array(GRID)).astype(jnp.int32)
    inside = valid & jnp.all((cell >= 0) & (cell < jnp.array(GRID)), axis=-1)
    flat = (cell[:, 0] * GRID[1] + cell[:, 1]) * GRID[2] + cell[:, 2] + jnp.where(part, 0, CELLS)
    counts = jnp.zeros(2 * CELLS + 1).at[jnp.where(inside, flat, 2 * CELLS)].add(1.0)[:-1]
    return jnp.log1p(counts)


@functools.partial(jax.jit, static_argnames="hand")
def local_feature(points, valid, part, viewpoint, position, rotation, depth, alignment, hand):
    """(K, LOCAL_WIDTH) local geometry of K grasps (`position`, `rotation`, `depth`, `alignment` as in
    `grasp.types.Proposals`) on a cloud `points` (N, 3) with masks `valid`, `part` (N,), seen from `viewpoint`;
    `hand` a ProposalConfig (dimensions and the free-space settings)."""
    x, y, z = hand_coordinates(points, position, rotation)  # (K, N) each, origin at the grasp centre
    z = z - depth[:, None]  # from the fingertips
    grids = jax.vmap(lambda a, b, c: _occupancy(a, b, c, part, valid, hand))(x, y, z)
    occlusion = palm_occlusion(points, valid, viewpoint, position, rotation, depth, hand, sweep=hand.approach_sweep,
                               bin_size=hand.free_space_bin, tolerance=hand.free_space_tolerance)
    scalars = jnp.stack([depth / hand.finger_length, alignment[:, 0], alignment[:, 1], occlusion], -1)
    return jnp.concatenate([grids, scalars], -1)


@functools.partial(jax.jit, static_argnames="hand")
def local_feature_batch(points, valid, part, viewpoint, position, rotation, depth, alignment, hand):
    """`local_feature` over a batch of B clouds and their K grasps (every argument with a leading B axis), one
    vmapped program: (B, K, LOCAL_WIDTH)."""
    return jax.vmap(lambda *args: local_feature(*args, hand=hand))(points, valid, part, viewpoint, position,
                                                                   rotation, depth, alignment)
