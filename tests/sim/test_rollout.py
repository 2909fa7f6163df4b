"""Grasp-and-pull trials on a generated drawer (and a door) in both engines; slips; input checks.

The objects are built with the procedural builder (boxes only) so the scenes are tiny: 10 object boxes, 3 hand boxes.
The grasp pose is derived from the handle's geometry as a proposal would be: the part geom furthest along the
opening direction is the bar; approach = into the front, closing axis = the bar's thinnest axis across it.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gamma_jax.objects.mjcf import convert
from gamma_jax.sim import primitives
from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
from gamma_jax.sim.rollout import Trajectory, initial_state, make_rollout
from tests.helpers.cabinets import door_object, drawer_object, handle_grasp

PULL = 0.12  # m
SPEED = 0.2  # m/s
SHORT = primitives.Timing(settle=0.02, approach=0.2, close=0.2, hold=0.06)


@pytest.fixture(scope="module")
def drawer(tmp_path_factory):
    result = convert(drawer_object(), tmp_path_factory.mktemp("drawer_mjcf"))
    return build_gripper_scene(result.xml_path, GripperConfig.cpu())


@pytest.fixture(scope="module")
def native(drawer):
    with make_rollout(drawer, "native", nthread=2) as engine:
        yield engine


def pull_trial(gscene, distance=PULL, *, close=True, lift=0.0, timing=primitives.Timing()):
    """(qpos, qvel, controls, n_grasp) of grasping the drawer handle (raised by `lift`) and pulling along the
    true slide axis by `distance`; `close=False` keeps the fingers at the approach opening throughout."""
    config = gscene.config
    centre, rotation, width, axis, _ = handle_grasp(gscene)
    centre = centre + np.array([0, 0, lift])
    count = 8
    path = np.asarray(primitives.linear_path(centre, axis, distance, count))
    steps = timing.steps(distance / SPEED, config)
    ctrl = np.array(primitives.grasp_follow_release(centre, rotation, width, path, np.broadcast_to(rotation, (count, 3, 3)),
                                                    config, steps, timing, release=False))
    if not close:
        ctrl[:, 6] = primitives.approach_opening(width, config, timing)
    hand = np.asarray(primitives.start_qpos(centre, rotation, width, config, timing))
    qpos, qvel = initial_state(gscene, hand[None], part_values=[0.0])
    return qpos, qvel, ctrl, primitives.grasp_steps(config, timing)


def test_native_grasp_and_pull_opens_the_drawer(drawer, native):
    qpos, qvel, ctrl, n_grasp = pull_trial(drawer)
    traj = native(qpos, qvel, ctrl)
    assert isinstance(traj, Trajectory)
    assert traj.part_values.shape == (1, len(ctrl), 1) and traj.grasp_pos.shape == (1, len(ctrl), 3)
    opening = traj.opening[0]
    assert opening[n_grasp - 1] > 1e-3 and opening[-1] > 1e-3  # closed on the 12 mm bar, not on nothing
    assert abs(traj.part_values[0, n_grasp - 1, 0]) < 2e-3  # the approach did not push the drawer
    assert traj.part_values[0, -1, 0] >= 0.6 * PULL
    moved = traj.grasp_pos[0, -1] - traj.grasp_pos[0, n_grasp - 1]
    assert moved @ np.array([-1.0, 0, 0]) >= 0.6 * PULL  # the grasp point travelled with the drawer
    np.testing.assert_allclose(np.linalg.norm(traj.grasp_quat[0], axis=-1), 1.0, atol=1e-6)
    np.testing.assert_allclose(traj.qpos[0, drawer.scene.model.jnt_qposadr[drawer.scene.part_joints[0]]],
                               traj.part_values[0, -1, 0], atol=2e-3)


def test_pulling_with_open_fingers_does_not_move_the_drawer(drawer, native):
    qpos, qvel, ctrl, _ = pull_trial(drawer, close=False)
    traj = native(qpos, qvel, ctrl)
    assert traj.part_values[0, -1, 0] < 0.01
    assert traj.opening[0, -1] > 0.03  # still open: the fingers slid off the bar


def test_closing_on_nothing_does_not_move_the_drawer(drawer, native):
    qpos, qvel, ctrl, n_grasp = pull_trial(drawer, lift=0.06)  # 6 cm above the bar, in the air in front
    traj = native(qpos, qvel, ctrl)
    assert traj.opening[0, n_grasp - 1] < 1e-3 and traj.opening[0, -1] < 1e-3
    assert traj.part_values[0, -1, 0] < 0.01


def test_native_batch_runs_trials_independently(drawer, native):
    qpos, qvel, grip, _ = pull_trial(drawer)
    _, _, loose, _ = pull_trial(drawer, close=False)
    traj = native(np.repeat(qpos, 3, 0), np.repeat(qvel, 3, 0), np.stack([grip, loose, grip]))
    single = native(qpos, qvel, grip)
    np.testing.assert_allclose(traj.part_values[0], single.part_values[0], atol=1e-9)
    np.testing.assert_allclose(traj.part_values[2], single.part_values[0], atol=1e-9)
    assert traj.part_values[1, -1, 0] < 0.01 < traj.part_values[0, -1, 0]


def test_continuing_from_the_final_state(drawer, native):
    """Two segments chained through Trajectory.qpos/qvel match one run (receding-horizon use), to warm-start
    tolerance (the solver's warm start is not carried over)."""
    qpos, qvel, ctrl, n_grasp = pull_trial(drawer)
    whole = native(qpos, qvel, ctrl)
    first = native(qpos, qvel, ctrl[:n_grasp + 10])
    second = native(first.qpos, first.qvel, ctrl[n_grasp + 10:])
    assert abs(second.part_values[0, -1, 0] - whole.part_values[0, -1, 0]) < 2e-3


def test_physics_state_layout(drawer, native):
    rng = np.random.default_rng(0)
    qpos, qvel = rng.normal(size=(2, drawer.model.nq)), rng.normal(size=(2, drawer.model.nv))
    states = native.initial_physics_state(qpos, qvel)
    data = mujoco.MjData(drawer.model)
    mujoco.mj_setState(drawer.model, data, states[1], mujoco.mjtState.mjSTATE_FULLPHYSICS)
    np.testing.assert_array_equal(data.qpos, qpos[1])
    np.testing.assert_array_equal(data.qvel, qvel[1])


def test_bad_inputs(drawer, native):
    qpos, qvel, ctrl, _ = pull_trial(drawer)
    with pytest.raises(ValueError, match="qpos"):
        native(qpos[:, :-1], qvel, ctrl)
    with pytest.raises(ValueError, match="controls"):
        native(qpos, qvel, ctrl[:, :6])
    with pytest.raises(ValueError, match="controls"):
        native(qpos, qvel, np.full_like(ctrl, np.nan))
    with pytest.raises(ValueError, match="part_values"):
        initial_state(drawer, qpos[:, drawer.hand_qpos], part_values=[0.5])
    with pytest.raises(ValueError, match="engine"):
        make_rollout(drawer, "physx")


OPEN, DEEP = 0.15, 0.04  # the drawer stands open by 15 cm; the push aims its fingertips 4 cm into the front
SLOW = primitives.Timing(settle=0.02, approach=1.25, close=0.2, hold=0.06)  # a push's approach (ExecuteConfig)


def push_trial(gscene, timing=SLOW):
    """(qpos, qvel, controls, contact) of a closed hand pushing the open drawer's front 8 cm above the bar, its
    fingertips aimed DEEP past the face."""
    from gamma_jax.manip.execute import push_contact_controls, push_tcp

    model, data = gscene.model, mujoco.MjData(gscene.model)
    qpos, qvel = initial_state(gscene, np.zeros((1, 8)), part_values=[OPEN])
    data.qpos[:] = qpos[0]
    mujoco.mj_forward(model, data)
    front = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "drawer__g0")
    contact = data.geom_xpos[front] + np.array([-model.geom_size[front][0], 0.0, 0.08])
    rotation = np.array([[0.0, 0, 1], [1, 0, 0], [0, 1, 0]])  # closing +y, approach +x: into the front
    ctrl = np.asarray(push_contact_controls(contact, rotation, gscene, DEEP, timing))
    hand = np.array(primitives.start_qpos(np.asarray(push_tcp(contact, rotation, gscene, DEEP)), rotation, 0.0,
                                          gscene.config, timing))
    hand[6:] = 0.0
    qpos[:, gscene.hand_qpos] = hand
    return qpos, qvel, ctrl, contact


