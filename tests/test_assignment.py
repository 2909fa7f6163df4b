"""The jittable and host assignment solvers against scipy's linear_sum_assignment, and the JointType vocabulary."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy.optimize import linear_sum_assignment

from gamma_jax import assignment
from gamma_jax.types import NUM_CLASSES, JointType


@pytest.mark.parametrize("shape", [(5, 5), (3, 7), (7, 3), (1, 4), (6, 6)])
def test_jittable_solver_matches_scipy(shape):
    rng = np.random.default_rng(sum(shape))
    for _ in range(5):
        cost = rng.uniform(size=shape).astype(np.float32)
        rows, cols = assignment.solve(jnp.asarray(cost))
        ref_rows, ref_cols = linear_sum_assignment(cost)
        assert len(rows) == min(shape)
        assert len(set(np.asarray(cols).tolist())) == len(cols)  # one-to-one
        np.testing.assert_allclose(cost[np.asarray(rows), np.asarray(cols)].sum(), cost[ref_rows, ref_cols].sum(),
                                   rtol=1e-5)


def test_maximize_and_host_solver_agree():
    rng = np.random.default_rng(3)
    cost = rng.uniform(size=(4, 6))
    h_rows, h_cols = assignment.solve_host(cost, maximize=True)
    j_rows, j_cols = assignment.solve(jnp.asarray(cost, jnp.float32), maximize=True)
    np.testing.assert_allclose(cost[h_rows, h_cols].sum(), cost[np.asarray(j_rows), np.asarray(j_cols)].sum(),
                               rtol=1e-5)
    best = max(sum(cost[r, c] for r, c in zip(range(4), perm)) for perm in itertools.permutations(range(6), 4))
    np.testing.assert_allclose(cost[h_rows, h_cols].sum(), best)


def test_solver_vmaps_and_matrix_sums():
    rng = np.random.default_rng(0)
    costs = jnp.asarray(rng.uniform(size=(8, 4, 5)), jnp.float32)
    rows, cols = jax.vmap(assignment.solve)(costs)
    for b in range(8):
        one_rows, one_cols = assignment.solve(costs[b])
        np.testing.assert_array_equal(rows[b], one_rows)
        np.testing.assert_array_equal(cols[b], one_cols)
    matrix = assignment.assignment_matrix((4, 5), rows[0], cols[0])
    assert float(matrix.sum()) == 4.0 and float(matrix.sum(axis=1).max()) == 1.0
    np.testing.assert_allclose(float(jnp.sum(matrix * costs[0])),
                               float(assignment.matched_cost(costs[0], rows[0], cols[0])), rtol=1e-6)


def test_bad_costs_are_refused():
    assert [a.size for a in assignment.solve_host(np.zeros((0, 3)))] == [0, 0]
    with pytest.raises(ValueError, match="2-D"):
        assignment.solve_host(np.zeros(3))
    with pytest.raises(ValueError, match="NaN"):
        assignment.solve_host(np.array([[np.nan, 1.0]]))
    with pytest.raises(ValueError, match="2-D"):
        assignment.solve(jnp.zeros((2, 2, 2)))


def test_joint_type_vocabulary():
    import mujoco

    assert NUM_CLASSES == 3
    assert JointType.parse("revolute") is JointType.REVOLUTE
    assert JointType.parse("continuous") is JointType.REVOLUTE
    assert JointType.parse(2) is JointType.PRISMATIC
    assert JointType.from_mujoco(mujoco.mjtJoint.mjJNT_SLIDE) is JointType.PRISMATIC
    assert JointType.REVOLUTE.to_mujoco() == mujoco.mjtJoint.mjJNT_HINGE
    assert JointType.PRISMATIC.label == "prismatic"
    with pytest.raises(ValueError, match="'screw'"):
        JointType.parse("screw")
    with pytest.raises(ValueError, match="neither a hinge"):
        JointType.from_mujoco(mujoco.mjtJoint.mjJNT_FREE)
