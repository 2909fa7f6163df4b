"""Control sequences for the hand: pre-grasp, approach, close, follow a Cartesian path, release.

A grasp is `position` (3,) (the grasp centre, where the TCP goes), `rotation` (3, 3) with columns
[closing axis, y, approach axis] (the hand frame of `sim/gripper.py`) and `width` (the part's thickness between the
pads). Every function is pure jnp, jitted with configs and step counts static (vmap over grasps; numpy in, jax
arrays out), and returns (T, 7) controls [x, y, z, a, b, c, opening] at the engine's control rate
(`GripperConfig.control_dt`); durations are static, so T is a static function of `Timing` and the path length and a
batch of grasps shares one compiled rollout.

Phases (the peers' protocol): the hand starts 15 cm back along the approach (`start_qpos`), waits for the object
to settle, moves in along the approach, closes (opening target `config.closed_opening`: the servo squeezes at its
force cap), holds, follows the path of the grasp point (each waypoint also gives the hand's rotation, so the hand
turns with a door), then opens and backs off along its final approach axis.

Timing (native MuJoCo, dt 0.01, 2 substeps = 50 Hz control; the drawers of 10 generated cabinets, seeds 4 8 11 14
16 18 19 21 24 28, plus the test drawer and door): the default grasp is settle 0.1 s + approach 0.25 s (smoothstep,
so the compliant hand arrives without velocity lag) + close 0.2 s + hold 0.1 s = 32 control steps = 64 physics
steps; a 15 cm pull at 0.2 m/s adds 37: 69 control / 138 physics steps a trial, every drawer opened >= 93 % of the
pull with the pads >= 11 mm apart on the bars (0.3 m/s: >= 90 %; same with the gpu preset's 6 iterations). A 0.15 s
close also held on all ten; at 0.1 s the pads briefly sank past the bar's middle on six (opening < 0 during the pull)
though every drawer still opened, so 0.2 s keeps a margin. The timestep study is in sim/gripper.py's docstring;
throughput in experiments/bench_rollout.py.
"""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.sim.gripper import GripperConfig, hand_angles

PRE_GRASP_DISTANCE = 0.15  # m back along the approach (Where2Act, VAT-Mart)


@dataclasses.dataclass(frozen=True)
class Timing:
    """Phase durations (s) and distances (m) of the primitives."""

    settle: float = 0.1
    approach: float = 0.25
    close: float = 0.2
    hold: float = 0.1
    release: float = 0.2
    retreat: float = 0.3
    retreat_distance: float = 0.08
    pre_grasp: float = PRE_GRASP_DISTANCE
    open_margin: float = 0.03  # opening during the approach = width + margin (capped at the hand's stroke)

    def __post_init__(self):
        for field in dataclasses.fields(self):
            value = getattr(self, field.name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"Timing.{field.name} must be a finite number >= 0, got {value!r}")

    def steps(self, seconds: float, config: GripperConfig) -> int:
        """Control steps covering `seconds` (at least 1)."""
        return max(1, int(round(seconds / config.control_dt)))


def controls(position, angles, opening) -> jnp.ndarray:
    """(T, 3) TCP positions, (T, 3) hinge angles, (T,) openings -> (T, 7) ctrl."""
    position, angles, opening = jnp.asarray(position), jnp.asarray(angles), jnp.asarray(opening)
    return jnp.concatenate([position, angles, opening[..., None]], axis=-1)


def pre_grasp_position(position, rotation, distance: float = PRE_GRASP_DISTANCE) -> jnp.ndarray:
    """The TCP `distance` back along the approach axis (the rotation's third column) from the grasp centre."""
    return jnp.asarray(position) - distance * jnp.asarray(rotation)[..., :, 2]


def approach_opening(width, config: GripperConfig, timing: Timing = Timing()) -> jnp.ndarray:
    """The opening the hand approaches with: width + margin, within the stroke."""
    return jnp.clip(jnp.asarray(width) + timing.open_margin, 0.0, config.max_opening)