def test_a_guarded_push_stops_where_it_touches(drawer, native):
    """Open loop the closed hand drives the drawer in by the 4 cm its aim lies past the face (measured 4.1 cm);
    guarded (0.5 N) it stops on touching: the drawer moves under 1.2 cm (measured 0.76 cm: the 1.25 s approach's
    impact; a 0.2 s approach kicks it 7 cm, guarded or not), the run equals open loop up to the touch, and an unreached guard
    (inf, or a batch-mate's) changes nothing."""
    qpos, qvel, ctrl, contact = push_trial(drawer)
    free = native(qpos, qvel, ctrl)
    guarded = native(qpos, qvel, ctrl, guard=np.array([0.5]))
    touched = int(np.argmax(guarded.touch[0] > 0.5))
    assert guarded.touch[0, touched] > 0.5 and (guarded.touch[0, :touched] <= 0.5).all()
    assert OPEN - free.part_values[0, -1, 0] > 0.03  # pushed in by most of the 4 cm
    assert OPEN - guarded.part_values[0, -1, 0] < 0.012
    np.testing.assert_array_equal(guarded.part_values[0, :touched + 1], free.part_values[0, :touched + 1])
    tip = guarded.grasp_pos[0, -1] + (drawer.config.finger_length - drawer.config.tcp_depth) * np.array([1.0, 0, 0])
    assert abs(tip[0] - contact[0]) < 0.015  # the fingertips rest near the face, not 4 cm past it
    np.testing.assert_array_equal(native(qpos, qvel, ctrl, guard=np.inf).part_values, free.part_values)
    both = native(np.repeat(qpos, 2, 0), np.repeat(qvel, 2, 0), ctrl, guard=np.array([0.5, np.inf]))
    np.testing.assert_allclose(both.part_values[0], guarded.part_values[0], atol=1e-9)
    np.testing.assert_allclose(both.part_values[1], free.part_values[0], atol=1e-9)
    np.testing.assert_allclose(both.qpos[0], guarded.qpos[0], atol=1e-9)
    for bad in (np.array([0.5, 0.5]), np.array([0.0]), np.array([np.nan])):
        with pytest.raises(ValueError, match="guard"):
            native(qpos, qvel, ctrl, guard=bad)


