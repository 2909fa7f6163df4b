"""The floating hand: config validation, model layout, hand-frame coordinates, gravity compensation, primitives."""

from __future__ import annotations

import dataclasses

import mujoco
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.procedural.builder import assemble, box_piece, prismatic_part
from gamma_jax.sim import primitives
from gamma_jax.sim.gripper import (HAND_GROUP, NU, GripperConfig, GripperConfigError, build_gripper_scene,
                                   hand_angles, hand_rotation)
from gamma_jax.sim.rollout import initial_state, make_rollout
from gamma_jax.sim.scene import OBJECT_GROUPS


def small_box_object():
    """A 30 cm box with one sliding panel: the smallest scene the hand can be added to."""
    body = [box_piece((0, -0.15, 0), (0.3, 0.15, 0.3), "block")]
    front = [box_piece((-0.02, -0.1, 0.05), (0.0, 0.1, 0.25), "front")]
    part = prismatic_part("drawer", "drawer", front, origin=(-0.02, 0, 0.15), direction=(-1, 0, 0), upper=0.1,
                          damping=5.0, friction=0.1)
    return assemble("small_box", "cabinet", body, [part])


@pytest.fixture(scope="module")
def gscene(tmp_path_factory):
    result = convert(small_box_object(), tmp_path_factory.mktemp("gripper_mjcf"))
    return build_gripper_scene(result.xml_path, GripperConfig.cpu())


@pytest.mark.parametrize("field, value", [("finger_width", 0.0), ("finger_travel", 0.0), ("kp_position", -1.0),
                                          ("kp_rotation", -5.0), ("grip_force", 0.0), ("dampratio", -0.1),
                                          ("timestep", 0.0), ("control_substeps", 0), ("condim", 2),
                                          ("cone", "square"), ("impratio", 0.5), ("tcp_depth", 0.06),
                                          ("palm_size", (0.2, 0.0, 0.05)), ("contact_solimp", (0.99, 0.9, 0.001)),
                                          ("max_contact_points", 0), ("max_geom_pairs", -2)])
def test_bad_config_names_the_field(field, value):
    with pytest.raises(GripperConfigError, match=field):
        GripperConfig(**{field: value})


def test_presets_are_valid_and_share_the_timestep():
    cpu, gpu = GripperConfig.cpu(), GripperConfig.gpu()
    assert cpu.timestep == gpu.timestep and cpu.control_dt == pytest.approx(0.02)
    assert gpu.iterations < cpu.iterations
    with pytest.raises(dataclasses.FrozenInstanceError):
        cpu.timestep = 0.01  # type: ignore[misc]


def test_model_layout(gscene):
    model = gscene.model
    assert model.nu == NU and len(gscene.hand_qpos) == 8
    assert model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and model.opt.impratio >= 5
    hand = [g for g in range(model.ngeom) if mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
            .startswith("gripper_")]
    assert len(hand) == 3  # palm + two pads: the only hand geoms MJX has to collide
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    obj = np.nonzero(gscene.scene.object_geom)[0]

    def collide(a, b):
        return bool(model.geom_contype[a] & model.geom_conaffinity[b] or model.geom_contype[b] & model.geom_conaffinity[a])

    assert all(collide(h, g) for h in hand for g in obj)
    assert not any(collide(h, floor) for h in hand)
    assert not any(collide(a, b) for a in hand for b in hand if a != b)
    assert all(model.geom_group[h] == HAND_GROUP and not OBJECT_GROUPS[HAND_GROUP] for h in hand)
    pads = [h for h in hand if "pad" in mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, h)]
    assert all(model.geom_type[p] == mujoco.mjtGeom.mjGEOM_BOX and model.geom_friction[p, 0] == 4.0 for p in pads)
    bodies = {model.geom_bodyid[h] for h in hand}
    assert all(model.body_gravcomp[b] == 1.0 for b in bodies)
    cap = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, "max_contact_points")
    assert cap >= 0 and model.numeric_data[model.numeric_adr[cap]] == gscene.config.max_contact_points
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_NUMERIC, "max_geom_pairs") < 0  # off by default


def test_hand_angles_round_trip_and_match_the_site(gscene):
    rotations = Rotation.random(16, random_state=0).as_matrix()
    angles = np.asarray(hand_angles(rotations))
    np.testing.assert_allclose(np.asarray(hand_rotation(angles)), rotations, atol=1e-5)
    model, data = gscene.model, mujoco.MjData(gscene.model)
    site = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "gripper_tcp")
    for rotation, angle in zip(rotations[:4], angles[:4]):
        data.qpos[gscene.hand_qpos[:3]] = [0.1, 0.2, 0.3]
        data.qpos[gscene.hand_qpos[3:6]] = angle
        mujoco.mj_forward(model, data)
        np.testing.assert_allclose(data.site_xmat[site].reshape(3, 3), rotation, atol=1e-5)
        np.testing.assert_allclose(data.site_xpos[site], [0.1, 0.2, 0.3], atol=1e-9)


