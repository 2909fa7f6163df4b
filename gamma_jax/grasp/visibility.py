"""Seen free space of a single view: is the hand's approach volume in front of what the camera saw, or behind it?

A partial cloud says two things: where surfaces are, and that the space between the camera and each of them is
empty. Behind a seen surface nothing is known, and a hidden part may sit there (in the demo cabinet an open drawer
hides under the drawer above it; the approach to a grasp below them passed through it, the fingers closed on the
hidden drawer, and the door never moved). The collision test of `grasp.proposals` checks the hand against the seen
points only; this module adds the other half: how much of the hand's palm, swept back along its approach, lies in
space the camera did not see as empty.

The cloud is binned by ray direction about the viewpoint (a forward axis from the cloud's mean ray, bins of
`bin_size` in tangent-plane units, about radians near the axis) into a range image holding each bin's nearest depth
along the forward axis, then the nearest of its 3 x 3 neighbourhood (a sparse cloud leaves holes). A hand sample is occluded when its bin holds a depth more than `tolerance` nearer than the
sample's own. Bins without points count as seen-empty (a sparse cloud must not reject everything). The fingers are
left out on purpose: a grasp wraps a panel whose far face is hidden, so the far finger is always behind a surface.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from gamma_jax.grasp.hand import orthonormal

EXTENT = 1.2  # tangent-plane half width of the range image: rays within ~50 deg of the forward axis


def view_frame(points, valid, viewpoint):
    """(3, 3) rows (e1, e2, forward) about the cloud's mean ray from `viewpoint`."""
    rays = jnp.where(valid[:, None], points - viewpoint, 0.0)
    forward = jnp.sum(rays, 0)
    forward = forward / jnp.maximum(jnp.linalg.norm(forward), 1e-12)
    e1, e2 = orthonormal(forward[None])
    return jnp.stack([e1[0], e2[0], forward])


def _project(points, viewpoint, frame, bins: int, bin_size: float):
    """Flat bin index (or -1 outside the image / behind the viewpoint) and forward depth of `points` (..., 3)."""
    local = (points - viewpoint) @ frame.T
    depth = local[..., 2]
    safe = jnp.where(depth > 1e-6, depth, 1.0)
    col = jnp.floor((local[..., 0] / safe + EXTENT) / bin_size).astype(jnp.int32)
    row = jnp.floor((local[..., 1] / safe + EXTENT) / bin_size).astype(jnp.int32)
    inside = (depth > 1e-6) & (col >= 0) & (col < bins) & (row >= 0) & (row < bins)
    return jnp.where(inside, row * bins + col, -1), depth


def range_image(points, valid, viewpoint, bin_size: float):
    """(bins * bins,) nearest forward depth per ray bin (inf where no point fell), and the view frame."""
    bins = int(round(2 * EXTENT / bin_size))
    frame = view_frame(points, valid, viewpoint)
    index, depth = _project(points, viewpoint, frame, bins, bin_size)
    index = jnp.where(valid & (index >= 0), index, bins * bins)  # an overflow bin, dropped below
    image = jnp.full(bins * bins + 1, jnp.inf).at[index].min(depth)[:-1].reshape(bins, bins)
    # each bin takes its 3 x 3 neighbourhood's nearest depth: fills the holes between a sparse cloud's rays (a
    # surface seen at a grazing angle or far away), at the cost of growing occluders by one bin
    image = jax.lax.reduce_window(image, jnp.inf, jax.lax.min, (3, 3), (1, 1), "SAME")
    return image.reshape(-1), frame


def palm_samples(hand, depth, sweep: float, per_axis: tuple[int, int, int] = (5, 3, 7)):
    """(..., S, 3) hand-frame points filling the palm box swept back by `sweep` (`grasp.hand.hand_boxes`' palm),
    for fingertips at `depth` (...)."""
    nx, ny, nz = per_axis
    depth = jnp.asarray(depth, jnp.float32)
    face = depth - hand.finger_length
    gx = jnp.linspace(-hand.palm_width / 2, hand.palm_width / 2, nx)
    gy = jnp.linspace(-hand.palm_depth / 2, hand.palm_depth / 2, ny)
    gz = jnp.linspace(0.0, 1.0, nz)
    x, y, t = jnp.meshgrid(gx, gy, gz, indexing="ij")
    x, y, t = x.reshape(-1), y.reshape(-1), t.reshape(-1)
    z = face[..., None] - t * (hand.palm_height + sweep)
    return jnp.stack(jnp.broadcast_arrays(x, y, z), -1)


def palm_occlusion(points, valid, viewpoint, position, rotation, depth, hand, *, sweep: float, bin_size: float,
                   tolerance: float):
    """(K,) fraction of each hand's swept palm lying behind a seen surface (more than `tolerance` beyond the
    nearest seen depth of its ray bin). `position` (K, 3) grasp centres, `rotation` (K, 3, 3) hand frames,
    `depth` (K,) fingertip depths, all in the cloud's frame; `hand` any object with the ProposalConfig hand fields."""
    image, frame = range_image(points, valid, viewpoint, bin_size)
    bins = int(round(2 * EXTENT / bin_size))
    local = palm_samples(hand, depth, sweep)  # (K, S, 3)
    world = position[:, None, :] + jnp.einsum("kij,ksj->ksi", rotation, local)
    index, sample_depth = _project(world, viewpoint, frame, bins, bin_size)
    seen = jnp.where(index >= 0, image[jnp.maximum(index, 0)], jnp.inf)
    return jnp.mean(sample_depth > seen + tolerance, axis=-1)


palm_occlusion_jit = jax.jit(palm_occlusion, static_argnames=("hand", "sweep", "bin_size", "tolerance"))
