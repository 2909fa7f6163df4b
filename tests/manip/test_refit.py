"""The Hungarian-matched refit: it recovers known joints from noisy motion, batches, matches brute force, and
leaves psi alone when nothing moved."""

import itertools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gamma_jax.kinematics import (axis_angle_error_deg, line_distance, prismatic_trajectory, revolute_trajectory,
                                  rodrigues)
from gamma_jax.manip.refit import RefitConfig, matched_loss, refit_batch, refit_jit, refit_loss
from gamma_jax.manip.types import JointEstimate, stack, unstack
from gamma_jax.types import JointType

H = 60  # a trial-long buffer: three 20-point segments
# Noise RMS per joint type. A door's axis is fixed by its arc's sagitta only (see refit.py): with 2 mm RMS over this
# 70 deg, 60-point arc 2 of 16 random doors stay at 1.2-1.3 deg after 1000 steps as after 400 (the data's limit, not
# the optimiser's), so the door trials use 1 mm (worst of 16: 0.74 deg); drawers 2 mm.
NOISE_RMS = {JointType.REVOLUTE: 0.001, JointType.PRISMATIC: 0.002}
RADIUS = 0.4  # grasp point to hinge
CONFIG = RefitConfig()  # vmaps the whole batch (the cpu preset maps it 8 trials at a time)
# The wrong starts must be fixed with the shipped settings (the MAP prior pulling toward the wrong estimate itself:
# a long clean arc overrides it), the paper's loss alone, and the shipped settings + the held-out acceptance.
WRONG_START_CONFIGS = {"shipped": CONFIG, "paper": RefitConfig.paper(),
                       "shipped-accept": RefitConfig(holdout_fraction=0.3)}


def _unit(v):
    v = np.asarray(v, np.float64)
    return v / np.linalg.norm(v)


def _tilted(axis, degrees, rng):
    """`axis` turned by `degrees` about a random perpendicular."""
    perpendicular = _unit(np.cross(axis, rng.normal(size=3)))
    return np.asarray(rodrigues(perpendicular, np.radians(degrees)), np.float64) @ axis


def _trial(true_type, prior_type, seed):
    """(true axis, true origin, prior psi, start point, actual points (H, 3)): a door (grasp point 0.4 m from the
    hinge, 70 deg opened over the trial) or a drawer (20 cm), noise NOISE_RMS; the prior 20 deg and 10 cm off."""
    rng = np.random.default_rng(seed)
    if true_type == JointType.REVOLUTE:
        axis = _unit(rng.normal(size=3) * [0.1, 0.1, 1.0])  # a near-vertical hinge
    else:
        axis = _unit(rng.normal(size=3) * [1.0, 1.0, 0.1])  # a near-horizontal slide
    origin = rng.uniform(-0.5, 0.5, 3)
    grasp = origin + RADIUS * _unit(np.cross(axis, rng.normal(size=3))) + rng.uniform(-0.3, 0.3) * axis
    sign = rng.choice([-1.0, 1.0])  # push or pull
    if true_type == JointType.REVOLUTE:
        path = revolute_trajectory(grasp[None], axis, origin, sign * np.radians(np.linspace(0.0, 70.0, H + 1)))
    else:
        path = prismatic_trajectory(grasp[None], axis, sign * np.linspace(0.0, 0.20, H + 1))
    path = np.asarray(path)[:, 0] + rng.normal(scale=NOISE_RMS[true_type] / np.sqrt(3), size=(H + 1, 3))
    shift = rng.normal(size=3)
    shift -= (shift @ axis) * axis
    prior = JointEstimate.create(prior_type, _tilted(axis, 20.0, rng), origin + 0.1 * _unit(shift))
    return axis, origin, prior, path[0], path[1:]


CASES = [(JointType.REVOLUTE, JointType.REVOLUTE, 0), (JointType.REVOLUTE, JointType.REVOLUTE, 1),
         (JointType.PRISMATIC, JointType.PRISMATIC, 2), (JointType.PRISMATIC, JointType.PRISMATIC, 3),
         (JointType.REVOLUTE, JointType.PRISMATIC, 4)]  # the last: a door believed to be a drawer