def test_pads_sit_at_the_commanded_opening(gscene):
    model, data = gscene.model, mujoco.MjData(gscene.model)
    data.qpos[gscene.hand_qpos[6:]] = 0.015
    mujoco.mj_forward(model, data)
    pads = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, f"gripper_pad_{s}") for s in ("left", "right")]
    closing = data.site_xmat[0].reshape(3, 3)[:, 0]
    inner = [np.dot(data.geom_xpos[p] - data.site_xpos[0], closing) for p in pads]
    half = model.geom_size[pads[0], 0]
    assert inner[0] - half == pytest.approx(0.015, abs=1e-9) and inner[1] + half == pytest.approx(-0.015, abs=1e-9)
    assert data.sensordata[gscene.opening] == pytest.approx(0.03, abs=1e-9)


def test_gravity_compensated_hand_holds_its_pose(gscene):
    """A hand held at its start pose in free space stays within 1 mm (gravcomp: the servos carry no weight)."""
    config = gscene.config
    rotation = Rotation.from_euler("xyz", [0.3, -0.2, 1.0]).as_matrix()
    hand = np.asarray(primitives.start_qpos([-0.5, 0.0, 0.6], rotation, 0.02, config))
    qpos, qvel = initial_state(gscene, hand[None])
    hold = np.concatenate([hand[:6], [hand[6] + hand[7]]])
    with make_rollout(gscene, "native", nthread=1) as engine:
        traj = engine(qpos, qvel, np.tile(hold, (50, 1)))
    drift = np.linalg.norm(traj.grasp_pos[0] - hand[:3], axis=-1)
    assert drift.max() < 1e-3
    assert np.abs(traj.opening[0] - hold[6]).max() < 1e-3


def test_primitive_phases():
    config = GripperConfig.cpu()
    timing = primitives.Timing()
    rotation = np.eye(3)[:, [2, 1, 0]] * np.array([1, -1, 1])  # closing z, approach x
    centre = np.array([-0.2, 0.0, 0.3])
    path = np.asarray(primitives.linear_path(centre, [-1, 0, 0], 0.1, 5))
    rotations = np.broadcast_to(rotation, (5, 3, 3))
    ctrl = np.asarray(primitives.grasp_follow_release(centre, rotation, 0.012, path, rotations, config, 10, timing))
    n_grasp = primitives.grasp_steps(config, timing)
    n_release = timing.steps(timing.release, config) + timing.steps(timing.retreat, config)
    assert ctrl.shape == (n_grasp + 10 + n_release, NU)
    np.testing.assert_allclose(ctrl[0, :3], centre - 0.15 * rotation[:, 2], atol=1e-6)  # pre-grasp 15 cm back
    assert ctrl[0, 6] == pytest.approx(0.042)
    np.testing.assert_allclose(ctrl[n_grasp - 1, :3], centre, atol=1e-6)
    assert ctrl[n_grasp - 1, 6] == pytest.approx(-config.finger_travel)  # squeezing
    np.testing.assert_allclose(ctrl[n_grasp + 9, :3], path[-1], atol=1e-6)
    assert ctrl[-1, 6] == pytest.approx(config.max_opening)
    np.testing.assert_allclose(np.asarray(hand_rotation(ctrl[:, 3:6])), np.broadcast_to(rotation, (len(ctrl), 3, 3)),
                               atol=1e-5)
    with pytest.raises(ValueError, match="path"):
        primitives.path_controls(path[:, :2], rotations, 10, opening=0.0)


def test_path_angles_stay_continuous_through_a_half_turn():
    """A door turning 170 deg about a vertical hinge: the hinge targets never jump (unwrapped)."""
    base = np.eye(3)[:, [1, 2, 0]]  # closing y, approach x
    turns = Rotation.from_euler("z", np.linspace(0, np.radians(170), 40)[:, None]).as_matrix()
    rotations = turns @ base
    ctrl = np.asarray(primitives.path_controls(np.zeros((40, 3)), rotations, 80, opening=0.0))
    assert np.abs(np.diff(ctrl[:, 3:6], axis=0)).max() < 0.2
    np.testing.assert_allclose(np.asarray(hand_rotation(ctrl[-1, 3:6])), rotations[-1], atol=1e-5)


def test_padded_path_controls_are_the_exact_ones_then_hold_and_compile_once_a_length():
    """The receding-horizon segments' controls: the first `steps` rows equal path_controls' to float32 rounding (its
    times are constants XLA folds), the rest repeat its last row, and counts of one length share one program."""
    turns = Rotation.from_euler("z", np.linspace(0, np.radians(40), 6)[:, None]).as_matrix() @ np.eye(3)[:, [1, 2, 0]]
    path = np.stack([np.linspace(0.0, 0.1, 6), np.zeros(6), np.full(6, 0.3)], axis=1)
    reference = np.array([0.1, -0.2, 0.3])
    primitives.padded_path_controls.clear_cache()
    for steps in (1, 7, 23, 32):
        exact = np.asarray(primitives.path_controls(path, turns, steps, opening=-0.01, reference_angles=reference))
        padded = np.asarray(primitives.padded_path_controls(path, turns, primitives.segment_times(steps, 32),
                                                            opening=-0.01, reference_angles=reference))
        assert padded.shape == (32, NU)
        np.testing.assert_allclose(padded[:steps], exact, rtol=3e-7, atol=1e-7)
        np.testing.assert_array_equal(padded[steps:], np.broadcast_to(padded[steps - 1], (32 - steps, NU)))
        np.testing.assert_allclose(padded[steps - 1, :3], path[-1], atol=1e-7)  # the last step reaches the end
    assert primitives.padded_path_controls._cache_size() == 1
    with pytest.raises(ValueError, match="steps"):
        primitives.segment_times(33, 32)
