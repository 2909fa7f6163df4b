"""The native MuJoCo engine of `sim/rollout.py`: `mujoco.rollout` over a persistent thread pool (the CPU path).

mujoco.rollout (3.17) takes full-physics initial states (B, nstate) and per physics step controls (B, nstep, nu),
runs the trials on `nthread` threads (one MjData each) and returns the state and sensordata after every step. Here
each control is repeated `control_substeps` times and the outputs are read at the last physics step of every
control step. float64 throughout.
"""

from __future__ import annotations

import os

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from gamma_jax.sim.gripper import GripperScene
from gamma_jax.sim.rollout import Trajectory, check_inputs, observe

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

    def __call__(self, qpos, qvel, controls) -> Trajectory:
        qpos, qvel, controls = check_inputs(self.gscene, qpos, qvel, controls)
        substeps = self.gscene.config.control_substeps
        per_step = np.ascontiguousarray(np.repeat(controls.astype(np.float64), substeps, axis=1))
        state, sensordata = self._pool.rollout(self.gscene.model, self._datas,
                                               self.initial_physics_state(qpos, qvel), per_step)
        sensordata = sensordata[:, substeps - 1::substeps]
        model = self.gscene.model
        last = state[:, -1]
        final_qpos, final_qvel = last[:, 1:1 + model.nq], last[:, 1 + model.nq:1 + model.nq + model.nv]
        return Trajectory.from_observations(observe(self.gscene, sensordata), final_qpos.copy(), final_qvel.copy())

    def close(self) -> None:
        self._pool.close()

    def __enter__(self) -> NativeRollout:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
