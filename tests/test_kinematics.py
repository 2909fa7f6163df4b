"""Tests for gamma_jax.kinematics: float64 numpy references, finite-difference gradients, vmap, degenerate inputs."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

from gamma_jax import kinematics as kin
from gamma_jax.types import JointType

RTOL32 = 1e-4
ATOL32 = 1e-5


def _rng(seed: int = 0) -> np.random.Generator:
    return np.random.default_rng(seed)


def _random_axis(rng: np.random.Generator) -> np.ndarray:
    """A random, deliberately non-unit axis."""
    return rng.normal(size=3) * rng.uniform(0.1, 3.0)


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v)


# ---------------------------------------------------------------------------------------------------------------
# Independent float64 numpy references
# ---------------------------------------------------------------------------------------------------------------


def ref_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Matrix exponential of the skew matrix: independent of the closed-form Rodrigues formula."""
    u = _unit(np.asarray(axis, np.float64))
    k = np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]], [-u[1], u[0], 0]])
    return scipy.linalg.expm(k * angle)


def ref_line_distance(p1, d1, p2, d2) -> float:
    """Closest points by least squares over the two line parameters."""
    a = np.stack([d1, -d2], axis=1)
    params, *_ = np.linalg.lstsq(a, p2 - p1, rcond=None)
    return float(np.linalg.norm(p1 + params[0] * d1 - p2 - params[1] * d2))


def ref_axis_error(pred, true, fold: bool) -> float:
    cos = np.dot(pred, true) / (np.linalg.norm(pred) * np.linalg.norm(true))
    if fold:
        cos = abs(cos)
    return float(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))


def ref_projection(points, axis, origin) -> np.ndarray:
    u = _unit(axis)
    feet = origin + ((points - origin) @ u)[:, None] * u
    return feet - points


# ---------------------------------------------------------------------------------------------------------------
# Agreement with the references
# ---------------------------------------------------------------------------------------------------------------


def test_rodrigues_matches_matrix_exponential():
    rng = _rng(1)
    for _ in range(10):
        axis, angle = _random_axis(rng), rng.uniform(-2 * np.pi, 2 * np.pi)
        got = kin.rodrigues(jnp.asarray(axis, jnp.float32), jnp.float32(angle))
        assert got.dtype == jnp.float32
        np.testing.assert_allclose(np.asarray(got), ref_rotation(axis, angle), rtol=RTOL32, atol=ATOL32)


def test_trajectories_match_reference():
    rng = _rng(2)
    points = rng.normal(size=(50, 3))
    axis, origin = _random_axis(rng), rng.normal(size=3)
    angles = rng.uniform(-np.pi, np.pi, size=7)
    got = np.asarray(kin.revolute_trajectory(points, axis, origin, angles))
    want = np.stack([(points - origin) @ ref_rotation(axis, a).T + origin for a in angles])
    assert got.shape == (7, 50, 3)
    np.testing.assert_allclose(got, want, rtol=RTOL32, atol=1e-4)

    distances = rng.uniform(-1, 1, size=5)
    got = np.asarray(kin.prismatic_trajectory(points, axis, distances))
    want = points[None] + distances[:, None, None] * _unit(axis)
    assert got.shape == (5, 50, 3)
    np.testing.assert_allclose(got, want, rtol=RTOL32, atol=ATOL32)


def test_scalar_value_gives_single_frame():
    points = np.eye(3)
    got = kin.revolute_trajectory(points, np.array([0.0, 0.0, 1.0]), np.zeros(3), 0.5 * np.pi)
    assert got.shape == (3, 3)
    np.testing.assert_allclose(np.asarray(got), [[0, 1, 0], [-1, 0, 0], [0, 0, 1]], atol=1e-6)


