"""The robust refit (issue 13: the refit must shrink the modeling error): the bounded MAP prior toward the network's
estimate and the held-out acceptance keep a correct estimate where the paper's loss alone drifts (short noisy arcs,
a sliding contact), and leave the paper's loss exactly when switched off. The wrong-start recoveries (20 deg / 10 cm
off, fixed by a trial-long arc) are tests/manip/test_refit.py's, run there with the shipped (robust) defaults."""

import jax.numpy as jnp
import numpy as np
import pytest

from gamma_jax.kinematics import axis_angle_error_deg, revolute_trajectory
from gamma_jax.manip.refit import (RefitConfig, holdout_masks, path_residual, prior_penalty, prior_strength,
                                   refit_batch, refit_jit)
from gamma_jax.manip.types import JointEstimate, stack, unstack
from gamma_jax.types import JointType

H = 40  # the execution loop's buffer: 5 segments of 8 points
PAPER = RefitConfig.paper(num_plan_points=96, batch_chunk=8)  # the refit before the fix
ROBUST = RefitConfig(num_plan_points=96, batch_chunk=8)  # the shipped defaults
NOISE = 0.002  # RMS, as the drift seen in simulation on the first segments


def _unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def _short_arc(seed):
    """A door (grasp 0.4 m from a near-vertical hinge) turned 10 deg over 8 points (one segment), 2 mm noise; the
    prior is the true joint."""
    rng = np.random.default_rng(seed)
    axis, origin = _unit(rng.normal(size=3) * [0.1, 0.1, 1.0]), rng.uniform(-0.5, 0.5, 3)
    grasp = origin + 0.4 * _unit(np.cross(axis, rng.normal(size=3)))
    angles = rng.choice([-1.0, 1.0]) * np.radians(np.linspace(0.0, 10.0, 9))
    path = np.asarray(revolute_trajectory(grasp[None], axis, origin, angles))[:, 0]
    path = path + rng.normal(scale=NOISE / np.sqrt(3), size=path.shape)
    return JointEstimate.create("revolute", axis, origin), path[0], path[1:]


def _sliding_push(seed):
    """A drawer pushed 15 cm along its axis over 24 points while the contact slides 3 cm across its front
    (growing quadratically: the hand's path curves), 2 mm noise; the prior is the true joint."""
    rng = np.random.default_rng(seed)
    axis = _unit(rng.normal(size=3) * [1.0, 1.0, 0.1])
    across = _unit(np.cross(axis, [0.0, 0.0, 1.0]))
    start, t = rng.uniform(-0.5, 0.5, 3), np.linspace(0.0, 1.0, 25)[:, None]
    path = start + 0.15 * t * axis + 0.03 * t ** 2 * across
    path = path + rng.normal(scale=NOISE / np.sqrt(3), size=path.shape)
    return JointEstimate.create("prismatic", axis, start), path[0], path[1:]


N = 6  # trials of each kind
TRIALS = [_short_arc(seed) for seed in range(N)] + [_sliding_push(seed) for seed in range(N)]


def _padded(points):
    valid = np.arange(H) < len(points)
    return np.concatenate([points, np.repeat(points[-1:], H - len(points), axis=0)]), valid


@pytest.fixture(scope="module")
def fits():
    joints = stack([t[0] for t in TRIALS])
    starts = jnp.asarray(np.array([t[1] for t in TRIALS]), jnp.float32)
    buffers, valid = zip(*[_padded(t[2]) for t in TRIALS])
    buffers, valid = jnp.asarray(np.array(buffers), jnp.float32), jnp.asarray(np.array(valid))
    return {name: unstack(refit_batch(joints, starts, buffers, valid, config=config))
            for name, config in (("paper", PAPER), ("robust", ROBUST))}


def _axis_errors(results, trials):
    return np.array([float(axis_angle_error_deg(np.asarray(r.joint.axis), np.asarray(t[0].axis)))
                     for r, t in zip(results, trials)])


def test_correct_prior_and_a_short_noisy_arc(fits):
    """Before (the paper's loss): 10 deg of noisy arc tilts a correct axis by degrees (up to tens); after: < 1.5."""
    paper, robust = (_axis_errors(fits[name][:N], TRIALS[:N]) for name in ("paper", "robust"))
    assert paper.max() > 5.0 and np.median(paper) > 1.0  # the drift the fix is for (measured: 0.5-6.7 deg)
    assert robust.max() < 1.0 and np.median(robust) < 0.5  # (measured: 0.01-0.18 deg)
    assert all(int(r.joint.joint_type) == JointType.REVOLUTE for r in fits["robust"][:N])


