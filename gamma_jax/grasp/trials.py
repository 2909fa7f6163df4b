"""Grasp trials: does a proposed grasp hold the part and move it along its true joint? The affordance's labels.

A trial (world frame, simulated with the compliant hand of `sim/gripper.py` on either rollout engine):
settle at the pre-grasp pose 15 cm back along the approach, approach, close, then drag the grasp point along the
part's *true* joint motion (revolute: the arc `R(u, theta)(p - q) + q` with the hand turned by `R(u, theta)`;
prismatic: `p + delta u`) by a commanded displacement in the opening direction ("pull") or the closing direction
("push"). Labels (`label_trials`):
- held: the pad gap is above `min_opening` (1 mm) after closing and at the end (the fingers did not close on
  nothing or lose the part);
- moved: the part's joint value changed by at least `moved_fraction` of the commanded displacement, with its sign;
- success = held and moved.
Trials of one object run as one batch (every proposal, one compiled rollout): `run_trials`.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax import kinematics
from gamma_jax.sim import primitives
from gamma_jax.sim.gripper import GripperConfig, GripperScene
from gamma_jax.sim.rollout import Trajectory, initial_state
from gamma_jax.types import JointType


@dataclasses.dataclass(frozen=True)
class TrialConfig:
    """Commanded motion of a labelling trial and the thresholds of its label."""

    # The motion of a typical manipulation task (the protocol draws door Delta from 10-70 deg, drawer Delta from
    # 0.05-0.225 x the diagonal: these are about the medians). A 20 deg / 0.06 x pull with half of it required
    # (the labels before 2026-12-16) was passed by ~80 % of proposals, grasps that slip later in a task included.
    revolute_angle: float = math.radians(40.0)  # commanded door rotation (rad)
    prismatic_fraction: float = 0.12  # commanded drawer travel, as a fraction of the object's bbox diagonal
    speed: float = 0.15  # grasp-point speed along the path (m/s, or object units/s)
    waypoints: int = 16  # points of the Cartesian path
    min_opening: float = 1e-3  # pad gap (m) below which the hand holds nothing
    moved_fraction: float = 0.7  # of the commanded displacement, in its direction

    def __post_init__(self):
        for name in ("revolute_angle", "prismatic_fraction", "speed", "min_opening"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"TrialConfig.{name} must be a positive finite number, got {value!r}")
        if self.waypoints < 2:
            raise ValueError(f"TrialConfig.waypoints must be >= 2, got {self.waypoints}")
        if not 0 < self.moved_fraction <= 1:
            raise ValueError(f"TrialConfig.moved_fraction must lie in (0, 1], got {self.moved_fraction}")

    @classmethod
    def cpu(cls) -> "TrialConfig":
        return cls()

    @classmethod
    def gpu(cls) -> "TrialConfig":
        return cls()


def commanded_displacement(joint_type: int, diagonal: float, config: TrialConfig, direction: float = 1.0) -> float:
    """The trial's joint displacement: +-revolute_angle (rad) or +-prismatic_fraction x diagonal."""
    size = config.revolute_angle if int(joint_type) == JointType.REVOLUTE else config.prismatic_fraction * diagonal
    return float(np.sign(direction) * size)


def joint_path(joint_type, axis, origin, point, rotation, displacement, count: int):
    """(count, 3) grasp-point path and (count, 3, 3) hand rotations moving with the joint from 0 to `displacement`
    (the start excluded): the part's motion applied to the grasp point and, for revolute joints, to the hand."""
    steps = jnp.linspace(0.0, 1.0, count + 1)[1:] * displacement
    points = kinematics.joint_trajectory(joint_type, jnp.asarray(point)[None], jnp.asarray(axis),
                                         jnp.asarray(origin), steps)[:, 0]
    turn = jax.vmap(lambda angle: kinematics.rodrigues(axis, angle))(steps)
    revolute = jnp.asarray(joint_type) == JointType.REVOLUTE
    rotations = jnp.where(revolute, turn @ jnp.asarray(rotation), jnp.broadcast_to(rotation, (count, 3, 3)))
    return points, rotations


def path_length(joint_type: int, axis, origin, point, displacement: float) -> float:
    """Length of the grasp point's path (arc or segment)."""
    if int(joint_type) == JointType.REVOLUTE:
        arm = np.asarray(point, np.float64) - np.asarray(origin, np.float64)
        unit = np.asarray(axis, np.float64) / np.linalg.norm(axis)
        radius = np.linalg.norm(arm - np.dot(arm, unit) * unit)
        return float(abs(displacement) * radius)
    return float(abs(displacement))