@pytest.fixture(scope="module", params=list(WRONG_START_CONFIGS))
def batch(request):
    trials = [_trial(*case) for case in CASES]
    joints = stack([t[2] for t in trials])
    starts = jnp.asarray(np.array([t[3] for t in trials]), jnp.float32)
    actual = jnp.asarray(np.array([t[4] for t in trials]), jnp.float32)
    config = WRONG_START_CONFIGS[request.param]
    result = refit_batch(joints, starts, actual, config=config)
    return trials, joints, starts, actual, result, request.param


def test_refit_recovers_known_joints_from_a_wrong_start(batch):
    trials, _, _, _, result, _ = batch
    for (true_type, prior_type, _), (axis, origin, prior, start, _), one in zip(CASES, trials, unstack(result)):
        assert bool(one.moved) and bool(one.accepted)
        assert int(one.joint.joint_type) == int(true_type)
        assert bool(one.switched) == (true_type != prior_type)
        assert float(axis_angle_error_deg(prior.axis, axis)) == pytest.approx(20.0, abs=0.01)
        assert float(axis_angle_error_deg(one.joint.axis, axis)) < 1.0
        # The axis keeps the prior's orientation (the opening direction).
        assert float(np.dot(np.asarray(one.joint.axis), axis)) > 0
        assert float(one.loss) < 0.5 * float(one.initial_loss)
        if true_type == JointType.REVOLUTE:
            assert float(line_distance(one.joint.origin, one.joint.axis, origin, axis)) < 0.01
            # The hinge line passes within 1 cm of the true one at the grasp point's height, too.
            foot = origin + ((start - origin) @ axis) * axis
            rel = foot - np.asarray(one.joint.origin)
            u = np.asarray(one.joint.axis)
            assert np.linalg.norm(rel - (rel @ u) * u) < 0.01
        elif true_type == prior_type:  # prismatic: the origin does not enter the motion and is kept
            np.testing.assert_array_equal(np.asarray(one.joint.origin), np.asarray(prior.origin))
        assert np.all(np.isfinite(np.asarray(one.loss_history)))


def test_batch_equals_one_by_one(batch):
    _, joints, starts, actual, result, name = batch
    if name != "shipped":
        pytest.skip("one configuration is enough")
    # Batched and single reductions round differently; 400 steps carry that to ~1e-4 (0.01 deg), far below the
    # refit's accuracy. A different trial's result is ~1e-2 away. With the MAP prior two fits are compared (from
    # the prior and from the data alone); when they end equally good, rounding may keep the other one, whose loss
    # differs by ~1e-4 (0.1 mm of mean residual) at the same axis and origin.
    for i in (0, 2):
        one = refit_jit(jax.tree.map(lambda x: x[i], joints), starts[i], actual[i], None, config=CONFIG)
        np.testing.assert_allclose(np.asarray(one.joint.axis), np.asarray(result.joint.axis[i]), atol=1e-3)
        np.testing.assert_allclose(np.asarray(one.joint.origin), np.asarray(result.joint.origin[i]), atol=2e-3)
        np.testing.assert_allclose(float(one.loss), float(result.loss[i]), rtol=2e-2, atol=2e-4)
        assert int(one.joint.joint_type) == int(result.joint.joint_type[i])


def _brute_force(actual, planned, rows):
    return min(np.mean([np.linalg.norm(actual[h] - planned[l]) for h, l in zip(rows, perm)])
               for perm in itertools.permutations(range(len(planned)), len(rows)))


