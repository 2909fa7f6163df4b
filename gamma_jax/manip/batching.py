"""Refits batched across executions: drive one or many `execute.execute_steps` generators, each of which yields its
segment's refit as a `RefitRequest` and is sent the `RefitResult` back.

Why: an execution runs the trials of one object (one compiled MuJoCo model), so its refit batch is an object's
5-25 trials. On an accelerator the refit's cost is its sequential depth (400 Adam steps, a Hungarian solve every
10), not its width: one `refit_batch` of every object's trials in a round costs about what one object's did.
`run_together` steps several objects' executions in lockstep (all have the same segments) and refits every
request of a round in one call; `run_alone` refits each request by itself (what `execute.execute` does).
Each trial's refit is computed independently inside the vmap, so the two drivers agree up to float rounding, which
the physics of later segments may amplify (as any change of batch layout does; tests/manip/test_batching.py).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from gamma_jax.manip.refit import RefitConfig, refit_batch
from gamma_jax.manip.types import JointEstimate


def padded_size(batch: int) -> int:
    """The batch size an execution or a refit runs: a power of two up to 8, then a multiple of 8, so that batches of
    different trial counts reuse a few compiled planner/refit shapes instead of one per count."""
    if batch <= 8:
        return 1 << max(batch - 1, 0).bit_length()
    return -(-batch // 8) * 8


@struct.dataclass
class RefitRequest:
    """One segment's refit of a batch of B trials: `refit_batch`'s arguments."""

    joints: JointEstimate  # (B,) psi to refit from
    start_points: jax.Array  # (B, 3)
    actual_points: jax.Array  # (B, T, 3) every point recorded so far, padded
    valid: jax.Array  # (B, T)
    priors: JointEstimate  # (B,) the MAP prior's psi


def refit_request(request: RefitRequest, config: RefitConfig):
    return refit_batch(request.joints, request.start_points, request.actual_points, request.valid, config=config,
                       priors=request.priors)


def run_alone(steps, config: RefitConfig):
    """Run one `execute_steps` generator to its end, refitting each request by itself; returns its Execution."""
    try:
        request = next(steps)
        while True:
            request = steps.send(refit_request(request, config))
    except StopIteration as stop:
        return stop.value


def _concatenate(requests: list[RefitRequest], size: int) -> RefitRequest:
    """The requests' trials in one batch, padded to `size` with copies of the last trial."""
    def join(*leaves):
        leaves = [jnp.asarray(x) for x in leaves]
        total = sum(len(x) for x in leaves)
        return jnp.concatenate(leaves + [jnp.repeat(leaves[-1][-1:], size - total, axis=0)], axis=0)

    return jax.tree.map(join, *requests)


def run_together(steps: list, config: RefitConfig) -> list:
    """Run several `execute_steps` generators in lockstep; each round, every unfinished one's request joins one
    `refit_batch` (padded to `padded_size` of the round's trials) and gets its own rows of the result back.
    Returns their Executions in order."""
    results = [None] * len(steps)
    pending: dict[int, RefitRequest] = {}

    def advance(i: int, sent) -> None:
        try:
            pending[i] = next(steps[i]) if sent is None else steps[i].send(sent)
        except StopIteration as stop:
            results[i] = stop.value

    for i in range(len(steps)):
        advance(i, None)
    while pending:
        round_ = sorted(pending.items())
        pending = {}
        sizes = [len(np.asarray(r.start_points)) for _, r in round_]
        merged = refit_request(_concatenate([r for _, r in round_], padded_size(sum(sizes))), config)
        offsets = np.cumsum([0] + sizes)
        for (i, _), lo, hi in zip(round_, offsets[:-1], offsets[1:]):
            advance(i, jax.tree.map(lambda x, lo=lo, hi=hi: x[lo:hi], merged))
    return results
