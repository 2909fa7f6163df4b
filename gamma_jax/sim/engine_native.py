"""The native MuJoCo engine of `sim/rollout.py`: `mujoco.rollout` over a persistent thread pool (the CPU path).

mujoco.rollout (3.17) takes full-physics initial states (B, nstate) and per physics step controls (B, nstep, nu),
runs the trials on `nthread` threads (one MjData each) and returns the state and sensordata after every step. Here
each control is repeated `control_substeps` times and the outputs are read at the last physics step of every
control step. float64 throughout. A guarded move (`rollout.py`) runs in two passes, exact for its one switch: the
whole sequence open loop, then each trial that touched at step t < T - 1 again from its state at the end of step t
with the hand held there, spliced in.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from gamma_jax.sim.gripper import GripperScene
from gamma_jax.sim.rollout import Trajectory, check_guard, check_inputs, observe

FULL_PHYSICS = mujoco.mjtState.mjSTATE_FULLPHYSICS


def usable_cpus() -> int:
    """CPUs this process may run on (its affinity mask: `taskset` shares a machine between processes)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


class NativeRollout:
    """(qpos, qvel, controls) -> Trajectory with mujoco.rollout; holds the thread pool and per-thread MjData."""

    def __init__(self, gscene: GripperScene, nthread: int | None = None):
        self.gscene = gscene
        self.nthread = int(nthread or usable_cpus())
        if self.nthread < 1:
            raise ValueError(f"nthread must be >= 1, got {nthread}")
        self._datas = [mujoco.MjData(gscene.model) for _ in range(self.nthread)]
        self._pool = mj_rollout.Rollout(nthread=self.nthread)

    def initial_physics_state(self, qpos: np.ndarray, qvel: np.ndarray) -> np.ndarray:
        """(B, nstate) full-physics states at time 0 from qpos/qvel (everything else from the model's defaults)."""
        model, data = self.gscene.model, self._datas[0]
        mujoco.mj_resetData(model, data)
        states = np.empty((len(qpos), mujoco.mj_stateSize(model, FULL_PHYSICS)))
        for b in range(len(qpos)):
            data.qpos[:], data.qvel[:], data.time = qpos[b], qvel[b], 0.0
            mujoco.mj_getState(model, data, states[b], FULL_PHYSICS)
        return states

    def _run(self, states: np.ndarray, controls: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(B, T, nstate) states and (B, T, nsensordata) sensors at the end of each control step, from (B, nstate)
        full-physics `states` under (B, T, 7) controls."""
        substeps = self.gscene.config.control_substeps
        per_step = np.ascontiguousarray(np.repeat(controls.astype(np.float64), substeps, axis=1))
        state, sensordata = self._pool.rollout(self.gscene.model, self._datas, states, per_step)
        return state[:, substeps - 1::substeps], sensordata[:, substeps - 1::substeps]

    def __call__(self, qpos, qvel, controls, guard=None) -> Trajectory:
        qpos, qvel, controls = check_inputs(self.gscene, qpos, qvel, controls)
        guard = check_guard(guard, len(qpos))
        state, sensordata = self._run(self.initial_physics_state(qpos, qvel), controls)
        if guard is not None:
            self._splice_guarded(state, sensordata, controls, guard)
        model = self.gscene.model
        last = state[:, -1]
        final_qpos, final_qvel = last[:, 1:1 + model.nq], last[:, 1 + model.nq:1 + model.nq + model.nv]
        return Trajectory.from_observations(observe(self.gscene, sensordata), final_qpos.copy(), final_qvel.copy())

    def _splice_guarded(self, state, sensordata, controls, guard) -> None:
        """Rerun, in place, each trial's steps after its first touch above `guard` with the hand held there."""
        steps = controls.shape[1]
        hit = observe(self.gscene, sensordata).touch > guard[:, None]
        first = np.where(hit.any(axis=1), hit.argmax(axis=1), steps)
        redo = np.nonzero(first < steps - 1)[0]
        if len(redo) == 0:
            return
        start = first[redo]
        tail = steps - 1 - start.min()
        hand = 1 + self.gscene.hand_qpos[:6]  # full-physics state: [time, qpos, qvel, ...]
        held = np.empty((len(redo), tail, controls.shape[2]))
        for row, (b, t) in enumerate(zip(redo, start)):
            fingers = controls[b, t + 1:, 6]
            held[row, :, :6] = state[b, t, hand]
            held[row, :, 6] = np.concatenate([fingers, np.repeat(fingers[-1:], tail - len(fingers))])
        new_state, new_sensors = self._run(np.ascontiguousarray(state[redo, start]), held)
        for row, (b, t) in enumerate(zip(redo, start)):
            state[b, t + 1:] = new_state[row, :steps - 1 - t]
            sensordata[b, t + 1:] = new_sensors[row, :steps - 1 - t]

    def close(self) -> None:
        self._pool.close()

    def __enter__(self) -> NativeRollout:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