def test_axis_errors_and_line_distance_match_reference():
    rng = _rng(3)
    pred, true = rng.normal(size=(20, 3)), rng.normal(size=(20, 3))
    folded = np.asarray(kin.axis_angle_error_deg(pred, true))
    unfolded = np.asarray(kin.axis_angle_error_unfolded_deg(pred, true))
    assert folded.shape == unfolded.shape == (20,)
    np.testing.assert_allclose(folded, [ref_axis_error(a, b, True) for a, b in zip(pred, true)], atol=1e-3)
    np.testing.assert_allclose(unfolded, [ref_axis_error(a, b, False) for a, b in zip(pred, true)], atol=1e-3)
    assert np.all((folded >= 0) & (folded <= 90)) and np.all((unfolded >= 0) & (unfolded <= 180))

    p1, d1, p2, d2 = (rng.normal(size=(20, 3)) for _ in range(4))
    got = np.asarray(kin.line_distance(p1, d1, p2, d2))
    want = [ref_line_distance(*args) for args in zip(p1, d1, p2, d2)]
    np.testing.assert_allclose(got, want, rtol=1e-4, atol=1e-5)


def test_projection_matches_reference():
    rng = _rng(4)
    points, axis, origin = rng.normal(size=(40, 3)), _random_axis(rng), rng.normal(size=3)
    got = np.asarray(kin.point_to_axis_projection(points, axis, origin))
    np.testing.assert_allclose(got, ref_projection(points, axis, origin), rtol=RTOL32, atol=ATOL32)


def test_dtypes_follow_inputs():
    axis = np.array([0.3, -0.2, 1.0])
    assert kin.rodrigues(axis.astype(np.float32), 0.3).dtype == jnp.float32
    assert kin.rodrigues(np.array([0, 0, 1]), 0).dtype == jnp.float32  # integers -> default float
    half = kin.rodrigues(jnp.asarray(axis, jnp.bfloat16), jnp.bfloat16(0.3))
    assert half.dtype == jnp.bfloat16 and bool(jnp.all(jnp.isfinite(half)))
    with jax.enable_x64(True):
        rot = kin.rodrigues(axis, 0.3)
        assert rot.dtype == jnp.float64
        np.testing.assert_allclose(np.asarray(rot), ref_rotation(axis, 0.3), rtol=1e-12, atol=1e-12)
        assert kin.line_distance(np.zeros(3), axis, np.ones(3), -axis).dtype == jnp.float64


# ---------------------------------------------------------------------------------------------------------------
# Gradients against central finite differences (float64)
# ---------------------------------------------------------------------------------------------------------------


def _central_difference(fn, x: np.ndarray, step: float = 1e-6) -> np.ndarray:
    grad = np.zeros_like(x)
    for i in range(x.size):
        bump = np.zeros_like(x)
        bump.flat[i] = step
        grad.flat[i] = (float(fn(x + bump)) - float(fn(x - bump))) / (2 * step)
    return grad


def test_gradients_match_finite_differences():
    rng = _rng(5)
    with jax.enable_x64(True):
        points = jnp.asarray(rng.normal(size=(12, 3)))
        weights = jnp.asarray(rng.normal(size=(4, 12, 3)))
        angles = jnp.asarray(rng.uniform(-1.5, 1.5, size=4))
        true_axis, true_origin = jnp.asarray(_random_axis(rng)), jnp.asarray(rng.normal(size=3))

        @jax.jit  # one program for the 24 finite-difference evaluations (op by op: ~60 one-op compiles)
        def loss(axis, origin):
            revolute = jnp.sum(weights * kin.revolute_trajectory(points, axis, origin, angles))
            prismatic = jnp.sum(weights * kin.prismatic_trajectory(points, axis, angles))
            projection = jnp.sum(jnp.square(kin.point_to_axis_projection(points, axis, origin)))
            metrics = kin.axis_angle_error_deg(axis, true_axis) + kin.line_distance(origin, axis, true_origin, true_axis)
            return revolute + prismatic + projection + 0.1 * metrics

        axis, origin = _random_axis(rng), rng.normal(size=3)
        grad_axis, grad_origin = jax.jit(jax.grad(loss, argnums=(0, 1)))(jnp.asarray(axis), jnp.asarray(origin))
        fd_axis = _central_difference(lambda a: loss(jnp.asarray(a), jnp.asarray(origin)), axis)
        fd_origin = _central_difference(lambda o: loss(jnp.asarray(axis), jnp.asarray(o)), origin)
        np.testing.assert_allclose(np.asarray(grad_axis), fd_axis, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.asarray(grad_origin), fd_origin, rtol=1e-5, atol=1e-6)


