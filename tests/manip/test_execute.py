"""Receding-horizon execution in the native engine: from an estimate 15 deg and 10 cm off, the adaptive loop opens a
generated door to its goal (the refit pulls the axis onto the true hinge) while open-loop execution of the same
estimate falls short; both use the same grasp on the handle and the same budget of segments."""

import math
from types import SimpleNamespace

import numpy as np
import pytest

from gamma_jax.kinematics import rodrigues
from gamma_jax.manip.execute import ExecuteConfig, _contact_controls, execute, padded_size, quat_to_matrix
from gamma_jax.manip.tasks import TASKS, TrialSetup, outcome
from gamma_jax.manip.types import JointEstimate, stack
from gamma_jax.objects.mjcf import convert
from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
from gamma_jax.sim.primitives import Timing
from gamma_jax.sim.rollout import make_rollout
from tests.helpers.cabinets import door_object, handle_grasp

START, DELTA = 0.1, math.radians(45)


@pytest.mark.slow
@pytest.mark.parametrize("preset", ["cpu", "full_refit"])  # cpu: the refit of a quarter of the solves
def test_adaptive_execution_opens_the_door_open_loop_does_not(tmp_path, preset):
    gscene = build_gripper_scene(convert(door_object(), tmp_path / "door").xml_path, GripperConfig.cpu())
    centre, rotation, width, axis, anchor = handle_grasp(gscene)
    turn = np.asarray(rodrigues(axis, START))  # the handle where the door stands at START
    grasp, grasp_rotation = turn @ (centre - anchor) + anchor, turn @ rotation
    qpos = gscene.model.qpos0.copy()
    qpos[gscene.model.jnt_qposadr[gscene.scene.part_joints[0]]] = START
    wrong_axis = np.asarray(rodrigues(np.array([1.0, 0.0, 0.0]), math.radians(15))) @ axis
    wrong_one = JointEstimate.create("revolute", wrong_axis, anchor + np.array([0.0, 0.1, 0.0]))
    setup = TrialSetup(task=TASKS["pull-door"], part=0, delta=DELTA, start=START, goal=START + DELTA,
                       object_qpos=qpos)
    runs = {}
    with make_rollout(gscene, "native", nthread=2) as engine:
        for adaptive, copies in ((True, 3), (False, 1)):  # 3 copies: padded to 4 trials inside, cut back to 3
            rep = lambda x: np.repeat(np.asarray(x)[None], copies, axis=0)  # noqa: E731
            runs[adaptive] = execute(gscene, engine, rep(qpos), 0, stack([wrong_one] * copies), rep(grasp),
                                     rep(grasp_rotation), np.full(copies, width), np.zeros(copies, bool),
                                     np.full(copies, DELTA), getattr(ExecuteConfig, preset)(), adaptive=adaptive)
    adaptive, open_loop = runs[True], runs[False]
    assert adaptive.final_values.shape == (3,) and adaptive.part_values.shape[0] == 3
    assert adaptive.joints[-1].axis.shape == (3, 3) and adaptive.planned_points[0].shape[0] == 3
    np.testing.assert_allclose(adaptive.final_values, adaptive.final_values[0], atol=1e-9)  # independent trials
    assert adaptive.opening_after_contact[0] > 1e-3  # the hand holds the handle
    assert adaptive.opening_at_end.shape == (3,) and adaptive.opening_at_end[0] > 1e-3  # ... to the end
    assert adaptive.segment_values.shape == (3, ExecuteConfig().segments)
    assert adaptive.segment_values[0, -1] == adaptive.final_values[0]
    assert adaptive.segment_values[0, 0] < adaptive.segment_values[0, -1]  # the door opened segment by segment
    assert adaptive.contact_value.shape == (3,) and abs(adaptive.contact_value[0] - START) < 0.05  # closing the
    # hand on the handle barely moves the door
    assert outcome(float(adaptive.final_values[0]), setup).success
    assert not outcome(float(open_loop.final_values[0]), setup).success
    assert adaptive.final_values[0] > open_loop.final_values[0] + 0.1
    errors = [math.degrees(math.acos(min(1.0, abs(float(np.dot(np.asarray(j.axis[0]), axis))))))
              for j in adaptive.joints]
    assert errors[0] == pytest.approx(15.0, abs=1e-3) and errors[-1] < 3.0  # the refit found the hinge
    assert all(math.isclose(e, 15.0, abs_tol=1e-3) for e in
               [math.degrees(math.acos(min(1.0, abs(float(np.dot(np.asarray(j.axis[0]), axis))))))
                for j in open_loop.joints])  # open loop never refits
    assert adaptive.actual_points.shape == (3, 5 * ExecuteConfig().horizon, 3)
    assert adaptive.physics_steps == adaptive.control_steps * gscene.config.control_substeps