@functools.partial(jax.jit, static_argnames=("config", "timing"))
def start_qpos(position, rotation, width, config: GripperConfig, timing: Timing = Timing()) -> jnp.ndarray:
    """(8,) hand qpos at the pre-grasp pose with the approach opening: [x, y, z, a, b, c, left, right]."""
    start = pre_grasp_position(position, rotation, timing.pre_grasp)
    half = approach_opening(width, config, timing) / 2
    return jnp.concatenate([start, hand_angles(rotation), jnp.stack([half, half])])


def _ramp(start, end, count: int, smooth: bool = False) -> jnp.ndarray:
    """(count, ...) interpolation from start (exclusive) to end (inclusive): linear, or smoothstep (zero speed at
    both ends, so the compliant hand arrives without the servo's velocity lag)."""
    t = jnp.arange(1, count + 1) / count
    if smooth:
        t = t * t * (3 - 2 * t)
    t = t.reshape((count,) + (1,) * jnp.ndim(start))
    return jnp.asarray(start) + t * (jnp.asarray(end) - jnp.asarray(start))


@functools.partial(jax.jit, static_argnames=("config", "timing"))
def grasp_controls(position, rotation, width, config: GripperConfig, timing: Timing = Timing()) -> jnp.ndarray:
    """Settle at the pre-grasp pose, approach along the approach axis, close, hold: (T_grasp, 7)."""
    angles = hand_angles(rotation)
    start = pre_grasp_position(position, rotation, timing.pre_grasp)
    wide = approach_opening(width, config, timing)
    n_settle, n_in = timing.steps(timing.settle, config), timing.steps(timing.approach, config)
    n_close, n_hold = timing.steps(timing.close, config), timing.steps(timing.hold, config)
    pos = jnp.concatenate([jnp.broadcast_to(start, (n_settle, 3)), _ramp(start, position, n_in, smooth=True),
                           jnp.broadcast_to(position, (n_close + n_hold, 3))])
    closed = config.closed_opening  # below the stroke: the servo squeezes at its force cap
    opening = jnp.concatenate([jnp.full((n_settle + n_in,), wide), _ramp(wide, closed, n_close),
                               jnp.full((n_hold,), closed)])
    return controls(pos, jnp.broadcast_to(angles, (len(pos), 3)), opening)


def grasp_steps(config: GripperConfig, timing: Timing = Timing()) -> int:
    """Control steps of `grasp_controls` (static)."""
    return sum(timing.steps(s, config) for s in (timing.settle, timing.approach, timing.close, timing.hold))


def unwrap_angles(angles, reference=None) -> jnp.ndarray:
    """(L, 3) hinge angles made continuous along the path (and starting within pi of `reference`)."""
    angles = jnp.asarray(angles)
    if reference is not None:
        first = jnp.asarray(reference) + _wrap(angles[0] - jnp.asarray(reference))
        angles = angles.at[0].set(first)
    return jnp.unwrap(angles, axis=0)


@functools.partial(jax.jit, static_argnames=("steps",))
def path_controls(path, rotations, steps: int, *, opening: float, reference_angles=None) -> jnp.ndarray:
    """Follow (L, 3) grasp-point waypoints with (L, 3, 3) hand rotations in `steps` control steps: (steps, 7).

    `opening` is the finger target held throughout: `config.closed_opening` keeps a grasp squeezing at the grip
    force cap (0.0 would squeeze only finger_kp x width). The waypoints are spread evenly in time (equal time a segment: give evenly spaced waypoints for a constant
    speed); positions and unwrapped hinge angles are interpolated linearly between them. `reference_angles`
    (the angles the hand holds before the path) keeps the first target within pi of them.
    """
    if steps < 1:
        raise ValueError(f"steps must be >= 1, got {steps}")
    return _path_samples(path, rotations, jnp.arange(1, steps + 1) / steps, opening, reference_angles)


def segment_times(steps: int, length: int) -> np.ndarray:
    """(length,) float32 times 1/steps, 2/steps, ... along a path (past 1: its end) for `padded_path_controls`: the
    times `path_controls(..., steps)` samples."""
    if not 1 <= steps <= length:
        raise ValueError(f"segment_times needs 1 <= steps <= length, got steps={steps}, length={length}")
    return np.arange(1, length + 1, dtype=np.float32) / np.float32(steps)