def test_native_door_pull_turns_the_hand_with_the_door(tmp_path):
    """Pull a door open by 1 rad along its true arc, the hand turning with it: the door follows and the pads hold."""
    gscene = build_gripper_scene(convert(door_object(), tmp_path).xml_path, GripperConfig.cpu())
    config = gscene.config
    centre, rotation, width, axis, anchor = handle_grasp(gscene)
    angle, count = 1.0, 16
    turns = Rotation.from_rotvec(np.linspace(0, angle, count)[:, None] * axis).as_matrix()
    path = np.einsum("lij,j->li", turns, centre - anchor) + anchor
    steps = primitives.Timing().steps(angle * np.linalg.norm(centre - anchor) / SPEED, config)
    ctrl = primitives.grasp_follow_release(centre, rotation, width, path, turns @ rotation, config, steps,
                                           release=False)
    hand = np.asarray(primitives.start_qpos(centre, rotation, width, config))
    with make_rollout(gscene, "native", nthread=1) as engine:
        traj = engine(*initial_state(gscene, hand[None], part_values=[0.0]), ctrl)
    assert traj.part_values[0, -1, 0] >= 0.6 * angle
    assert traj.opening[0, -1] > 1e-3
    final = Rotation.from_quat(traj.grasp_quat[0, -1], scalar_first=True).as_matrix()
    turned = np.degrees(np.arccos(np.clip((np.trace(final.T @ turns[-1] @ rotation) - 1) / 2, -1, 1)))
    assert turned < 10.0  # the hand's orientation followed the door


@pytest.mark.slow
def test_mjx_agrees_with_native_on_a_pull(drawer, native):
    """The same inputs on MJX (float32, the gpu preset's solver settings are not used here: the same model), run in
    chunks, give the same final drawer opening within 5 mm (measured: 0.01 mm; the grasp point within 0.01 mm all
    along), and a guarded push stops where the native one does."""
    qpos, qvel, ctrl, n_grasp = pull_trial(drawer, 0.08, timing=SHORT)
    push = push_trial(drawer)[2]
    ctrl = np.concatenate([ctrl, np.repeat(ctrl[-1:], len(push) - len(ctrl), axis=0)])  # hold: one length for both
    # in chunks (one compiled C-step program for any horizon, the state and the guard carried across chunks, the
    # last chunk holding the last control), C not dividing the horizon; `chunk=None` is one chunk of T steps
    chunk = next(c for c in range(16, 40) if len(push) % c)
    mjx_engine = make_rollout(drawer, "mjx", chunk=chunk)
    reference = native(qpos, qvel, ctrl)
    traj = mjx_engine(qpos, qvel, ctrl)
    assert traj.part_values.shape[1] == -(-len(ctrl) // chunk) * chunk > len(ctrl)
    assert reference.part_values[0, -1, 0] >= 0.6 * 0.08 and np.asarray(traj.opening)[0, -1] > 1e-3
    assert abs(float(traj.part_values[0, -1, 0]) - reference.part_values[0, -1, 0]) < 5e-3
    np.testing.assert_allclose(np.asarray(traj.grasp_pos)[:, :len(ctrl)], reference.grasp_pos, atol=5e-3)
    # a guarded push of the same length (the same compiled program): MJX's in-scan guard stops where native's does
    qpos, qvel, push, _ = push_trial(drawer)
    guarded = mjx_engine(qpos, qvel, push, guard=np.array([0.5]))
    reference = native(qpos, qvel, push, guard=np.array([0.5]))
    assert OPEN - reference.part_values[0, -1, 0] < 0.012
    assert abs(float(guarded.part_values[0, -1, 0]) - reference.part_values[0, -1, 0]) < 5e-3
    np.testing.assert_allclose(np.asarray(guarded.grasp_pos)[0, :len(push)], reference.grasp_pos[0], atol=5e-3)
    with pytest.raises(ValueError, match="chunk must be None or a positive number"):
        make_rollout(drawer, "mjx", chunk=0)