# ---------------------------------------------------------------------------------------------------------------
# vmap over a mixed batch of joint types
# ---------------------------------------------------------------------------------------------------------------


def test_vmap_mixed_joint_types_equals_per_element():
    rng = _rng(6)
    types = jnp.array([JointType.REVOLUTE, JointType.PRISMATIC, JointType.STATIC, JointType.PRISMATIC, JointType.REVOLUTE, 7])
    batch = len(types)
    points = jnp.asarray(rng.normal(size=(batch, 30, 3)), jnp.float32)
    axes = jnp.asarray(rng.normal(size=(batch, 3)), jnp.float32)
    origins = jnp.asarray(rng.normal(size=(batch, 3)), jnp.float32)
    values = jnp.asarray(rng.uniform(-1, 1, size=(batch, 5)), jnp.float32)
    batched = jax.vmap(kin.joint_trajectory)(types, points, axes, origins, values)
    assert batched.shape == (batch, 5, 30, 3)
    for i in range(batch):
        single = kin.joint_trajectory(types[i], points[i], axes[i], origins[i], values[i])
        np.testing.assert_allclose(np.asarray(batched[i]), np.asarray(single), rtol=1e-6, atol=1e-6)
        if int(types[i]) == JointType.REVOLUTE:
            want = kin.revolute_trajectory(points[i], axes[i], origins[i], values[i])
        elif int(types[i]) == JointType.PRISMATIC:
            want = kin.prismatic_trajectory(points[i], axes[i], values[i])
        else:  # static and unknown codes leave the points in place
            want = jnp.broadcast_to(points[i], (5, 30, 3))
        np.testing.assert_allclose(np.asarray(batched[i]), np.asarray(want), rtol=1e-6, atol=1e-6)
    # Mixed batches differentiate too.
    grads = jax.grad(lambda a: jnp.sum(jax.vmap(kin.joint_trajectory)(types, points, a, origins, values)))(axes)
    assert bool(jnp.all(jnp.isfinite(grads)))


# ---------------------------------------------------------------------------------------------------------------
# Degenerate inputs: documented values, finite gradients
# ---------------------------------------------------------------------------------------------------------------


def _all_finite(tree) -> bool:
    return all(bool(jnp.all(jnp.isfinite(leaf))) for leaf in jax.tree_util.tree_leaves(tree))


def test_zero_vectors_normalise_to_zero_with_finite_gradient():
    zero = jnp.zeros(3)
    assert np.array_equal(np.asarray(kin.safe_normalize(zero)), np.zeros(3))
    assert float(kin.safe_norm(zero)) == 0.0
    assert _all_finite(jax.jacobian(kin.safe_normalize)(zero))
    assert _all_finite(jax.grad(kin.safe_norm)(zero))
    np.testing.assert_allclose(np.asarray(kin.safe_normalize(jnp.array([0.0, 3.0, 4.0]))), [0, 0.6, 0.8], atol=1e-7)


