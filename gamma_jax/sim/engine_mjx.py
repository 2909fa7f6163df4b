"""The MJX engine of `sim/rollout.py`, written as mujoco_playground writes environments.

`MjxEnv.reset(rng, qpos, qvel) -> State` and `MjxEnv.step(state, action) -> State` are pure (jit/vmap them);
`State` is a pytree (the mjx.Data, the latest Observation, the PRNG key and the control-step count). One step holds
the 7-vector action (ctrl target positions) for `control_substeps` mjx.step calls. `MjxRollout` is
`jit(vmap(scan(step)))` over a batch of trials — the same inputs and `Trajectory` as the native engine.
float32 (JAX's default), so MJX and native agree to contact-solver tolerance, not bit for bit. A guarded move
(`rollout.py`) is closed loop inside the scan: the carry holds whether the trial has touched and where its hand stopped.
"""

from __future__ import annotations

import contextlib
import functools
import sys

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from gamma_jax.sim.gripper import GripperScene
from gamma_jax.sim.rollout import Observation, Trajectory, check_guard, check_inputs, observe

with contextlib.redirect_stdout(sys.stderr):  # mjx prints its optional-backend warnings to stdout
    from mujoco import mjx


@struct.dataclass
class State:
    """Simulation state of one trial (vmap adds a batch axis to every leaf)."""

    data: mjx.Data
    obs: Observation
    rng: jax.Array
    steps: jax.Array  # control steps taken


class MjxEnv:
    """The hand scene on MJX: pure reset/step over `State` (playground-style)."""

    def __init__(self, gscene: GripperScene, mjx_model: mjx.Model | None = None):
        self.gscene = gscene
        self.mjx_model = mjx.put_model(gscene.model) if mjx_model is None else mjx_model
        self.substeps = gscene.config.control_substeps

    def reset(self, rng: jax.Array, qpos: jax.Array, qvel: jax.Array | None = None, *, forward: bool = True) -> State:
        """State at qpos (nq,) / qvel (nv,), time 0. `forward` evaluates kinematics and sensors (mjx.forward) so
        `obs` is the initial observation; without it `obs` is zeros until the first step (the batched rollout skips
        it: mjx.step runs forward itself, and a separate forward would be a second large graph to compile)."""
        data = mjx.make_data(self.mjx_model)
        data = data.replace(qpos=jnp.asarray(qpos, data.qpos.dtype),
                            qvel=jnp.zeros_like(data.qvel) if qvel is None else jnp.asarray(qvel, data.qvel.dtype))
        if forward:
            data = mjx.forward(self.mjx_model, data)
        return State(data=data, obs=observe(self.gscene, data.sensordata), rng=rng, steps=jnp.zeros((), jnp.int32))

    def step(self, state: State, action: jax.Array) -> State:
        """Hold `action` (7,) for control_substeps physics steps; the observation is the last step's sensors."""
        data = state.data.replace(ctrl=jnp.asarray(action, state.data.ctrl.dtype))
        data = jax.lax.fori_loop(0, self.substeps, lambda _, d: mjx.step(self.mjx_model, d), data)
        rng, _ = jax.random.split(state.rng)
        return State(data=data, obs=observe(self.gscene, data.sensordata), rng=rng, steps=state.steps + 1)

    def rollout(self, state: State, controls: jax.Array, guard=jnp.inf) -> tuple[State, Observation]:
        """Scan `step` over (T, 7) controls: the final State and (T, ...) observations. `guard`: the touch force
        (N) after which the hand holds where it is (inf: open loop; see `rollout.py`)."""
        (final, _, _), obs = self.rollout_carry(self.start_carry(state, controls.dtype), controls, guard)
        return final, obs

    @staticmethod
    def start_carry(state: State, dtype=jnp.float32) -> tuple:
        """The scan's carry at the start of a rollout: (State, touched yet, the hand pose a guard holds)."""
        return state, jnp.zeros((), bool), jnp.zeros(6, dtype)

    def rollout_carry(self, carry: tuple, controls: jax.Array, guard=jnp.inf) -> tuple[tuple, Observation]:
        """`rollout` from a carry (`start_carry`) to the next carry: consecutive chunks of a horizon chain into
        exactly the rollout of the whole."""
        hand = jnp.asarray(self.gscene.hand_qpos[:6])

        def body(carry, action):
            current, touched, hold = carry
            action = jnp.where(touched, action.at[:6].set(hold), action)
            nxt = self.step(current, action)
            hold = jnp.where(touched, hold, nxt.data.qpos[hand].astype(hold.dtype))
            return (nxt, touched | (nxt.obs.touch > guard), hold), nxt.obs

        return jax.lax.scan(body, carry, controls)