@jax.jit
def padded_path_controls(path, rotations, times, *, opening: float, reference_angles=None) -> jnp.ndarray:
    """`path_controls` at given `times` (`segment_times(steps, length)`): (length, 7), whose first `steps` rows are
    `path_controls(path, rotations, steps, ...)` to float32 rounding (XLA folds that one's times as constants) and
    the rest repeat its last row. A receding-horizon segment's step count follows its length, and with it static
    every new count compiled a program (~0.5 s on the 2-core CPU); this compiles once a `length` (the caller rounds
    the count up and keeps the first `steps` rows)."""
    return _path_samples(path, rotations, times, opening, reference_angles)


def _path_samples(path, rotations, times, opening, reference_angles):
    """(len(times), 7) controls at `times` along the path (0: its start, 1 and beyond: its end); see path_controls."""
    path, rotations = jnp.asarray(path), jnp.asarray(rotations)
    if path.ndim != 2 or path.shape[1] != 3 or rotations.shape != (path.shape[0], 3, 3):
        raise ValueError(f"path must be (L, 3) with rotations (L, 3, 3), got {path.shape} and {rotations.shape}")
    angles = unwrap_angles(hand_angles(rotations), reference_angles)
    knots = jnp.linspace(0.0, 1.0, path.shape[0])
    values = jnp.concatenate([path, angles], axis=1)
    sampled = jnp.stack([jnp.interp(times, knots, values[:, k]) for k in range(6)], axis=1)
    return controls(sampled[:, :3], sampled[:, 3:], jnp.full(times.shape, opening))


@functools.partial(jax.jit, static_argnames=("config", "timing"))
def release_controls(position, rotation, config: GripperConfig, timing: Timing = Timing(),
                     reference_angles=None) -> jnp.ndarray:
    """Open the fingers at the final pose, then back off along the approach: (T_release, 7)."""
    angles = hand_angles(rotation)
    if reference_angles is not None:
        angles = jnp.asarray(reference_angles) + _wrap(angles - jnp.asarray(reference_angles))
    n_open, n_back = timing.steps(timing.release, config), timing.steps(timing.retreat, config)
    back = pre_grasp_position(position, rotation, timing.retreat_distance)
    pos = jnp.concatenate([jnp.broadcast_to(position, (n_open, 3)), _ramp(position, back, n_back, smooth=True)])
    opening = jnp.concatenate([_ramp(config.closed_opening, config.max_opening, n_open),
                               jnp.full((n_back,), config.max_opening)])
    return controls(pos, jnp.broadcast_to(angles, (len(pos), 3)), opening)


@functools.partial(jax.jit, static_argnames=("config", "path_steps", "timing", "release"))
def grasp_follow_release(position, rotation, width, path, rotations, config: GripperConfig, path_steps: int,
                         timing: Timing = Timing(), *, release: bool = True) -> jnp.ndarray:
    """The whole trial: grasp, follow (L, 3) `path` / (L, 3, 3) `rotations` (starting at the grasp), release."""
    grasp = grasp_controls(position, rotation, width, config, timing)
    follow = path_controls(path, rotations, path_steps, opening=config.closed_opening,
                           reference_angles=grasp[-1, 3:6])
    if not release:
        return jnp.concatenate([grasp, follow])
    end = release_controls(jnp.asarray(path)[-1], jnp.asarray(rotations)[-1], config, timing,
                           reference_angles=follow[-1, 3:6])
    return jnp.concatenate([grasp, follow, end])


def linear_path(start, direction, distance: float, count: int) -> jnp.ndarray:
    """(count, 3) evenly spaced points from `start` along unit `direction` over `distance` (a drawer pull)."""
    direction = jnp.asarray(direction) / jnp.linalg.norm(jnp.asarray(direction))
    return jnp.asarray(start) + jnp.linspace(0.0, distance, count)[:, None] * direction


def _wrap(angle):
    return (angle + jnp.pi) % (2 * jnp.pi) - jnp.pi