def test_a_sliding_contact_does_not_flip_the_type(fits):
    """Before: a circle explains the curved sliding track better than a line and the drawer becomes a door; after:
    the type change costs more than the circle gains. (The line still tilts toward the slide: the data say so.)"""
    flips = {name: sum(int(r.joint.joint_type) != JointType.PRISMATIC for r in fits[name][N:]) for name in fits}
    assert flips["paper"] >= 4
    assert flips["robust"] == 0


def test_zero_weights_are_the_papers_loss_exactly():
    """With every prior weight and the acceptance off, the prior psi given does not matter (bit for bit)."""
    joint, start, points = TRIALS[0]
    other = JointEstimate.create("prismatic", [1.0, 0.0, 0.0], [0.0, 0.0, 0.0])
    buffer, valid = _padded(points)
    alone = refit_jit(joint, start, buffer, valid, config=PAPER, prior=joint)  # = prior None: one compile
    with_prior = refit_jit(joint, start, buffer, valid, config=PAPER, prior=other)
    np.testing.assert_array_equal(np.asarray(alone.joint.axis), np.asarray(with_prior.joint.axis))
    np.testing.assert_array_equal(np.asarray(alone.loss_history), np.asarray(with_prior.loss_history))
    assert bool(alone.accepted)


def test_prior_terms_and_residuals():
    config = RefitConfig(prior_axis_weight=0.002, prior_axis_scale=0.05, prior_origin_weight=0.001,
                         prior_origin_scale=0.05, prior_type_cost=0.005)
    door = JointEstimate.create("revolute", [0.0, 0.0, 1.0], [0.0, 0.0, 0.0])
    start = jnp.asarray([0.4, 0.0, 0.3])
    assert float(prior_penalty(door, start, door, config)) == pytest.approx(0.0, abs=1e-9)
    # Bounded: 90 deg and 1 m away cost about the weights, 3 deg (sin 0.052) about half the axis weight.
    far = JointEstimate.create("revolute", [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    assert float(prior_penalty(far, start, door, config)) == pytest.approx(0.003, rel=0.01)
    tilted = JointEstimate.create("revolute", [np.sin(0.05), 0.0, np.cos(0.05)], [0.0, 0.0, 0.0])
    axis_only = RefitConfig.paper(prior_axis_weight=0.002, prior_axis_scale=0.05)
    assert float(prior_penalty(tilted, start, door, axis_only)) == pytest.approx(0.001, rel=0.01)
    drawer = door.replace(joint_type=jnp.asarray(int(JointType.PRISMATIC), jnp.int32))
    assert float(prior_penalty(drawer, start, door, config)) == pytest.approx(0.005)
    # The residual: 0 on the start's circle, the distance off it elsewhere; a line for a drawer.
    on = jnp.asarray([[0.0, 0.4, 0.3], [-0.4, 0.0, 0.3]])
    assert float(path_residual(door, start, on, jnp.ones(2, bool))) == pytest.approx(0.0, abs=1e-6)
    off = jnp.asarray([[0.0, 0.43, 0.34]])
    assert float(path_residual(door, start, off, jnp.ones(1, bool))) == pytest.approx(0.05, rel=1e-4)
    assert float(path_residual(drawer, start, off, jnp.ones(1, bool))) == pytest.approx(np.hypot(0.4, 0.43), rel=1e-4)
    early, held = holdout_masks(jnp.asarray([True] * 10 + [False] * 4), 0.3)
    assert np.asarray(held).tolist() == [False] * 7 + [True] * 3 + [False] * 4
    assert np.asarray(early).tolist() == [True] * 7 + [False] * 7
    # The prior's strength: 1 up to k = prior_reference_points points and k / n past them; constant with k = 0.
    mask = lambda n: jnp.arange(40) < n  # noqa: E731
    assert float(prior_strength(mask(32), RefitConfig(prior_reference_points=0))) == 1.0
    decaying = RefitConfig()  # the shipped k = 8: one segment's points
    assert [float(prior_strength(mask(n), decaying)) for n in (0, 5, 8, 16, 32)] == [1.0, 1.0, 1.0, 0.5, 0.25]


def test_bad_prior_settings_are_refused():
    for name, value in (("prior_axis_weight", -1.0), ("prior_axis_scale", 0.0), ("prior_type_cost", -0.1),
                        ("holdout_fraction", 1.0), ("accept_ratio", 0.0), ("prior_reference_points", -1)):
        with pytest.raises(ValueError, match=name):
            RefitConfig(**{name: value})
