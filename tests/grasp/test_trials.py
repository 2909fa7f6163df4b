"""Grasp-trial labels, checked by hand on a generated drawer and door: a grasp on the handle is a success, a grasp
beside it (closing on nothing) a slip; a door pull follows the true arc; bad trial configs are refused."""

import math

import numpy as np
import pytest

from gamma_jax.grasp.trials import PoseJitter, TrialConfig, jitter_poses, joint_path, run_trials
from gamma_jax.objects.mjcf import convert
from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
from gamma_jax.sim.rollout import make_rollout
from gamma_jax.types import JointType
from tests.helpers.cabinets import drawer_object, handle_grasp

CONFIG = TrialConfig(prismatic_fraction=0.12, speed=0.2, waypoints=8)


@pytest.fixture(scope="module")
def drawer(tmp_path_factory):
    return build_gripper_scene(convert(drawer_object(), tmp_path_factory.mktemp("drawer")).xml_path,
                               GripperConfig.cpu())


def test_handle_grasp_succeeds_and_a_grasp_beside_it_slips(drawer):
    centre, rotation, width, axis, anchor = handle_grasp(drawer)
    off = centre + np.array([0.0, 0.0, 0.06])  # 6 cm above the 12 mm bar: the pads close on air
    qpos = drawer.model.qpos0.copy()
    with make_rollout(drawer, "native", nthread=2) as engine:
        labels, traj = run_trials(drawer, engine, qpos, 0, int(JointType.PRISMATIC), axis, anchor,
                                  np.stack([centre, off]), np.stack([rotation, rotation]), np.array([width, width]),
                                  0.1, CONFIG)
    assert labels.success.tolist() == [True, False]
    assert labels.held.tolist() == [True, False]
    assert labels.displacement[0] >= 0.05 and abs(labels.displacement[1]) < 0.01
    assert labels.opening_after_close[0] > 1e-3 > labels.opening_after_close[1]


def test_door_pull_path_follows_the_true_arc():
    axis, origin = np.array([0.0, 0.0, 1.0]), np.array([0.0, -0.2, 0.25])
    point = np.array([-0.05, 0.15, 0.25])
    rotation = np.eye(3)
    points, rotations = joint_path(int(JointType.REVOLUTE), axis, origin, point, rotation, math.radians(30), 6)
    radius = np.linalg.norm((point - origin)[:2])
    np.testing.assert_allclose(np.linalg.norm(np.asarray(points)[:, :2] - origin[:2], axis=1), radius, atol=1e-6)
    last = np.asarray(points)[-1] - origin
    angle = math.atan2(np.cross((point - origin)[:2], last[:2]), np.dot((point - origin)[:2], last[:2]))
    assert angle == pytest.approx(math.radians(30), abs=1e-5)
    np.testing.assert_allclose(np.asarray(rotations)[-1] @ np.asarray(rotations)[-1].T, np.eye(3), atol=1e-6)
    slid, same = joint_path(int(JointType.PRISMATIC), axis, origin, point, rotation, 0.1, 4)
    np.testing.assert_allclose(np.asarray(slid)[-1], point + [0, 0, 0.1], atol=1e-6)
    np.testing.assert_allclose(np.asarray(same), np.broadcast_to(rotation, (4, 3, 3)))


def test_bad_trial_configs():
    with pytest.raises(ValueError, match="TrialConfig.speed"):
        TrialConfig(speed=0.0)
    with pytest.raises(ValueError, match="TrialConfig.moved_fraction"):
        TrialConfig(moved_fraction=1.5)
    with pytest.raises(ValueError, match="PoseJitter.repeats"):
        PoseJitter(repeats=0)
    with pytest.raises(ValueError, match="PoseJitter.angle"):
        PoseJitter(angle=float("nan"))


def test_pose_jitter_has_its_scale_and_keeps_rotations_proper():
    rng = np.random.default_rng(0)
    positions = rng.uniform(-1, 1, (4000, 3))
    rotations = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(4000)])
    rotations *= np.sign(np.linalg.det(rotations))[:, None, None]
    jitter = PoseJitter(position=0.003, angle=math.radians(3.0))
    moved, turned = jitter_poses(np.random.default_rng(1), positions, rotations, jitter)
    assert np.std(moved - positions) == pytest.approx(0.003, rel=0.05)
    assert np.allclose(np.einsum("bji,bjk->bik", turned, turned), np.eye(3), atol=1e-9)
    assert np.allclose(np.linalg.det(turned), 1.0)
    relative = np.einsum("bij,bkj->bik", turned, rotations)  # the applied turn R' R^T
    angles = np.arccos(np.clip((np.trace(relative, axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert np.mean(angles) == pytest.approx(math.radians(3.0) * math.sqrt(8 / math.pi), rel=0.05)  # chi, 3 dof
    still, same = jitter_poses(rng, positions, rotations, PoseJitter(position=0.0, angle=0.0))
    assert np.array_equal(still, positions) and np.allclose(same, rotations)


def test_a_millimetre_of_jitter_keeps_the_handle_grasp_and_ten_centimetres_lose_it(drawer):
    centre, rotation, width, axis, anchor = handle_grasp(drawer)
    small = jitter_poses(np.random.default_rng(0), centre[None], rotation[None], PoseJitter(position=0.001, angle=0.01))
    large = (centre[None] + np.array([[0.0, 0.0, 0.1]]), rotation[None])
    with make_rollout(drawer, "native", nthread=2) as engine:
        labels, _ = run_trials(drawer, engine, drawer.model.qpos0.copy(), 0, int(JointType.PRISMATIC), axis, anchor,
                               np.concatenate([small[0], large[0]]), np.concatenate([small[1], large[1]]),
                               np.array([width, width]), 0.1, CONFIG)
    assert labels.success.tolist() == [True, False]