def test_quaternions_and_bad_configs():
    assert [padded_size(b) for b in (1, 2, 3, 5, 8, 9, 20)] == [1, 2, 4, 8, 8, 16, 24]
    np.testing.assert_allclose(quat_to_matrix(np.array([1.0, 0, 0, 0])), np.eye(3))
    half = math.sqrt(0.5)
    np.testing.assert_allclose(quat_to_matrix(np.array([half, 0, 0, half])),
                               [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)
    with pytest.raises(ValueError, match="horizon and segments"):
        ExecuteConfig(horizon=0)
    with pytest.raises(ValueError, match="push_approach_s"):
        ExecuteConfig(push_approach_s=0.0)
    with pytest.raises(ValueError, match="grasp_approach_s"):
        ExecuteConfig(grasp_approach_s=float("nan"))
    for bad in (0.0, -1.0, float("inf")):
        with pytest.raises(ValueError, match="push_touch_force"):
            ExecuteConfig(push_touch_force=bad)


def test_touch_steps_name_the_first_step_over_each_guard():
    from gamma_jax.manip.execute import _touch_steps

    touch = np.array([[0.0, 0.2, 0.7, 3.0], [0.0, 0.0, 0.0, 0.4], [5.0, 5.0, 5.0, 5.0]])
    np.testing.assert_array_equal(_touch_steps(touch, np.array([0.5, 0.5, np.inf])), [2, -1, -1])
    np.testing.assert_array_equal(_touch_steps(touch, None), [-1, -1, -1])


def test_a_slow_push_approach_keeps_the_grasps_pace():
    """With `push_approach_s` the push's approach is slower and ends at the same contact pose; the grasp in the same
    batch waits at its pre-grasp pose first, then moves as it did."""
    gscene = SimpleNamespace(config=GripperConfig.cpu())
    positions = np.array([[0.3, 0.0, 0.5], [0.3, 0.1, 0.5]])
    rotations = np.stack([np.eye(3), np.eye(3)])
    push = np.array([True, False])
    fast = np.asarray(_contact_controls(gscene, positions, rotations, np.array([0.0, 0.03]), push,
                                        ExecuteConfig(push_approach_s=None), Timing()))
    slow = np.asarray(_contact_controls(gscene, positions, rotations, np.array([0.0, 0.03]), push,
                                        ExecuteConfig(push_approach_s=1.25), Timing()))
    extra = slow.shape[1] - fast.shape[1]
    assert extra == Timing().steps(1.0, gscene.config)
    np.testing.assert_allclose(slow[1, extra:], fast[1])  # the grasp: the same controls after waiting
    np.testing.assert_allclose(slow[1, :extra], np.repeat(fast[1, :1], extra, axis=0))
    np.testing.assert_allclose(slow[0, -1], fast[0, -1])  # the push ends where it did
    step = lambda c: np.max(np.linalg.norm(np.diff(c[:, :3], axis=0), axis=1))  # noqa: E731
    assert step(slow[0]) < step(fast[0]) / 4  # ... five times slower
    both = np.asarray(_contact_controls(gscene, positions, rotations, np.array([0.0, 0.03]), push,
                                        ExecuteConfig(push_approach_s=1.25, grasp_approach_s=1.25), Timing()))
    assert both.shape == slow.shape and step(both[1]) < step(fast[1]) / 4  # a slow grasp approach too
    np.testing.assert_allclose(both[1, -1], fast[1, -1])
    only_grasps = np.asarray(_contact_controls(gscene, positions, rotations, np.array([0.03, 0.03]),
                                               np.array([False, False]), ExecuteConfig(push_approach_s=1.25), Timing()))
    assert only_grasps.shape[1] == fast.shape[1]  # no push in the batch: nobody waits


def test_back_pushes_stop_short_of_the_seen_point():
    from gamma_jax.eval.manipulation import approaches_from_behind
    from gamma_jax.manip.execute import push_depths

    config = ExecuteConfig(back_push_standoff=0.02)
    np.testing.assert_allclose(push_depths(np.array([True, True, False]), np.array([True, False, False]), config),
                               [-0.02, 0.0, 0.0])
    np.testing.assert_allclose(push_depths(np.array([True, False]), None, config), [0.0, 0.0])
    with pytest.raises(ValueError, match="one bool per trial"):
        push_depths(np.array([True, False]), np.array([True]), config)
    gscene = SimpleNamespace(config=GripperConfig.cpu())
    positions, rotations = np.array([[0.3, 0.0, 0.5]] * 2), np.stack([np.eye(3)] * 2)
    push = np.array([True, True])
    ctrl = np.asarray(_contact_controls(gscene, positions, rotations, np.zeros(2), push, config, Timing(),
                                        push_depths(push, np.array([True, False]), config)))
    np.testing.assert_allclose(ctrl[1, -1, :3] - ctrl[0, -1, :3], [0.0, 0.0, 0.02], atol=1e-6)  # 2 cm short (+z)
    camera = np.array([0.0, 0.0, 2.0])  # the hand approaches along +z, toward this camera: from behind
    assert approaches_from_behind(np.eye(3), positions[0], camera)
    assert not approaches_from_behind(np.eye(3), positions[0], -camera)
    with pytest.raises(ValueError, match="back_push_standoff"):
        ExecuteConfig(back_push_standoff=-0.01)


def test_a_guarded_push_stops_at_the_panel_and_grasps_are_not_guarded(tmp_path):
    """A push whose contact point lies 3 cm inside the door panel (as a back push's seen point lies a panel's
    thickness past the face it meets): unguarded its approach swings the open door by ~0.1 rad before the first
    segment; with `push_touch_force` it stops on touching (measured 0.02 rad). A grasp in the same batch is not
    guarded: its pads touch the handle, it closes and holds as before."""
    import mujoco

    gscene = build_gripper_scene(convert(door_object(), tmp_path / "door").xml_path, GripperConfig.cpu())
    model, data = gscene.model, mujoco.MjData(gscene.model)
    qpos = model.qpos0.copy()
    qpos[model.jnt_qposadr[gscene.scene.part_joints[0]]] = 0.6
    data.qpos[:] = qpos
    mujoco.mj_forward(model, data)
    panel = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "door__g0")
    frame = data.geom_xmat[panel].reshape(3, 3)
    approach = frame[:, 0]  # into the panel from its outer face
    contact = data.geom_xpos[panel] + frame @ np.array([-model.geom_size[panel][0] + 0.03, 0.1, 0.05])
    closing = np.cross(approach, [0.0, 0.0, 1.0])
    push_rotation = np.stack([closing, np.cross(approach, closing), approach], axis=1)
    centre, rotation, width, axis, anchor = handle_grasp(gscene)
    turn = np.asarray(rodrigues(axis, 0.6))
    grasp, grasp_rotation = turn @ (centre - anchor) + anchor, turn @ rotation
    joints = stack([JointEstimate.create("revolute", axis, anchor)] * 2)
    runs = {}
    with make_rollout(gscene, "native", nthread=2) as engine:
        for force in (None, 0.5):
            runs[force] = execute(gscene, engine, np.stack([qpos, qpos]), 0, joints, np.stack([contact, grasp]),
                                  np.stack([push_rotation, grasp_rotation]), np.array([0.0, width]),
                                  np.array([True, False]), np.array([-0.2, 0.2]),
                                  ExecuteConfig(segments=1, push_touch_force=force), adaptive=False)
    free, guarded = runs[None], runs[0.5]
    assert 0.6 - free.contact_value[0] > 0.07  # the approach swung the door
    assert 0.6 - guarded.contact_value[0] < 0.04
    assert guarded.touch_step[0] >= 0 and guarded.touch_step[1] == -1 and (free.touch_step == -1).all()
    assert guarded.opening_after_contact[1] > 1e-3 and abs(guarded.contact_value[1] - free.contact_value[1]) < 1e-6
