"""The refit's MAP prior and its held-out check, apart from the loss they regularise (`manip.refit`).

- `prior_penalty`: a bounded (Geman-McClure) cost of psi's departure from the network's estimate psi_0 (axis angle,
  axis line offset, type change), weighted by `RefitConfig.prior_*`;
- `prior_strength`: that weight's 1/n decay with the number of tracked points (`prior_reference_points`);
- `path_residual` and `holdout_masks`: how well a psi explains the latest points it was not fitted to, which
  decides between fits.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax
import jax.numpy as jnp

from gamma_jax.kinematics import safe_norm, safe_normalize
from gamma_jax.manip.types import JointEstimate
from gamma_jax.types import JointType

if TYPE_CHECKING:
    from gamma_jax.manip.refit import RefitConfig

__all__ = ["prior_penalty", "prior_strength", "path_residual", "holdout_masks"]


def prior_strength(valid: jax.Array, config: RefitConfig) -> jax.Array:
    """The factor on the prior's weights for the points marked `valid`: 1, or with `prior_reference_points` = k,
    min(1, k / n): the paper's loss is a mean over the n points, so a prior worth a fixed share of a summed
    likelihood shrinks as 1/n: a long track outweighs a wrong estimate sooner than a short one does."""
    if config.prior_reference_points <= 0:
        return jnp.asarray(1.0, jnp.float32)
    count = jnp.maximum(jnp.sum(valid), 1).astype(jnp.float32)
    return jnp.minimum(1.0, config.prior_reference_points / count)


def prior_penalty(joint: JointEstimate, start: jax.Array, prior: JointEstimate, config: RefitConfig) -> jax.Array:
    """The MAP prior's term (length units) of psi (whose path starts at `start`) against the prior psi_0: bounded
    (Geman-McClure) costs `w d^2 / (d^2 + s^2)` of the axis angle (d = sin of it, sign-blind) and, revolute, of
    the distance of psi's axis line at the start's foot from psi_0's line; `prior_type_cost` when the types differ.
    Bounded: a departure costs at most w, so data that lower the mean residual by more than w override the prior
    at any distance, while small drifts (d < s) pay nearly quadratically."""
    u, u0 = safe_normalize(joint.axis), safe_normalize(prior.axis)
    sine_sq = jnp.maximum(1.0 - jnp.sum(u * u0) ** 2, 0.0)
    axis_term = config.prior_axis_weight * sine_sq / (sine_sq + config.prior_axis_scale ** 2)
    foot = joint.origin + jnp.sum((start - joint.origin) * u) * u
    rel = foot - prior.origin
    off_line = rel - jnp.sum(rel * u0) * u0
    distance_sq = jnp.sum(off_line * off_line)
    origin_term = config.prior_origin_weight * distance_sq / (distance_sq + config.prior_origin_scale ** 2)
    origin_term = jnp.where(joint.joint_type == JointType.REVOLUTE, origin_term, 0.0)
    return jnp.where(joint.joint_type == prior.joint_type, axis_term + origin_term, config.prior_type_cost)


def path_residual(joint: JointEstimate, start: jax.Array, points: jax.Array, mask: jax.Array) -> jax.Array:
    """Mean over `mask` of each point's distance to the whole path of `start` under psi (its circle or line;
    closed form, no assignment): how well psi explains points it may not have been fitted to."""
    u = safe_normalize(joint.axis)
    centre = joint.origin + jnp.sum((start - joint.origin) * u) * u
    rel = points - centre
    height = jnp.sum(rel * u, axis=-1)
    ring = safe_norm(rel - height[:, None] * u) - safe_norm(start - centre)
    circle = jnp.sqrt(height * height + ring * ring)
    offset = points - start
    line = safe_norm(offset - jnp.sum(offset * u, axis=-1, keepdims=True) * u)
    distance = jnp.where(joint.joint_type == JointType.REVOLUTE, circle, line)
    return jnp.sum(jnp.where(mask, distance, 0.0)) / jnp.maximum(jnp.sum(mask), 1)


def holdout_masks(valid: jax.Array, fraction: float) -> tuple[jax.Array, jax.Array]:
    """(early, held): of the n valid points (in buffer order), the latest ceil(fraction n) held out."""
    rank = jnp.cumsum(valid) - 1
    count = jnp.sum(valid)
    held = valid & (rank >= count - jnp.ceil(fraction * count).astype(rank.dtype))
    return valid & ~held, held