def test_zero_axis_is_identity_and_no_motion():
    zero = jnp.zeros(3)
    points = jnp.asarray(_rng(7).normal(size=(10, 3)), jnp.float32)
    origin, values = jnp.array([0.5, -0.2, 1.0]), jnp.array([0.3, 1.2])
    np.testing.assert_array_equal(np.asarray(kin.rodrigues(zero, 1.0)), np.eye(3))
    for joint in (JointType.REVOLUTE, JointType.PRISMATIC):
        moved = kin.joint_trajectory(joint, points, zero, origin, values)
        np.testing.assert_allclose(np.asarray(moved), np.broadcast_to(points, (2, 10, 3)), atol=1e-7)
        grads = jax.grad(lambda a, q: jnp.sum(kin.joint_trajectory(joint, points, a, q, values)), (0, 1))(zero, origin)
        assert _all_finite(grads)
    assert _all_finite(jax.jacobian(kin.rodrigues)(zero, 1.0))
    # A zero axis reduces the line to its origin point.
    projection = kin.point_to_axis_projection(points, zero, origin)
    np.testing.assert_allclose(np.asarray(projection), np.asarray(origin - points), atol=1e-6)
    assert _all_finite(jax.grad(lambda a: jnp.sum(kin.point_to_axis_projection(points, a, origin)))(zero))


@pytest.mark.parametrize("error_fn", [kin.axis_angle_error_deg, kin.axis_angle_error_unfolded_deg])
def test_axis_error_of_zero_vectors_is_90(error_fn):
    zero, axis = jnp.zeros(3), jnp.array([0.0, 0.0, 2.0])
    for pred, true in ((zero, axis), (axis, zero), (zero, zero)):
        assert float(error_fn(pred, true)) == pytest.approx(90.0)
        assert _all_finite(jax.grad(error_fn, argnums=(0, 1))(pred, true))
    # Identical and opposite axes: exact values, finite gradients despite the zero cross product.
    assert _all_finite(jax.grad(error_fn, argnums=(0, 1))(axis, axis))
    assert _all_finite(jax.grad(error_fn, argnums=(0, 1))(axis, -axis))


def test_line_distance_parallel_identical_and_degenerate():
    up = jnp.array([0.0, 0.0, 1.0])
    p1, p2 = jnp.array([0.0, 0.0, 0.0]), jnp.array([3.0, 4.0, 7.0])
    assert float(kin.line_distance(p1, up, p2, up)) == pytest.approx(5.0, rel=1e-6)  # parallel
    assert float(kin.line_distance(p1, up, p2, -2.5 * up)) == pytest.approx(5.0, rel=1e-6)  # anti-parallel
    assert float(kin.line_distance(p1, up, p1 + 2.0 * up, up)) == pytest.approx(0.0, abs=1e-7)  # identical
    x_axis = jnp.array([1.0, 0.0, 0.0])
    assert float(kin.line_distance(p2, jnp.zeros(3), p1, x_axis)) == pytest.approx(np.hypot(4.0, 7.0), rel=1e-6)
    assert float(kin.line_distance(p1, x_axis, p2, jnp.zeros(3))) == pytest.approx(np.hypot(4.0, 7.0), rel=1e-6)
    assert float(kin.line_distance(p1, jnp.zeros(3), p2, jnp.zeros(3))) == pytest.approx(np.sqrt(74.0), rel=1e-6)
    cases = [
        (p1, up, p2, up),
        (p1, up, p1 + 2.0 * up, up),
        (p1, up, p1, up),
        (p1, jnp.zeros(3), p2, up),
        (p1, jnp.zeros(3), p1, jnp.zeros(3)),
    ]
    for case in cases:
        assert _all_finite(jax.grad(kin.line_distance, argnums=(0, 1, 2, 3))(*case))
    # Skew lines: x axis at z = 0 and y axis at z = 2 are 2 apart.
    assert float(kin.line_distance(p1, x_axis, jnp.array([0.0, 5.0, 2.0]), jnp.array([0.0, 1.0, 0.0]))) == (
        pytest.approx(2.0, rel=1e-6)
    )


# ---------------------------------------------------------------------------------------------------------------
# Properties
# ---------------------------------------------------------------------------------------------------------------


