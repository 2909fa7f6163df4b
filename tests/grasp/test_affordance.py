"""The push prior of `grasp.affordance`: alignment with the part's motion, the door's lever arm, a drawer's
leading face."""

from __future__ import annotations

import numpy as np
import pytest

from gamma_jax.grasp.affordance import choose, push_prior
from gamma_jax.grasp.types import ProposalKind, Proposals
from gamma_jax.types import JointType


def pushes(contacts, approaches) -> Proposals:
    """Push proposals touching `contacts` (K, 3) with hand approach axes `approaches` (K, 3)."""
    contacts = np.asarray(contacts, np.float64)
    rotation = []
    for approach in np.asarray(approaches, np.float64):
        z = approach / np.linalg.norm(approach)
        x = np.cross(z, [0.0, 0.0, 1.0] if abs(z[2]) < 0.9 else [0.0, 1.0, 0.0])
        x /= np.linalg.norm(x)
        rotation.append(np.stack([x, np.cross(z, x), z], axis=1))
    k = len(contacts)
    return Proposals(position=contacts, rotation=np.asarray(rotation), width=np.zeros(k), depth=np.zeros(k),
                     contacts=np.repeat(contacts[:, None], 2, axis=1), contact_index=np.zeros((k, 2), np.int32),
                     alignment=np.ones((k, 2)), kind=np.full(k, int(ProposalKind.PUSH), np.int32),
                     valid=np.ones(k, bool))


def test_a_drawer_push_prefers_the_leading_face_when_asked():
    """A segment that merged an open drawer (front at x = 0.3) with a closed one (front at x = 0): both fronts
    align with pushing in, so without the lead term they tie and the first (the closed drawer) wins; with it the
    open drawer's front wins. A push along the wrong way scores 0 either way."""
    axis, origin = np.array([1.0, 0.0, 0.0]), np.zeros(3)  # opening toward +x
    proposals = pushes([[0.0, 0.0, 0.2], [0.3, 0.0, 0.5], [0.3, 0.1, 0.5]],
                       [[-1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    valid = np.ones(3, bool)
    rng = np.random.default_rng(0)
    plain = push_prior(proposals, JointType.PRISMATIC, axis, origin, direction=-1)
    np.testing.assert_allclose(plain, [1.0, 1.0, 0.0], atol=1e-9)
    assert choose(plain, valid, rng) == 0
    lead = push_prior(proposals, JointType.PRISMATIC, axis, origin, direction=-1, lead_weight=0.5)
    np.testing.assert_allclose(lead, [0.5, 1.0, 0.0], atol=1e-9)
    assert choose(lead, valid, rng) == 1
    # pulling out (direction +1) the leading face is the one farthest inside: the closed drawer's
    pull = push_prior(proposals, JointType.PRISMATIC, axis, origin, direction=1, lead_weight=0.5)
    np.testing.assert_allclose(pull, [0.0, 0.0, 0.5], atol=1e-9)
    with pytest.raises(ValueError, match="lead_weight"):
        push_prior(proposals, JointType.PRISMATIC, axis, origin, direction=-1, lead_weight=1.5)


def test_a_door_push_weighs_the_lever_arm():
    """Door hinged on the z axis through the origin, panel along +y: a push far from the hinge outscores one near
    it; the lead weight leaves doors alone."""
    axis, origin = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    proposals = pushes([[0.0, 0.1, 0.3], [0.0, 0.5, 0.3]], [[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    tangent_sign = 1 if np.cross(axis, [0.0, 0.5, 0.0])[0] > 0 else -1
    scores = push_prior(proposals, JointType.REVOLUTE, axis, origin, direction=tangent_sign)
    np.testing.assert_allclose(scores, [0.2, 1.0], atol=1e-9)
    np.testing.assert_array_equal(push_prior(proposals, JointType.REVOLUTE, axis, origin, tangent_sign, 0.7), scores)


def test_the_benchmark_config_checks_the_lead_weight():
    from gamma_jax.eval.manipulation import ManipBenchConfig

    assert ManipBenchConfig().push_lead_weight == 0.0
    with pytest.raises(ValueError, match="push_lead_weight"):
        ManipBenchConfig(push_lead_weight=-0.2)
