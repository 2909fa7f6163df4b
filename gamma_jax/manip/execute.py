"""Receding-horizon execution: plan along psi, run the first H of L steps with the compliant hand, refit, replan.

One call runs a batch of trials of one object (one compiled model) on either rollout engine (`sim/rollout.py`):
1. contact: pull trials close the hand on the grasp (`primitives.grasp_controls`); push trials approach with the
   hand closed until the fingertips touch the contact point (`push_contact_controls`), over their own approach
   time (`push_approach_s`; a batch's grasps wait at their pre-grasp pose meanwhile), a back push stopping
   `back_push_standoff` short of it (`push_depths`; 0 by default); with `push_touch_force` (0.5 N by default) the
   approach is a guarded move (`sim/rollout.py`): the hand stops where its touch sensors first read that force,
   wherever the surface is (a back push's hidden face, a perception error), instead of driving the part on;
2. up to `segments` times: plan from where the grasp point is now to the goal under the current psi
   (`planner.replan`) in L = H x (segments left) equal steps, execute the first H (`primitives.path_controls`, at
   `speed`; so the last segment ends at the goal), record where the grasp point
   really went, and, when adaptive, refit psi to every point recorded since the start (`refit.refit_batch`, from
   the latest psi, its MAP prior the first estimate; pushes from segment `push_refit_after` on); a
   trial whose progress under psi has reached its goal holds still;
3. `no-adaptation` runs the first estimate's whole plan open loop over the same segments (no refit, no replan).
The "grasp point" of a push is the contact point: the TCP is held `tip_offset - depth` (`push_depths`) behind it
along the approach axis, and the recorded point is the TCP carried forward by that offset (it turns with the hand).
Everything is in the world frame; lengths in the object's units.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.manip import planner
from gamma_jax.manip.batching import RefitRequest, padded_size, run_alone
from gamma_jax.manip.refit import RefitConfig
from gamma_jax.manip.types import JointEstimate
from gamma_jax.sim import primitives
from gamma_jax.sim.gripper import GripperScene
from gamma_jax.sim.rollout import initial_state

# A segment's control steps are rounded up to a multiple of this for its compiled control program (the extra rows are
# dropped before the engine): segment lengths vary, and one program per exact count recompiled at most segments.
SEGMENT_STEPS_BUCKET = 32


@dataclasses.dataclass(frozen=True)
class ExecuteConfig:
    """Receding-horizon settings (VAT-Mart allows 5 waypoints; the issue's budget is 5 segments)."""

    segments: int = 5
    horizon: int = 8  # H: waypoints executed a segment; a plan holds L = H x (segments left) of them
    speed: float = 0.12  # grasp-point speed along the plan (units/s)
    min_segment_s: float = 0.3
    # Fingertips aim this far past the contact point. 0: a deeper aim keeps pressing past the goal once the part
    # stops following the arc, and measured push-door success fell (experiments/results/ablate_push/, 68 -> 76 %).
    push_depth: float = 0.0
    done_tolerance: float = 0.02  # of |goal|: progress under psi this close to the goal ends the trial
    # The refit of a quarter of the Hungarian solves (200 Adam steps, a solve every 20: 10 a fit, not 40). On 85
    # validation trials it changed no trial's outcome against the full refit (`full_refit`) and cut the refits'
    # time 6x on the 2-core CPU (experiments/results/ablate_refit_cost/, `refit-steps200-assign20`); default since
    # session 18 (Table II remade with it).
    refit: RefitConfig = RefitConfig(num_plan_points=96, steps=200, assign_every=20)
    push_refit_after: int = 1  # pushes refit from this many segments on (a sliding contact's first track is short)
    # Seconds of a push's approach from the pre-contact pose (15 cm back) to the contact; None: the grasps' approach
    # (`primitives.Timing.approach`, 0.25 s, peaking near 0.9 m/s). A closed hand that meets the part early (a back
    # push onto a face a panel's thickness nearer than the seen point, a perception error) kicks a door at that
    # speed and it coasts past the goal; the grasps' timing is unchanged (they wait at the pre-grasp pose instead).
    # 1.25 s with a 2 cm back-push standoff: validation push-door 76 -> 87 % (6 trials won, none lost of 54),
    # push-drawer no trial lost (experiments/results/ablate_push/, session 11); the guard below then replaced the
    # standoff.
    push_approach_s: float | None = 1.25
    grasp_approach_s: float | None = None  # the same for a grasp's approach (None: `Timing.approach`, as the labels)
    # A back push (approaching the seen surface from behind, `ProposalConfig.back_push_fraction`) meets the panel's
    # hidden face, a thickness nearer than the seen point: its fingertips can stop this much short of the seen point.
    # 0 since the guard below (session 12); 2 cm before it (validation push-door 80 -> 87 % with the 1.25 s approach).
    back_push_standoff: float = 0.0
    # Touch force (N) that ends a push's approach (a guarded move: the hand holds where its pads or palm first read
    # it, `sim/rollout.py`); None: the approach runs to its target whatever it meets on the way. 0.5 N with no
    # standoff: validation push-door 87 -> 89 % (54 trials), no door moved beyond the tolerance at contact (10 before)
    # and no overshoot left (3 before); push-drawer 76 -> 76 % (25), its refit's axis error 8.5 -> 6.5 deg
    # (experiments/results/ablate_push/ablate_push_guard*, session 12).
    push_touch_force: float | None = 0.5

    def __post_init__(self):
        if self.push_touch_force is not None and not (math.isfinite(self.push_touch_force)
                                                      and self.push_touch_force > 0):
            raise ValueError(f"ExecuteConfig.push_touch_force must be None or a positive force (N), "
                             f"got {self.push_touch_force!r}")
        if not (math.isfinite(self.back_push_standoff) and 0.0 <= self.back_push_standoff < 0.2):
            raise ValueError(f"ExecuteConfig.back_push_standoff must lie in [0, 0.2), got {self.back_push_standoff!r}")
        for name in ("push_approach_s", "grasp_approach_s"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"ExecuteConfig.{name} must be None or a positive number of seconds, got {value!r}")
        if self.horizon < 1 or self.segments < 1 or self.speed <= 0 or self.push_refit_after < 1:
            raise ValueError("ExecuteConfig.horizon and segments must be >= 1, speed > 0 and push_refit_after >= 1")
        if self.refit.num_plan_points < self.segments * self.horizon:
            raise ValueError(f"ExecuteConfig.refit.num_plan_points must be >= segments x horizon "
                             f"({self.segments * self.horizon}) for the one-to-one assignment")

    @classmethod
    def cpu(cls) -> "ExecuteConfig":
        return cls()

    @classmethod
    def gpu(cls) -> "ExecuteConfig":
        """The same as `cpu`: the cheaper refit serves both (on an accelerator a refit costs its sequential depth,
        which its 10 solves a fit keep short)."""
        return cls()

    @classmethod
    def full_refit(cls) -> "ExecuteConfig":
        """The refit of the Table II records before session 18: 400 Adam steps, a Hungarian solve every 10."""
        return cls(refit=RefitConfig(num_plan_points=96))


@dataclasses.dataclass(frozen=True)
class Execution:
    """What a batch of trials did (numpy; B trials)."""

    final_values: np.ndarray  # (B,) the target part's joint value at the end
    part_values: np.ndarray  # (B, T) the target part's joint value after every control step
    actual_points: np.ndarray  # (B, S*H, 3) the grasp point recorded at the end of every executed waypoint
    start_points: np.ndarray  # (B, 3) the grasp point once in contact, where the refits' paths start
    planned_points: list  # S arrays (B, L_s, 3): each segment's plan
    joints: list  # S + 1 JointEstimate batches: the estimate before each segment and after the last refit
    opening_after_contact: np.ndarray  # (B,)
    opening_at_end: np.ndarray  # (B,) finger pad gap after the last segment (a pull whose gap fell to ~0 lost the part)
    segment_values: np.ndarray  # (B, S) the target part's joint value at the end of each segment
    contact_value: np.ndarray  # (B,) the target part's joint value once in contact, before the first segment
    touch_step: np.ndarray  # (B,) control step of the approach at which a guarded push touched (-1: it did not)
    control_steps: int  # simulated control steps of the whole batch
    physics_steps: int


def quat_to_matrix(quat: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions (w, x, y, z) -> (..., 3, 3) rotation matrices."""
    w, x, y, z = np.moveaxis(np.asarray(quat, np.float64), -1, 0)
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
                     np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
                     np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def tip_offset(gscene: GripperScene) -> float:
    """How far the closed fingertips reach past the TCP along the approach."""
    return gscene.config.finger_length - gscene.config.tcp_depth


def push_contact_controls(contact, rotation, gscene: GripperScene, depth: float,
                          timing: primitives.Timing = primitives.Timing()) -> jnp.ndarray:
    """Closed hand from the pre-contact pose to fingertips `depth` past `contact`: (T_grasp, 7), T as a grasp."""
    target = push_tcp(contact, rotation, gscene, depth)
    ctrl = primitives.grasp_controls(target, rotation, 0.0, gscene.config, timing)
    return ctrl.at[:, 6].set(gscene.config.closed_opening)


def push_tcp(contact, rotation, gscene: GripperScene, depth: float):
    """TCP position that puts the closed fingertips `depth` past `contact` along the approach."""
    return jnp.asarray(contact) + (depth - tip_offset(gscene)) * jnp.asarray(rotation)[..., :, 2]


def push_depths(push: np.ndarray, back_push, config: ExecuteConfig) -> np.ndarray:
    """(B,) how far past its contact point each push's fingertips aim (`push_depth`, less `back_push_standoff`
    for back pushes); `back_push` (B,) bool or None (no back pushes)."""
    back = np.zeros(len(push), bool) if back_push is None else np.asarray(back_push, bool)
    if back.shape != np.shape(push):
        raise ValueError(f"back_push must be one bool per trial, shape {np.shape(push)}, got {back.shape}")
    return np.where(back, config.push_depth - config.back_push_standoff, config.push_depth)


def _contact_controls(gscene: GripperScene, positions, rotations, widths, push, config: ExecuteConfig,
                      timing: primitives.Timing, depths=None) -> jax.Array:
    """(B, T, 7) controls that bring each hand into contact: a push's approach at `config.push_approach_s`, a
    grasp's at `config.grasp_approach_s` (None: `timing`'s); the shorter sequence waits at its first pose in front.
    `depths` (B,): each push's aim past its contact (default `config.push_depth`)."""
    pace = lambda seconds: timing if seconds is None else dataclasses.replace(timing, approach=seconds)  # noqa: E731
    push_timing, grasp_timing = pace(config.push_approach_s), pace(config.grasp_approach_s)
    push = np.asarray(push, bool)
    depths = np.full(len(push), config.push_depth) if depths is None else np.asarray(depths, np.float64)
    pushes = jax.vmap(lambda p, r, d: push_contact_controls(p, r, gscene, d, push_timing))(
        positions, rotations, depths)
    grasps = jax.vmap(lambda p, r, w: primitives.grasp_controls(p, r, w, gscene.config, grasp_timing))(
        positions, rotations, widths)
    if push.all() or not push.any():  # one kind: no waiting
        return pushes if push.all() else grasps
    steps = max(pushes.shape[1], grasps.shape[1])
    wait = lambda c: jnp.concatenate([jnp.repeat(c[:, :1], steps - c.shape[1], axis=1), c], axis=1)  # noqa: E731
    return jnp.where(push[:, None, None], wait(pushes), wait(grasps))


