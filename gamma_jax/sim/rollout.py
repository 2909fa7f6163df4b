"""One rollout, two engines: batched open-loop trials of the hand scene, native MuJoCo or MJX, one result type.

Inputs (both engines): `qpos` (B, nq) and `qvel` (B, nv) initial states (`initial_state` builds them from part
joint values and a hand pose) and `controls` (T, 7) shared or (B, T, 7) per trial, at the control rate
(`GripperConfig.control_dt`: each control is held for `control_substeps` physics steps). Output: a `Trajectory`
(flax.struct pytree; numpy arrays from the native engine, jax arrays from MJX) with one entry per control step.

Each entry is read from the sensors (`sim/gripper.py`) recorded by the last physics step of its control step:
MuJoCo evaluates sensors at the start of a step, so an entry describes the state one physics step (dt) before the
control step ends — the same instant in both engines. `qpos`/`qvel` are the state after the last step, to continue
a receding-horizon loop from (`initial_state` is not needed then: pass them back in).

    engine = make_rollout(gscene, "native")        # or "mjx"
    traj = engine(qpos, qvel, controls)            # Trajectory
    traj.part_values[:, -1, k]                     # final value of movable part k (scene.part_links order)

Guarded moves: `engine(qpos, qvel, controls, guard=forces)` with `forces` (B,) touch thresholds in N (inf: not
guarded). Once a trial's `touch` entry exceeds its threshold at control step t, its hand targets from step t + 1 on
are the hand joints' positions at the end of step t (the hand stops where it touched; the finger target still
follows `controls`). As a real arm's guarded approach stops on a force reading: a push's closed hand that meets a
surface early (a panel's hidden face, a perception error) stops there instead of driving on to its target.
"""

from __future__ import annotations

from typing import Callable

import jax.numpy as jnp
import numpy as np
from flax import struct

from gamma_jax.sim.gripper import NU, GripperScene

ENGINES = ("native", "mjx")


@struct.dataclass
class Observation:
    """What a trial records, at one instant (leading axes: batch, time)."""

    part_values: jnp.ndarray  # (..., K) joint value of each movable part (scene.part_links order)
    grasp_pos: jnp.ndarray  # (..., 3) world position of the TCP site (the grasp point between the pads)
    grasp_quat: jnp.ndarray  # (..., 4) world orientation of the hand frame (w, x, y, z)
    opening: jnp.ndarray  # (...) gap between the finger pads (m)
    touch: jnp.ndarray  # (...) normal contact force on the hand's pads and palm (N; gripper.TOUCH_SITES)


@struct.dataclass
class Trajectory:
    """A batch of trials: per control step observations (B, T, ...) and the final simulation state."""

    part_values: jnp.ndarray  # (B, T, K)
    grasp_pos: jnp.ndarray  # (B, T, 3)
    grasp_quat: jnp.ndarray  # (B, T, 4)
    opening: jnp.ndarray  # (B, T)
    touch: jnp.ndarray  # (B, T)
    qpos: jnp.ndarray  # (B, nq) after the last step
    qvel: jnp.ndarray  # (B, nv)

    @classmethod
    def from_observations(cls, obs: Observation, qpos, qvel) -> Trajectory:
        return cls(part_values=obs.part_values, grasp_pos=obs.grasp_pos, grasp_quat=obs.grasp_quat,
                   opening=obs.opening, touch=obs.touch, qpos=qpos, qvel=qvel)


def observe(gscene: GripperScene, sensordata) -> Observation:
    """Observation from (..., nsensordata) sensor values (numpy or jax)."""
    return Observation(part_values=sensordata[..., gscene.part_values], grasp_pos=sensordata[..., gscene.tcp_pos],
                       grasp_quat=sensordata[..., gscene.tcp_quat], opening=sensordata[..., gscene.opening],
                       touch=sensordata[..., gscene.touch].sum(-1))