def trial_controls(gscene: GripperScene, positions, rotations, widths, joint_type: int, axis, origin,
                   displacement: float, config: TrialConfig, timing: primitives.Timing = primitives.Timing()):
    """(B, T, 7) controls and (B, 8) start hand qpos of B grasps (world frame) dragged along one true joint.

    The path's duration follows the longest grasp-point path at `config.speed`, so all trials share T.
    """
    positions, rotations, widths = (np.asarray(positions, np.float64), np.asarray(rotations, np.float64),
                                    np.asarray(widths, np.float64))
    length = max(path_length(joint_type, axis, origin, p, displacement) for p in positions)
    steps = timing.steps(max(length / config.speed, 0.2), gscene.config)

    def one(position, rotation, width):
        path, turned = joint_path(joint_type, axis, origin, position, rotation, displacement, config.waypoints)
        ctrl = primitives.grasp_follow_release(position, rotation, width, path, turned, gscene.config, steps,
                                               timing, release=False)
        return ctrl, primitives.start_qpos(position, rotation, width, gscene.config, timing)

    ctrl, start = jax.vmap(one)(jnp.asarray(positions), jnp.asarray(rotations), jnp.asarray(widths))
    return np.asarray(ctrl), np.asarray(start)


@dataclasses.dataclass(frozen=True)
class PoseJitter:
    """Repeats of each trial with its grasp pose perturbed: the TCP by N(0, `position`^2) a coordinate (m), the hand
    turned about a random axis by N(0, `angle`^2) a rotation-vector coordinate (rad). How much a label hangs on
    millimetres and degrees that a scorer cannot resolve and a real arm does not reproduce."""

    repeats: int = 4
    position: float = 0.003
    angle: float = math.radians(3.0)

    def __post_init__(self):
        if self.repeats < 1:
            raise ValueError(f"PoseJitter.repeats must be >= 1, got {self.repeats}")
        for name in ("position", "angle"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"PoseJitter.{name} must be a finite number >= 0, got {value!r}")


def jitter_poses(rng: np.random.Generator, positions, rotations, jitter: PoseJitter):
    """(B, 3) TCP positions and (B, 3, 3) hand rotations (world frame), each perturbed once by `jitter`."""
    from scipy.spatial.transform import Rotation

    positions, rotations = np.asarray(positions, np.float64), np.asarray(rotations, np.float64)
    shift = rng.normal(0.0, jitter.position, positions.shape)
    turn = Rotation.from_rotvec(rng.normal(0.0, jitter.angle, positions.shape)).as_matrix()
    return positions + shift, np.einsum("bij,bjk->bik", turn, rotations)


@dataclasses.dataclass(frozen=True)
class TrialLabels:
    """Per trial: the label and what it was made of (numpy, (B,))."""

    success: np.ndarray
    held: np.ndarray
    moved: np.ndarray
    displacement: np.ndarray  # achieved joint displacement (signed)
    opening_after_close: np.ndarray
    opening_at_end: np.ndarray


def label_trials(traj: Trajectory, part: int, commanded: float, grasp_steps: int,
                 config: TrialConfig) -> TrialLabels:
    """Labels of a batch of trials of movable part `part` (scene.part_links index), commanded `commanded`."""
    values = np.asarray(traj.part_values)[:, :, part]
    opening = np.asarray(traj.opening)
    after_close, at_end = opening[:, grasp_steps - 1], opening[:, -1]
    held = (after_close > config.min_opening) & (at_end > config.min_opening)
    achieved = values[:, -1] - values[:, grasp_steps - 1]
    moved = np.sign(commanded) * achieved >= config.moved_fraction * abs(commanded)
    return TrialLabels(success=held & moved, held=held, moved=moved, displacement=achieved,
                       opening_after_close=after_close, opening_at_end=at_end)


def run_trials(gscene: GripperScene, engine, object_qpos: np.ndarray, part: int, joint_type: int, axis, origin,
               positions, rotations, widths, displacement: float, config: TrialConfig,
               timing: primitives.Timing = primitives.Timing()) -> tuple[TrialLabels, Trajectory]:
    """Simulate B grasps of movable part `part` (world frame) dragged by `displacement` along its true joint
    (`axis`, `origin`, world frame at the *current* state), the object starting at `object_qpos` (nq,)."""
    if len(np.atleast_2d(positions)) == 0:
        raise ValueError("run_trials needs at least one grasp")
    controls, start = trial_controls(gscene, positions, rotations, widths, joint_type, axis, origin, displacement,
                                     config, timing)
    qpos, qvel = initial_state(gscene, start, object_qpos=object_qpos)
    traj = engine(qpos, qvel, controls)
    labels = label_trials(traj, part, displacement, primitives.grasp_steps(gscene.config, timing), config)
    return labels, traj


def default_gripper(device: str) -> GripperConfig:
    """The hand preset of an engine: native MuJoCo (cpu) or MJX (gpu)."""
    return GripperConfig.cpu() if device == "cpu" else GripperConfig.gpu()
