"""The planner reproduces the joint kinematics, carries the hand along, batches over mixed types and replans."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gamma_jax.kinematics import prismatic_trajectory, revolute_trajectory, rodrigues
from gamma_jax.manip import planner
from gamma_jax.manip.plot import plot_refits, refit_errors
from gamma_jax.manip.types import JointEstimate, Plan, stack, unstack
from gamma_jax.types import JointType

DOOR = JointEstimate.create("revolute", [0.05, -0.1, 1.0], [0.2, -0.3, 0.5])
DRAWER = JointEstimate.create("prismatic", [-1.0, 0.2, 0.05], [0.0, 0.0, 0.4])
GRASP = np.array([0.25, 0.1, 0.8], np.float32)
HAND = np.asarray(rodrigues(np.array([1.0, 2.0, 3.0]), 0.7), np.float32)  # any rotation


def _distance_to_axis(points, joint):
    u = np.asarray(joint.axis)
    rel = np.asarray(points) - np.asarray(joint.origin)
    return np.linalg.norm(rel - (rel @ u)[..., None] * u, axis=-1)


def test_revolute_plan_follows_the_arc_and_turns_the_hand():
    plan = planner.plan_motion(DOOR, GRASP, HAND, 0.1, 0.1 + np.radians(30.0), num_steps=12)
    assert plan.points.shape == (12, 3) and plan.rotations.shape == (12, 3, 3) and plan.displacements.shape == (12,)
    assert plan.num_steps == 12
    np.testing.assert_allclose(_distance_to_axis(plan.points, DOOR), _distance_to_axis(GRASP, DOOR), atol=1e-6)
    np.testing.assert_allclose(float(plan.displacements[-1]), 0.1 + np.radians(30.0), rtol=1e-6)
    np.testing.assert_allclose(np.diff(np.asarray(plan.displacements)), np.radians(30.0) / 12, rtol=1e-4)
    goal = revolute_trajectory(GRASP[None], DOOR.axis, DOOR.origin, np.radians(30.0))[0]
    np.testing.assert_allclose(np.asarray(plan.points[-1]), np.asarray(goal), atol=1e-6)
    rotations = np.asarray(plan.rotations)
    np.testing.assert_allclose(rotations @ np.swapaxes(rotations, -1, -2), np.broadcast_to(np.eye(3), (12, 3, 3)),
                               atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(rotations), 1.0, atol=1e-5)
    # The hand turns with the door: its rotation relative to the start is R(u, theta).
    expected = np.asarray(rodrigues(DOOR.axis, np.radians(30.0))) @ HAND
    np.testing.assert_allclose(rotations[-1], expected, atol=1e-5)
    # The grasp point's offset from the hinge stays fixed in the hand's frame (the hand holds the handle).
    offsets = np.einsum("lji,lj->li", rotations, np.asarray(plan.points) - np.asarray(DOOR.origin))
    np.testing.assert_allclose(offsets - offsets[0], 0.0, atol=1e-5)


def test_prismatic_and_static_plans():
    plan = planner.plan_motion(DRAWER, GRASP, HAND, 0.0, -0.15, num_steps=5)
    u = np.asarray(DRAWER.axis)
    expected = np.asarray(prismatic_trajectory(GRASP[None], u, -0.15 * np.arange(1, 6) / 5))[:, 0]
    np.testing.assert_allclose(np.asarray(plan.points), expected, atol=1e-6)
    np.testing.assert_allclose(np.asarray(plan.rotations), np.broadcast_to(HAND, (5, 3, 3)), atol=1e-6)
    static = DRAWER.replace(joint_type=jnp.asarray(int(JointType.STATIC), jnp.int32))
    still = planner.plan_motion(static, GRASP, HAND, 0.0, 1.0, num_steps=4)
    np.testing.assert_allclose(np.asarray(still.points), np.broadcast_to(GRASP, (4, 3)), atol=0)


def test_vmap_over_mixed_types_equals_one_by_one():
    joints = stack([DOOR, DRAWER])
    points = jnp.stack([jnp.asarray(GRASP), jnp.asarray(GRASP) + 0.1])
    rotations = jnp.stack([jnp.asarray(HAND), jnp.eye(3)])
    goals = jnp.asarray([0.5, 0.12])
    batched = jax.vmap(lambda j, p, r, g: planner.plan_motion(j, p, r, 0.0, g, 8))(joints, points, rotations, goals)
    for i, joint in enumerate(unstack(joints)):
        one = planner.plan_motion(joint, points[i], rotations[i], 0.0, goals[i], num_steps=8)
        for a, b in zip(jax.tree.leaves(one), jax.tree.leaves(jax.tree.map(lambda x: x[i], batched))):
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), atol=1e-6)


def test_head_progress_and_replan():
    plan = planner.plan_motion(DOOR, GRASP, HAND, 0.0, np.radians(40.0), num_steps=10)
    head = planner.plan_head(plan, 4)
    assert isinstance(head, Plan) and head.num_steps == 4
    np.testing.assert_array_equal(np.asarray(head.points), np.asarray(plan.points[:4]))
    np.testing.assert_array_equal(np.asarray(head.displacements), np.asarray(plan.displacements[:4]))
    assert planner.plan_head(plan, 50).num_steps == 10
    with pytest.raises(ValueError, match="horizon"):
        planner.plan_head(plan, 0)
    # The progress under psi inverts the plan, for both moving types.
    np.testing.assert_allclose(np.asarray(planner.joint_progress(DOOR, GRASP, plan.points)),
                               np.asarray(plan.displacements), atol=1e-5)
    slide = planner.plan_motion(DRAWER, GRASP, HAND, 0.0, 0.2, num_steps=4)
    np.testing.assert_allclose(np.asarray(planner.joint_progress(DRAWER, GRASP, slide.points)),
                               np.asarray(slide.displacements), atol=1e-6)
    # Replanning after the head was executed: continues from the head's end and still ends at the goal.
    again = planner.replan(DOOR, GRASP, head.points[-1], head.rotations[-1], np.radians(40.0), num_steps=6)
    np.testing.assert_allclose(np.asarray(again.points), np.asarray(plan.points[4:]), atol=1e-5)
    np.testing.assert_allclose(np.asarray(again.rotations), np.asarray(plan.rotations[4:]), atol=1e-5)
    np.testing.assert_allclose(np.asarray(again.displacements), np.asarray(plan.displacements[4:]), atol=1e-5)


def test_lengths_and_displacements_convert_both_ways():
    radius = float(_distance_to_axis(GRASP, DOOR))
    assert float(planner.displacement_as_length(DOOR, GRASP, 0.5)) == pytest.approx(0.5 * radius, rel=1e-5)
    assert float(planner.length_as_displacement(DOOR, GRASP, 0.5 * radius)) == pytest.approx(0.5, rel=1e-5)
    assert float(planner.length_as_displacement(DRAWER, GRASP, 0.1)) == pytest.approx(0.1)
    on_axis = np.asarray(DOOR.origin)
    assert float(planner.length_as_displacement(DOOR, on_axis, 0.1)) == 0.0  # no radius: no angle, no NaN


def test_refit_figure(tmp_path):
    true = DOOR
    actual = np.asarray(revolute_trajectory(GRASP[None], true.axis, true.origin, np.radians(np.linspace(0, 30, 16))))
    estimates = [JointEstimate.create("revolute", axis, true.origin)
                 for axis in ([0.4, -0.1, 1.0], [0.15, -0.1, 1.0], np.asarray(true.axis))]
    plans = [planner.plan_motion(j, GRASP, HAND, 0.0, np.radians(40.0), num_steps=20) for j in estimates]
    axis_err, origin_err = refit_errors(plans, true)
    assert axis_err[0] > axis_err[1] > axis_err[2] and axis_err[2] < 1e-3
    assert origin_err[2] < 1e-5
    out = plot_refits(plans, actual[:, 0], true, tmp_path / "refits.png", title="door")
    assert out.exists() and out.stat().st_size > 10_000
    with pytest.raises(ValueError, match="at least one Plan"):
        plot_refits([], actual[:, 0], true, tmp_path / "none.png")
