"""The planner: the grasp point's trajectory and the hand's orientation along an estimated joint psi.

GAMMA plans the grasp point's path from the estimated joint (revolute `R(u, theta)(p - q) + q`, prismatic
`p + delta u`, both from `gamma_jax.kinematics`), executes only its first H of L steps, refits psi to what the part
really did and replans from where the grasp point now is (receding horizon). This module holds the planning half:
- `plan_motion`: L steps from the current joint value to the goal, the hand turned with a revolute part;
- `plan_head`: the first H steps of a plan (what is executed before the next refit);
- `joint_progress`: the joint displacement under psi that takes a start point to where a point is now;
- `replan`: a new plan from the current grasp point, the progress so far measured under (the refit) psi;
- `displacement_as_length` / `length_as_displacement`: a revolute angle as the grasp point's arc length and back
  (to carry a goal across a change of joint type).
Everything is jitted, works under `vmap` (batches may mix joint types: dispatch is by `jnp.where`) and is
differentiable in psi. A STATIC estimate plans a grasp point that does not move.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp

from gamma_jax.kinematics import joint_trajectory, rodrigues, safe_norm, safe_normalize
from gamma_jax.manip.types import JointEstimate, Plan
from gamma_jax.types import JointType

__all__ = ["plan_motion", "plan_head", "joint_progress", "replan", "displacement_as_length",
           "length_as_displacement", "hand_rotations"]

_EPS = 1e-9


def hand_rotations(joint: JointEstimate, grasp_rotation: jax.Array, moved: jax.Array) -> jax.Array:
    """The hand's rotation (..., 3, 3) after the joint moved by `moved` (...): `R(u, moved) @ grasp_rotation` for a
    revolute joint (the hand turns with the door), `grasp_rotation` otherwise."""
    moved = jnp.asarray(moved, jnp.result_type(float))
    turn = rodrigues(joint.axis, moved)
    turn = jnp.where(joint.joint_type == JointType.REVOLUTE, turn, jnp.eye(3, dtype=turn.dtype))
    return turn @ jnp.asarray(grasp_rotation, turn.dtype)


@functools.partial(jax.jit, static_argnames=("num_steps",))
def plan_motion(joint: JointEstimate, grasp_point: jax.Array, grasp_rotation: jax.Array, start_value: jax.Array,
                goal_value: jax.Array, num_steps: int) -> Plan:
    """L = `num_steps` evenly spaced steps of the joint from `start_value` (where the grasp point now is) to
    `goal_value` (absolute joint values under psi: radians or lengths), the last step at the goal.

    `grasp_point` (3,) and `grasp_rotation` (3, 3, world-from-hand) are the grasp pose at `start_value`.
    """
    if num_steps < 1:
        raise ValueError(f"plan_motion: num_steps must be >= 1, got {num_steps}")
    grasp_point = jnp.asarray(grasp_point, jnp.result_type(float))
    start_value = jnp.asarray(start_value, grasp_point.dtype)
    fractions = jnp.arange(1, num_steps + 1, dtype=grasp_point.dtype) / num_steps
    moved = (jnp.asarray(goal_value, grasp_point.dtype) - start_value) * fractions
    points = joint_trajectory(joint.joint_type, grasp_point[None], joint.axis, joint.origin, moved)[:, 0]
    return Plan(joint=joint, points=points, rotations=hand_rotations(joint, grasp_rotation, moved),
                displacements=start_value + moved)


def plan_head(plan: Plan, horizon: int) -> Plan:
    """The first `horizon` (H) steps of a plan (all of it when H >= L): what runs before the next refit."""
    if horizon < 1:
        raise ValueError(f"plan_head: horizon must be >= 1, got {horizon}")
    return Plan(joint=plan.joint, points=plan.points[..., :horizon, :], rotations=plan.rotations[..., :horizon, :, :],
                displacements=plan.displacements[..., :horizon])


@jax.jit
def joint_progress(joint: JointEstimate, start_point: jax.Array, points: jax.Array) -> jax.Array:
    """The joint displacement (...) under psi from `start_point` (3,) to each of `points` (..., 3).

    Revolute: the signed angle (right hand about u, in (-pi, pi]) between the two points' offsets from the axis,
    taken perpendicular to it; 0 where either point lies on the axis. Prismatic: `(point - start) . u`. Static: 0.
    Points off psi's path get the displacement of their projection (angle about the axis, length along it).
    """
    points = jnp.asarray(points, jnp.result_type(float))
    start_point = jnp.asarray(start_point, points.dtype)
    u = safe_normalize(joint.axis).astype(points.dtype)
    sliding = jnp.sum((points - start_point) * u, axis=-1)

    def perpendicular(x):
        rel = x - joint.origin
        return rel - jnp.sum(rel * u, axis=-1, keepdims=True) * u

    a, b = perpendicular(start_point), perpendicular(points)
    ok = (safe_norm(a) > _EPS) & (safe_norm(b) > _EPS)
    sine = jnp.sum(jnp.cross(a, b) * u, axis=-1)
    cosine = jnp.sum(a * b, axis=-1)
    angle = jnp.where(ok, jnp.arctan2(jnp.where(ok, sine, 0.0), jnp.where(ok, cosine, 1.0)), 0.0)
    return jnp.where(joint.joint_type == JointType.REVOLUTE, angle,
                     jnp.where(joint.joint_type == JointType.PRISMATIC, sliding, 0.0))


@functools.partial(jax.jit, static_argnames=("num_steps",))
def replan(joint: JointEstimate, trial_start_point: jax.Array, current_point: jax.Array,
           current_rotation: jax.Array, goal_value: jax.Array, num_steps: int, start_value: jax.Array = 0.0) -> Plan:
    """A fresh L-step plan from where the grasp point is now toward `goal_value`, under (the refit) psi.

    The joint value now is `start_value` (the value at `trial_start_point`, where the trial's grasp point started)
    plus the progress under psi from there to `current_point`, so what remains is measured with the newest psi;
    the hand starts from `current_rotation` (the hand's actual rotation).
    """
    current_value = jnp.asarray(start_value, jnp.result_type(float)) + joint_progress(joint, trial_start_point,
                                                                                      current_point)
    return plan_motion(joint, current_point, current_rotation, current_value, goal_value, num_steps)


def _radius(joint: JointEstimate, point: jax.Array) -> jax.Array:
    """Distance of `point` (..., 3) from psi's axis line."""
    u = safe_normalize(joint.axis)
    rel = jnp.asarray(point, jnp.result_type(float)) - joint.origin
    return safe_norm(rel - jnp.sum(rel * u, axis=-1, keepdims=True) * u)


@jax.jit
def displacement_as_length(joint: JointEstimate, point: jax.Array, displacement: jax.Array) -> jax.Array:
    """The grasp point's path length for a joint displacement: `angle * radius` (revolute, radius of `point`
    about the axis), the displacement itself (prismatic), 0 (static)."""
    displacement = jnp.asarray(displacement, jnp.result_type(float))
    return jnp.where(joint.joint_type == JointType.REVOLUTE, displacement * _radius(joint, point),
                     jnp.where(joint.joint_type == JointType.PRISMATIC, displacement, 0.0))


@jax.jit
def length_as_displacement(joint: JointEstimate, point: jax.Array, length: jax.Array) -> jax.Array:
    """Inverse of `displacement_as_length`: `length / radius` (revolute; 0 for a point on the axis), the length
    itself (prismatic), 0 (static)."""
    length = jnp.asarray(length, jnp.result_type(float))
    radius = _radius(joint, point)
    ok = radius > _EPS
    angle = jnp.where(ok, length / jnp.where(ok, radius, 1.0), 0.0)
    return jnp.where(joint.joint_type == JointType.REVOLUTE, angle,
                     jnp.where(joint.joint_type == JointType.PRISMATIC, length, 0.0))