def _touch_steps(touch: np.ndarray, guard) -> np.ndarray:
    """(B,) first control step whose touch (B, T) exceeded the trial's guard force; -1 where none (or unguarded)."""
    if guard is None:
        return np.full(len(touch), -1)
    hit = touch > np.asarray(guard)[:, None]
    return np.where(hit.any(axis=1), hit.argmax(axis=1), -1)


def _sample_indices(steps: int, horizon: int) -> np.ndarray:
    """Control-step index at the end of each of `horizon` equal time slots."""
    return np.maximum(np.round(np.arange(1, horizon + 1) * steps / horizon).astype(int) - 1, 0)


def execute(gscene: GripperScene, engine, object_qpos: np.ndarray, part, joints: JointEstimate,
            positions: np.ndarray, rotations: np.ndarray, widths: np.ndarray, push: np.ndarray,
            goals: np.ndarray, config: ExecuteConfig, *, adaptive: bool = True,
            timing: primitives.Timing = primitives.Timing(), back_push=None) -> Execution:
    """Run B trials of movable part `part` (an index, or (B,) indices: scene.part_links order) from `object_qpos`
    (B, nq).

    `joints`: the batch's initial psi (world frame); `positions`/`rotations`/`widths`: the chosen grasp (grasp
    centre, or contact point for push) per trial; `push` (B,) bool; `goals` (B,) the goal displacement under psi
    (positive opens); `back_push` (B,) bool marks pushes that approach the seen surface from behind (None: none).
    Returns the Execution record. The batch is padded to `padded_size(B)` with copies of its last
    trial (trials are independent), and the padding dropped from the record.
    """
    return run_alone(execute_steps(gscene, engine, object_qpos, part, joints, positions, rotations, widths, push,
                                   goals, config, adaptive=adaptive, timing=timing, back_push=back_push), config.refit)