def test_hungarian_loss_equals_brute_force_minimum():
    rng = np.random.default_rng(7)
    for _ in range(5):
        actual, planned = rng.normal(size=(3, 3)), rng.normal(size=(5, 3))
        loss, cols = matched_loss(jnp.asarray(actual, jnp.float32), jnp.asarray(planned, jnp.float32))
        assert len(set(np.asarray(cols).tolist())) == 3  # one-to-one
        assert float(loss) == pytest.approx(_brute_force(actual, planned, range(3)), rel=1e-5)
        # A padded row (valid = False) neither counts nor changes the others' matching.
        valid = jnp.asarray([True, False, True])
        loss, _ = matched_loss(jnp.asarray(actual, jnp.float32), jnp.asarray(planned, jnp.float32), valid)
        assert float(loss) == pytest.approx(_brute_force(actual, planned, [0, 2]), rel=1e-5)
    with pytest.raises(ValueError, match="at least as many planned"):
        matched_loss(jnp.zeros((5, 3)), jnp.zeros((3, 3)))


def test_loss_is_zero_on_the_true_joint_and_grows_off_it():
    axis, origin = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    path = np.asarray(revolute_trajectory(np.array([[0.4, 0.0, 0.2]]), axis, origin,
                                          np.radians(np.linspace(0, 30, 11))))[:, 0]
    true = JointEstimate.create("revolute", axis, origin)
    wrong = JointEstimate.create("revolute", [0.1, 0.0, 1.0], [0.05, 0.0, 0.0])
    config = RefitConfig(num_plan_points=256)
    at_truth = float(refit_loss(true, path[0], path[1:], config=config))
    assert at_truth < 2e-3  # the sampling's quantisation only (the paper's loss: no within-cell refinement)
    assert float(refit_loss(wrong, path[0], path[1:], config=config)) > 5 * at_truth


def test_no_motion_leaves_psi_unchanged_and_finite():
    prior = JointEstimate.create("revolute", [0.1, 0.2, 1.0], [0.3, -0.2, 0.5])
    start = np.array([0.5, 0.1, 0.6], np.float32)
    still = np.repeat(start[None], H, axis=0)
    jitter = still + np.random.default_rng(0).normal(scale=5e-4, size=still.shape).astype(np.float32)
    for actual, valid in ((still, None), (jitter, None), (jitter, np.zeros(H, bool))):
        result = refit_jit(prior, start, actual, valid, config=CONFIG)
        for leaf in jax.tree.leaves(result):
            assert np.all(~np.isnan(np.asarray(leaf)))
        assert not bool(result.moved) and not bool(result.switched)
        np.testing.assert_array_equal(np.asarray(result.joint.axis), np.asarray(prior.axis))
        np.testing.assert_array_equal(np.asarray(result.joint.origin), np.asarray(prior.origin))
        assert int(result.joint.joint_type) == JointType.REVOLUTE
    # A static estimate has no motion to refit either.
    static = prior.replace(joint_type=jnp.asarray(int(JointType.STATIC), jnp.int32))
    moving = np.asarray(revolute_trajectory(start[None], [0, 0, 1.0], [0.3, -0.2, 0.5],
                                            np.linspace(0, 0.5, H)))[:, 0]
    result = refit_jit(static, start, moving, None, config=CONFIG)
    assert not bool(result.moved) and int(result.joint.joint_type) == JointType.STATIC
    np.testing.assert_array_equal(np.asarray(result.joint.axis), np.asarray(static.axis))


def test_bad_settings_are_refused():
    with pytest.raises(ValueError, match="steps"):
        RefitConfig(steps=0)
    with pytest.raises(ValueError, match="assign_every"):
        RefitConfig(steps=30, assign_every=7)
    prior = JointEstimate.create("prismatic", [1.0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="num_plan_points"):
        refit_jit(prior, np.zeros(3), np.zeros((H, 3)), None, config=RefitConfig(num_plan_points=64))
    with pytest.raises(ValueError, match=r"shape \(3,\)"):
        JointEstimate.create("revolute", [0, 0, 1, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="zero vector"):
        JointEstimate.create("revolute", [0, 0, 0], [0, 0, 0])
    with pytest.raises(ValueError, match="unknown joint type"):
        JointEstimate.create("screw", [0, 0, 1], [0, 0, 0])