def initial_state(gscene: GripperScene, hand_qpos, part_values=None, object_qpos=None) -> tuple[np.ndarray,
                                                                                               np.ndarray]:
    """(B, nq) qpos and zero (B, nv) qvel: the model's qpos0, the object's joints from `object_qpos` (B, nq)
    (e.g. `scene.sample_states`) or the movable parts from `part_values` (B, K), and the hand from `hand_qpos`
    (B, 8) (`primitives.start_qpos`). Raises ValueError on shapes or values outside the part joints' limits."""
    model = gscene.model
    hand_qpos = np.atleast_2d(np.asarray(hand_qpos, np.float64))
    if hand_qpos.shape[1] != len(gscene.hand_qpos) or not np.isfinite(hand_qpos).all():
        raise ValueError(f"hand_qpos must be finite (B, {len(gscene.hand_qpos)}), got shape {hand_qpos.shape}")
    batch = hand_qpos.shape[0]
    qpos = np.tile(model.qpos0, (batch, 1))
    if object_qpos is not None:
        object_qpos = np.broadcast_to(np.asarray(object_qpos, np.float64), (batch, model.nq))
        qpos[:] = object_qpos
    if part_values is not None:
        part_values = np.broadcast_to(np.asarray(part_values, np.float64), (batch, gscene.scene.num_parts))
        adr = model.jnt_qposadr[gscene.scene.part_joints]
        low, high = gscene.scene.state_low[adr], gscene.scene.state_high[adr]
        if (part_values < low - 1e-9).any() or (part_values > high + 1e-9).any():
            raise ValueError(f"part_values outside the part joints' ranges [{low.tolist()}, {high.tolist()}]")
        qpos[:, adr] = part_values
    qpos[:, gscene.hand_qpos] = hand_qpos
    return qpos, np.zeros((batch, model.nv))


def check_inputs(gscene: GripperScene, qpos, qvel, controls) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Shapes checked and controls broadcast to (B, T, 7); raises ValueError naming the argument."""
    model = gscene.model
    qpos, qvel, controls = np.asarray(qpos), np.asarray(qvel), np.asarray(controls)
    if qpos.ndim != 2 or qpos.shape[1] != model.nq:
        raise ValueError(f"qpos must be (B, {model.nq}), got {qpos.shape}")
    if qvel.shape != (qpos.shape[0], model.nv):
        raise ValueError(f"qvel must be ({qpos.shape[0]}, {model.nv}), got {qvel.shape}")
    if controls.ndim == 2:
        controls = np.broadcast_to(controls, (qpos.shape[0],) + controls.shape)
    if controls.ndim != 3 or controls.shape[0] != qpos.shape[0] or controls.shape[2] != NU or controls.shape[1] < 1:
        raise ValueError(f"controls must be (T, {NU}) or ({qpos.shape[0]}, T, {NU}), got {controls.shape}")
    for name, value in (("qpos", qpos), ("qvel", qvel), ("controls", controls)):
        if not np.isfinite(value).all():
            raise ValueError(f"{name} has non-finite values")
    return qpos, qvel, controls


def check_guard(guard, batch: int) -> np.ndarray | None:
    """None, or the (B,) touch thresholds of a guarded move (N; inf: not guarded); raises ValueError."""
    if guard is None:
        return None
    guard = np.asarray(guard, np.float64)
    guard = np.full(batch, float(guard)) if guard.ndim == 0 else guard
    if guard.shape != (batch,) or np.isnan(guard).any() or (guard <= 0).any():
        raise ValueError(f"guard must be {batch} positive touch thresholds (N; inf: not guarded), got {guard!r}")
    return guard


def make_rollout(gscene: GripperScene, engine: str = "native", **options) -> Callable[..., Trajectory]:
    """A callable (qpos, qvel, controls) -> Trajectory on `engine` ('native': mujoco.rollout over threads,
    `nthread` option; 'mjx': jit(vmap(scan(mjx.step)))). The native one holds a thread pool: `close()` it or use
    it as a context manager when done."""
    if engine == "native":
        from gamma_jax.sim.engine_native import NativeRollout

        return NativeRollout(gscene, **options)
    if engine == "mjx":
        from gamma_jax.sim.engine_mjx import MjxRollout

        return MjxRollout(gscene, **options)
    raise ValueError(f"unknown engine {engine!r}; expected one of {ENGINES}")