def execute_steps(gscene: GripperScene, engine, object_qpos: np.ndarray, part, joints: JointEstimate,
                  positions: np.ndarray, rotations: np.ndarray, widths: np.ndarray, push: np.ndarray,
                  goals: np.ndarray, config: ExecuteConfig, *, adaptive: bool = True,
                  timing: primitives.Timing = primitives.Timing(), back_push=None):
    """`execute` as a generator: it yields each segment's refit as a `batching.RefitRequest`, is sent the
    `RefitResult`, and returns the Execution; `batching.run_together` refits many objects' requests in one call."""
    batch = len(np.atleast_2d(positions))
    size = padded_size(batch)
    if size == batch:
        return (yield from _execute(gscene, engine, object_qpos, part, joints, positions, rotations, widths, push,
                                    goals, config, adaptive=adaptive, timing=timing, back_push=back_push))

    def pad(x):
        x = np.asarray(x)
        return np.concatenate([x, np.repeat(x[-1:], size - batch, axis=0)], axis=0)

    part = np.broadcast_to(np.asarray(part, np.int64), (batch,))
    done = yield from _execute(gscene, engine, pad(object_qpos), pad(part), jax.tree.map(pad, joints),
                               pad(positions), pad(rotations), pad(widths), pad(push), pad(goals), config,
                               adaptive=adaptive, timing=timing, back_push=None if back_push is None else pad(back_push))
    cut = lambda x: np.asarray(x)[:batch]  # noqa: E731
    return dataclasses.replace(done, final_values=cut(done.final_values), part_values=cut(done.part_values),
                               actual_points=cut(done.actual_points), start_points=cut(done.start_points),
                               planned_points=[cut(p) for p in done.planned_points],
                               joints=[jax.tree.map(cut, j) for j in done.joints],
                               opening_after_contact=cut(done.opening_after_contact),
                               opening_at_end=cut(done.opening_at_end), segment_values=cut(done.segment_values),
                               contact_value=cut(done.contact_value), touch_step=cut(done.touch_step))


