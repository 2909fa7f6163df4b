"""Optimal one-to-one assignment (the Hungarian problem), one module for every stage that matches things.

Two solvers over the same problem, minimising (or maximising) the summed cost of a one-to-one matching between the
rows and the columns of a rectangular cost matrix; min(R, C) pairs are returned, rows in increasing order:
- `solve_host`: scipy's `linear_sum_assignment` on numpy arrays. Evaluation uses it (predicted vs true parts on IoU).
- `solve`: optax's jittable, vmappable Hungarian algorithm. The manipulation refit uses it inside jit. Its indices
  are integers (no gradient): differentiate the matched cost with the indices held fixed (`matched_cost`).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
from optax import assignment as optax_assignment
from scipy.optimize import linear_sum_assignment

__all__ = ["solve_host", "solve", "matched_cost", "assignment_matrix"]


def solve_host(cost: np.ndarray, *, maximize: bool = False) -> tuple[np.ndarray, np.ndarray]:
    """(rows, cols) of the optimal assignment of a 2-D numpy cost; empty int arrays for an empty matrix."""
    cost = np.asarray(cost)
    if cost.ndim != 2:
        raise ValueError(f"assignment cost must be 2-D, got shape {cost.shape}")
    if cost.size == 0:
        return np.zeros(0, np.int64), np.zeros(0, np.int64)
    if not np.all(np.isfinite(cost)):
        raise ValueError("assignment cost has NaN or infinite entries")
    rows, cols = linear_sum_assignment(cost, maximize=maximize)
    return rows.astype(np.int64), cols.astype(np.int64)


@jax.jit
def _solve_min(cost: jax.Array) -> tuple[jax.Array, jax.Array]:
    rows, cols = optax_assignment.hungarian_algorithm(cost)
    order = jnp.argsort(rows)
    return rows[order], cols[order]


def solve(cost: jax.Array, *, maximize: bool = False) -> tuple[jax.Array, jax.Array]:
    """(rows, cols) of the optimal assignment of a 2-D cost, under jit and vmap (batch with `jax.vmap(solve)`).

    Both index arrays have min(R, C) entries, sorted by row.
    """
    cost = jnp.asarray(cost)
    if cost.ndim != 2:
        raise ValueError(f"assignment cost must be 2-D, got shape {cost.shape}")
    return _solve_min(-cost if maximize else cost)


def matched_cost(cost: jax.Array, rows: jax.Array, cols: jax.Array) -> jax.Array:
    """Sum of the cost over the given pairs: differentiable in `cost`, the indices held fixed."""
    return jnp.sum(cost[rows, cols])


def assignment_matrix(shape: tuple[int, int], rows: jax.Array, cols: jax.Array) -> jax.Array:
    """The 0/1 matrix C of the assignment (C[r, c] = 1 for each pair), as the paper writes its loss."""
    return jnp.zeros(shape, jnp.float32).at[rows, cols].set(1.0)