def test_rotations_are_orthonormal_with_unit_determinant():
    rng = _rng(8)
    axes = jnp.asarray(rng.normal(size=(16, 3)), jnp.float32)
    angles = jnp.asarray(rng.uniform(-10, 10, size=16), jnp.float32)
    rotations = jax.vmap(kin.rodrigues)(axes, angles)
    eye = np.broadcast_to(np.eye(3), (16, 3, 3))
    np.testing.assert_allclose(np.asarray(rotations @ jnp.swapaxes(rotations, -1, -2)), eye, atol=1e-5)
    np.testing.assert_allclose(np.asarray(jnp.linalg.det(rotations)), np.ones(16), atol=1e-5)
    # The axis is fixed by its rotation, and the length of the axis does not matter.
    np.testing.assert_allclose(np.asarray(jnp.einsum("bij,bj->bi", rotations, axes)), np.asarray(axes), atol=1e-5)
    np.testing.assert_allclose(np.asarray(kin.rodrigues(7.0 * axes[0], angles[0])), np.asarray(rotations[0]), atol=1e-6)


def test_revolute_keeps_distance_to_axis_and_prismatic_moves_along_it():
    rng = _rng(9)
    points = jnp.asarray(rng.normal(size=(25, 3)), jnp.float32)
    axis, origin = jnp.asarray(_random_axis(rng), jnp.float32), jnp.asarray(rng.normal(size=3), jnp.float32)
    angles = jnp.linspace(-3.0, 3.0, 6)
    before = kin.safe_norm(kin.point_to_axis_projection(points, axis, origin))
    frames = kin.revolute_trajectory(points, axis, origin, angles)
    after = jax.vmap(lambda frame: kin.safe_norm(kin.point_to_axis_projection(frame, axis, origin)))(frames)
    np.testing.assert_allclose(np.asarray(after), np.broadcast_to(np.asarray(before), (6, 25)), atol=1e-5)
    slid = kin.prismatic_trajectory(points, axis, jnp.array([0.7]))[0]
    np.testing.assert_allclose(np.asarray(kin.safe_norm(slid - points)), np.full(25, 0.7), atol=1e-6)


def test_projection_lands_on_axis_perpendicularly():
    rng = _rng(10)
    points = jnp.asarray(rng.normal(size=(30, 3)) * 2.0, jnp.float32)
    axis, origin = jnp.asarray(_random_axis(rng), jnp.float32), jnp.asarray(rng.normal(size=3), jnp.float32)
    projection = kin.point_to_axis_projection(points, axis, origin)
    feet = points + projection
    # Each foot lies on the axis: its own projection onto the axis is zero.
    np.testing.assert_allclose(np.asarray(kin.safe_norm(kin.point_to_axis_projection(feet, axis, origin))), 0, atol=1e-5)
    np.testing.assert_allclose(np.asarray(projection @ kin.safe_normalize(axis)), 0, atol=1e-5)


def test_axis_error_sign_and_tilt():
    rng = _rng(11)
    for _ in range(5):
        u = jnp.asarray(_random_axis(rng), jnp.float32)
        assert float(kin.axis_angle_error_deg(u, -u)) == pytest.approx(0.0, abs=1e-3)
        assert float(kin.axis_angle_error_unfolded_deg(u, -u)) == pytest.approx(180.0, abs=1e-3)
        assert float(kin.axis_angle_error_deg(u, 3.0 * u)) == pytest.approx(0.0, abs=1e-3)
        perpendicular = jnp.cross(u, jnp.asarray(rng.normal(size=3), jnp.float32))
        tilted = kin.rodrigues(perpendicular, jnp.deg2rad(10.0)) @ u
        assert float(kin.axis_angle_error_deg(tilted, u)) == pytest.approx(10.0, abs=1e-3)
        assert float(kin.axis_angle_error_unfolded_deg(tilted, u)) == pytest.approx(10.0, abs=1e-3)
        assert float(kin.axis_angle_error_deg(-tilted, u)) == pytest.approx(10.0, abs=1e-3)
        assert float(kin.axis_angle_error_unfolded_deg(-tilted, u)) == pytest.approx(170.0, abs=1e-3)
        assert float(kin.axis_angle_error_deg(perpendicular, u)) == pytest.approx(90.0, abs=1e-3)