def _execute(gscene: GripperScene, engine, object_qpos: np.ndarray, part, joints: JointEstimate,
             positions: np.ndarray, rotations: np.ndarray, widths: np.ndarray, push: np.ndarray,
             goals: np.ndarray, config: ExecuteConfig, *, adaptive: bool = True,
             timing: primitives.Timing = primitives.Timing(), back_push=None) -> Execution:
    positions, rotations = np.asarray(positions, np.float64), np.asarray(rotations, np.float64)
    push = np.asarray(push, bool)
    batch = len(positions)
    part = np.broadcast_to(np.asarray(part, np.int64), (batch,))
    rows = np.arange(batch)
    depth = push_depths(push, back_push, config)
    contact = _contact_controls(gscene, positions, rotations, np.asarray(widths), push, config, timing, depth)
    tcp = np.where(push[:, None], np.asarray(push_tcp(positions, rotations, gscene, depth[:, None])), positions)
    start = jax.vmap(lambda p, r, w: primitives.start_qpos(p, r, w, gscene.config, timing))(tcp, rotations,
                                                                                         np.asarray(widths))
    start = np.array(start)
    start[push, 6:] = 0.0  # push: fingers closed from the start
    qpos, qvel = initial_state(gscene, start, object_qpos=object_qpos)
    guard = None if config.push_touch_force is None else np.where(push, config.push_touch_force, np.inf)
    traj = engine(qpos, qvel, np.asarray(contact), guard=guard)
    qpos, qvel = np.asarray(traj.qpos), np.asarray(traj.qvel)
    touch_step = _touch_steps(np.asarray(traj.touch), guard)
    values = [np.asarray(traj.part_values)[rows, :, part]]
    opening_after_contact = np.asarray(traj.opening)[:, -1]
    control_steps = np.asarray(traj.part_values).shape[1]  # what ran: a chunked MJX engine rounds T up
    offset = np.where(push, tip_offset(gscene) - depth, 0.0)  # TCP -> grasp point along the approach

    def grasp_point(tcp_pos, quat):
        approach = quat_to_matrix(quat)[..., :, 2]
        return tcp_pos + offset.reshape((-1,) + (1,) * (tcp_pos.ndim - 1)) * approach

    current_rot = quat_to_matrix(np.asarray(traj.grasp_quat)[:, -1])
    current = grasp_point(np.asarray(traj.grasp_pos)[:, -1], np.asarray(traj.grasp_quat)[:, -1])
    trial_start = current.copy()
    goals = np.asarray(goals, np.float32)
    psi = joints
    history, planned, actual = [psi], [], []
    total = config.segments * config.horizon
    if not adaptive:  # one plan over the whole budget from the first estimate, executed in segments
        whole = jax.vmap(lambda j, p, r, g: planner.plan_motion(j, p, r, 0.0, g, total))(
            psi, trial_start, current_rot, goals)
    done = np.zeros(batch, bool)
    for segment in range(config.segments):
        if adaptive:
            # the rest of the motion in equal steps over the segments left, so the last segment ends at the goal
            steps_left = (config.segments - segment) * config.horizon
            plan = jax.vmap(lambda j, s, p, r, g: planner.replan(j, s, p, r, g, steps_left))(
                psi, trial_start, current, current_rot, goals)
            head = planner.plan_head(plan, config.horizon)
            planned.append(np.asarray(plan.points))
        else:
            sl = slice(segment * config.horizon, (segment + 1) * config.horizon)
            head = whole.replace(points=whole.points[:, sl], rotations=whole.rotations[:, sl],
                                 displacements=whole.displacements[:, sl])
            planned.append(np.asarray(whole.points))
        points = np.asarray(head.points)
        # hold still once done: every waypoint at the current point
        points = np.where(done[:, None, None], current[:, None, :], points)
        hand_rot = np.where(done[:, None, None, None], current_rot[:, None], np.asarray(head.rotations))
        tcp_path = points - offset[:, None, None] * hand_rot[..., :, 2]
        length = np.max(np.linalg.norm(np.diff(np.concatenate([current[:, None], points], 1), axis=1), axis=-1)
                        .sum(axis=1))
        steps = timing.steps(max(length / config.speed, config.min_segment_s), gscene.config)
        ref_angles = np.asarray(qpos)[:, gscene.hand_qpos[3:6]]  # the hinge angles the hand holds now
        closed = gscene.config.closed_opening  # below zero: the grip servo squeezes at its full force cap
        length = -(-steps // SEGMENT_STEPS_BUCKET) * SEGMENT_STEPS_BUCKET  # one compiled program a bucket
        times = primitives.segment_times(steps, length)
        ctrl = jax.vmap(lambda p, r, a: primitives.padded_path_controls(p, r, times, opening=closed,
                                                                        reference_angles=a))(
            tcp_path, hand_rot, ref_angles)
        traj = engine(qpos, qvel, np.asarray(ctrl)[:, :steps])
        qpos, qvel = np.asarray(traj.qpos), np.asarray(traj.qvel)
        opening = np.asarray(traj.opening)[:, -1]
        control_steps += np.asarray(traj.part_values).shape[1]
        values.append(np.asarray(traj.part_values)[rows, :, part])
        index = _sample_indices(steps, config.horizon)
        seg_points = grasp_point(np.asarray(traj.grasp_pos)[:, index], np.asarray(traj.grasp_quat)[:, index])
        actual.append(seg_points)
        current = seg_points[:, -1]
        current_rot = quat_to_matrix(np.asarray(traj.grasp_quat)[:, -1])
        if adaptive:
            buffer = np.concatenate(actual, axis=1)
            pad = total - buffer.shape[1]
            valid = np.concatenate([np.ones(buffer.shape[:2], bool), np.zeros((batch, pad), bool)], axis=1)
            buffer = np.concatenate([buffer, np.repeat(buffer[:, -1:], pad, axis=1)], axis=1)
            result = yield RefitRequest(psi, jnp.asarray(trial_start, jnp.float32), jnp.asarray(buffer, jnp.float32),
                                        jnp.asarray(valid), joints)  # prior: the first psi
            refit_now = ~push | (segment + 1 >= config.push_refit_after)
            psi = jax.tree.map(lambda new, old: jnp.where(
                jnp.reshape(refit_now, (-1,) + (1,) * (jnp.ndim(new) - 1)), new, old), result.joint, psi)
            progress = np.asarray(jax.vmap(planner.joint_progress)(psi, trial_start, current))
            done |= np.abs(goals - progress) <= config.done_tolerance * np.abs(goals)
        history.append(psi)
    part_values = np.concatenate(values, axis=1)
    segment_values = np.stack([v[:, -1] for v in values[1:]], axis=1)
    return Execution(final_values=part_values[:, -1], part_values=part_values,
                     actual_points=np.concatenate(actual, axis=1), start_points=trial_start, planned_points=planned,
                     joints=history, opening_after_contact=opening_after_contact, opening_at_end=opening,
                     segment_values=segment_values, contact_value=values[0][:, -1], touch_step=touch_step,
                     control_steps=control_steps,
                     physics_steps=control_steps * gscene.config.control_substeps)
