"""The parallel-jaw hand as three boxes in its own frame, for collision checks against a cloud and for drawing.

Hand frame (as `gamma_jax.grasp.types`): x closing, y lateral, z approach (hand -> object), origin at the grasp
centre. With the pads' inner faces `opening` apart and the fingertips at z = `depth`:
- finger 0 (the contact-0 side) spans x in [-opening/2 - finger_thickness, -opening/2], finger 1 the mirror image,
  both |y| <= pad_width/2 and z in [depth - finger_length, depth];
- the palm spans |x| <= palm_width/2, |y| <= palm_depth/2, z in [depth - finger_length - palm_height,
  depth - finger_length].
`sweep` extends every box back along -z: the volume the hand passes through on its approach from the pre-grasp.
The dimensions come from any object with the `ProposalConfig` hand fields (max_opening, finger_length, ...).
"""

from __future__ import annotations

import jax.numpy as jnp


def hand_boxes(hand, opening, depth, sweep: float = 0.0):
    """Centres and half extents, each (..., 3, 3), of [finger 0, finger 1, palm] in the hand frame."""
    opening, depth = jnp.broadcast_arrays(jnp.asarray(opening, jnp.float32), jnp.asarray(depth, jnp.float32))
    finger_x = opening / 2 + hand.finger_thickness / 2
    finger_z = depth - (hand.finger_length + sweep) / 2
    palm_z = depth - hand.finger_length - (hand.palm_height + sweep) / 2
    zero = jnp.zeros_like(opening)
    centres = jnp.stack([jnp.stack([-finger_x, zero, finger_z], -1), jnp.stack([finger_x, zero, finger_z], -1),
                         jnp.stack([zero, zero, palm_z], -1)], -2)
    finger_half = jnp.array([hand.finger_thickness / 2, hand.pad_width / 2, (hand.finger_length + sweep) / 2])
    palm_half = jnp.array([hand.palm_width / 2, hand.palm_depth / 2, (hand.palm_height + sweep) / 2])
    halves = jnp.broadcast_to(jnp.stack([finger_half, finger_half, palm_half]), centres.shape)
    return centres, halves


def points_in_boxes(local, centres, halves, margin: float = 0.0):
    """(..., N) bool: hand-frame points `local` (..., N, 3) inside any box (..., B, 3), each grown by `margin`.
    The general form (tests, plots); the samplers use `inside_hand`, its fused coordinate-wise twin."""
    inside = jnp.abs(local[..., :, None, :] - centres[..., None, :, :]) <= halves[..., None, :, :] + margin
    return jnp.any(jnp.all(inside, -1), -1)


def inside_hand(x, y, z, opening: float, depth, sweep: float, hand, margin: float):
    """Bool mask of hand-frame coordinates (broadcastable arrays) inside the boxes of `hand_boxes`, grown by
    `margin`. Written coordinate by coordinate: XLA fuses it into one loop, 40x faster on the CPU than
    `points_in_boxes` (512 poses x 10240 points: 45 ms against 1.76 s)."""
    half, ax = opening / 2, jnp.abs(x)
    palm_face = depth - hand.finger_length
    finger = ((z <= depth + margin) & (z >= palm_face - sweep - margin) & (jnp.abs(y) <= hand.pad_width / 2 + margin)
              & (ax >= half - margin) & (ax <= half + hand.finger_thickness + margin))
    palm = ((z <= palm_face + margin) & (z >= palm_face - hand.palm_height - sweep - margin)
            & (jnp.abs(y) <= hand.palm_depth / 2 + margin) & (ax <= hand.palm_width / 2 + margin))
    return finger | palm


def hand_coordinates(points, origins, frames):
    """x, y, z, each (C, N), of `points` (N, 3) in C hand frames (`origins` (C, 3), `frames` (C, 3, 3) columns)."""
    local = jnp.einsum("nd,cdk->cnk", points, frames) - jnp.einsum("cd,cdk->ck", origins, frames)[:, None]
    return local[..., 0], local[..., 1], local[..., 2]


def hand_outline(hand, opening, depth, stem: float = 0.05):
    """(5, 2, 3) line segments of the hand in its frame, for drawing: the palm bar, the two fingers, the stem
    behind the palm (length `stem`) and a short tick along +y showing the lateral axis."""
    opening, depth = float(opening), float(depth)
    palm_z = depth - hand.finger_length
    half = opening / 2
    return jnp.array([
        [[-half, 0, palm_z], [half, 0, palm_z]],
        [[-half, 0, palm_z], [-half, 0, depth]],
        [[half, 0, palm_z], [half, 0, depth]],
        [[0, 0, palm_z], [0, 0, palm_z - stem]],
        [[0, 0, palm_z], [0, hand.pad_width, palm_z]],
    ])


def orthonormal(d):
    """Two unit vectors e1, e2 completing unit vectors `d` (M, 3) to right-handed frames (e1, e2, d)."""
    ref = jnp.where(jnp.abs(d[:, :1]) < 0.9, jnp.array([1.0, 0, 0]), jnp.array([0, 1.0, 0]))
    e1 = jnp.cross(d, ref)
    e1 = e1 / jnp.linalg.norm(e1, axis=-1, keepdims=True)
    return e1, jnp.cross(d, e1)


def unit(v, eps: float = 1e-12):
    return v / jnp.maximum(jnp.linalg.norm(v, axis=-1, keepdims=True), eps)