class MjxRollout:
    """(qpos, qvel, controls) -> Trajectory: jit(vmap) of `MjxEnv.rollout` over the batch axis.

    The mjx.Model goes in as a jit argument, not a closure constant: its arrays are traced rather than folded into
    the program, and one compiled program serves any model of the same layout (e.g. other masses or frictions).
    A horizon of T control steps runs as ceil(T / C) calls of one compiled C-step program that carry the whole
    state (the guard's too): `chunk` C, or one call of T steps when `chunk` is None. Each batch size and C is its
    own compile (first calls of 68-87 s for a hand and a cabinet on an H100, `bench_rollout_gpu_mjx.md`), so a
    fixed `chunk` makes every T share one compile per batch size: what the manipulation benchmark needs, whose
    segments all differ in length. The last chunk then holds the last control for the T mod C padding steps, and
    the Trajectory has those steps too (T rounded up to a multiple of C)."""

    def __init__(self, gscene: GripperScene, seed: int = 0, chunk: int | None = None):
        if chunk is not None and (not isinstance(chunk, int) or chunk < 1):
            raise ValueError(f"MjxRollout chunk must be None or a positive number of control steps, got {chunk!r}")
        self.gscene = gscene
        self.env = MjxEnv(gscene)
        self.key = jax.random.key(seed)
        self.chunk = chunk
        self._start = jax.jit(functools.partial(_start, gscene))
        self._chunk = jax.jit(functools.partial(_chunk, gscene))

    def __call__(self, qpos, qvel, controls, guard=None) -> Trajectory:
        qpos, qvel, controls = check_inputs(self.gscene, qpos, qvel, controls)
        guard = check_guard(guard, len(qpos))
        guard = jnp.asarray(np.full(len(qpos), np.inf) if guard is None else guard, jnp.float32)
        keys = jax.random.split(self.key, len(qpos))
        qpos, qvel = jnp.asarray(qpos, jnp.float32), jnp.asarray(qvel, jnp.float32)
        chunk = self.chunk or controls.shape[1]
        pad = -controls.shape[1] % chunk
        controls = jnp.asarray(np.concatenate([controls, np.repeat(controls[:, -1:], pad, axis=1)], axis=1),
                               jnp.float32)
        carry, pieces = self._start(self.env.mjx_model, keys, qpos, qvel), []
        for first in range(0, controls.shape[1], chunk):
            carry, obs = self._chunk(self.env.mjx_model, carry, controls[:, first:first + chunk], guard)
            pieces.append(obs)
        obs = jax.tree.map(lambda *parts: jnp.concatenate(parts, axis=1), *pieces)
        return Trajectory.from_observations(obs, carry[0].data.qpos, carry[0].data.qvel)

    def close(self) -> None:
        """Nothing to release (symmetry with the native engine)."""

    def __enter__(self) -> MjxRollout:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def _start(gscene: GripperScene, mjx_model: mjx.Model, keys, qpos, qvel) -> tuple:
    env = MjxEnv(gscene, mjx_model)
    return jax.vmap(lambda key, q, v: env.start_carry(env.reset(key, q, v, forward=False)))(keys, qpos, qvel)


def _chunk(gscene: GripperScene, mjx_model: mjx.Model, carry, controls, guard) -> tuple:
    env = MjxEnv(gscene, mjx_model)
    return jax.vmap(env.rollout_carry)(carry, controls, guard)
