"""Refits batched across executions (gamma_jax.manip.batching): `run_together` sends each execution its own rows of
one refit call a round, which equal that execution's refit run alone; an execution without refits (open loop) just
finishes; and two door executions stepped together end where each ends alone."""

from __future__ import annotations

import math

import jax
import numpy as np
import pytest

from gamma_jax.kinematics import revolute_trajectory, rodrigues
from gamma_jax.manip import batching
from gamma_jax.manip.batching import RefitRequest, refit_request, run_alone, run_together
from gamma_jax.manip.execute import ExecuteConfig, execute, execute_steps
from gamma_jax.manip.refit import RefitConfig
from gamma_jax.manip.types import JointEstimate, stack
from gamma_jax.objects.mjcf import convert
from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
from gamma_jax.sim.rollout import make_rollout
from tests.helpers.cabinets import door_object, handle_grasp

CHEAP = RefitConfig(steps=60, assign_every=10, num_plan_points=64)
POINTS = 20


def door_request(count: int, seed: int) -> RefitRequest:
    """`count` noisy 40 deg door arcs about a vertical hinge, their psi 10 deg off."""
    rng = np.random.default_rng(seed)
    axis, origin = np.array([0.0, 0.0, 1.0]), np.zeros(3)
    starts, tracks, joints = [], [], []
    for _ in range(count):
        grasp = np.array([0.4, 0.0, rng.uniform(-0.2, 0.2)])
        path = np.asarray(revolute_trajectory(grasp[None], axis, origin, np.radians(np.linspace(0, 40, POINTS + 1))))
        path = path[:, 0] + rng.normal(scale=1e-3, size=path[:, 0].shape)
        starts.append(path[0])
        tracks.append(path[1:])
        tilt = np.asarray(rodrigues(np.array([1.0, 0.0, 0.0]), math.radians(10)))
        joints.append(JointEstimate.create("revolute", tilt @ axis, origin + rng.normal(scale=0.03, size=3)))
    joints = stack(joints)
    return RefitRequest(joints, np.float32(starts), np.float32(tracks), np.ones((count, POINTS), bool), joints)


def fake_execution(requests, tag):
    """An execution's refit protocol without the physics: yields `requests`, returns what it was sent."""
    received = []
    for request in requests:
        received.append((yield request))
    return tag, received


def test_run_together_sends_each_execution_its_own_rows_of_one_refit_a_round(monkeypatch):
    a = [door_request(3, 0), door_request(3, 1)]
    b = [door_request(5, 2), door_request(5, 3)]
    calls = []
    original = batching.refit_batch
    monkeypatch.setattr(batching, "refit_batch", lambda *args, **kw: calls.append(len(args[1])) or original(*args, **kw))
    together = run_together([fake_execution(a, "a"), fake_execution([], "open loop"), fake_execution(b, "b")], CHEAP)
    assert calls == [8, 8]  # one call a round, 3 + 5 trials (padded_size(8) = 8)
    assert [t[0] for t in together] == ["a", "open loop", "b"] and together[1][1] == []
    for (_, received), requests in ((together[0], a), (together[2], b)):
        for got, request in zip(received, requests):
            # the request refitted alone, padded to the round's 8 rows with its own last trial: rows of a vmapped
            # refit are independent, and one batch shape keeps this test to one compile
            count = request.start_points.shape[0]
            alone = jax.tree.map(lambda x: x[:count], refit_request(batching._concatenate([request], 8), CHEAP))
            assert got.joint.axis.shape == alone.joint.axis.shape  # its own rows, not the padding or a neighbour's
            np.testing.assert_allclose(np.asarray(got.joint.axis), np.asarray(alone.joint.axis), atol=1e-3)
            np.testing.assert_allclose(np.asarray(got.joint.origin), np.asarray(alone.joint.origin), atol=2e-3)
    assert not np.allclose(np.asarray(together[0][1][0].joint.axis[0]), np.asarray(a[0].joints.axis[0]), atol=1e-3)
    calls.clear()
    tag, received = run_alone(fake_execution([door_request(8, 6), door_request(8, 7)], "alone"), CHEAP)
    assert tag == "alone" and len(received) == 2 and calls == [8, 8]  # one call a request, of its own size


def test_a_padded_round_pads_with_the_last_trial():
    requests = [door_request(2, 4), door_request(1, 5)]
    merged = batching._concatenate(requests, batching.padded_size(3))
    assert merged.start_points.shape == (4, 3)
    np.testing.assert_array_equal(np.asarray(merged.start_points[3]), np.asarray(requests[1].start_points[0]))
    np.testing.assert_array_equal(np.asarray(merged.joints.axis[:2]), np.asarray(requests[0].joints.axis))


@pytest.mark.slow
def test_two_door_executions_stepped_together_end_where_each_ends_alone(tmp_path):
    gscene = build_gripper_scene(convert(door_object(), tmp_path / "door").xml_path, GripperConfig.cpu())
    centre, rotation, width, axis, anchor = handle_grasp(gscene)
    qpos = gscene.model.qpos0.copy()
    estimates = [JointEstimate.create("revolute", np.asarray(rodrigues(np.array([1.0, 0, 0]), math.radians(d))) @ axis,
                                      anchor + np.array([0.0, shift, 0.0])) for d, shift in ((15, 0.1), (8, -0.05))]
    config = ExecuteConfig()
    goal = math.radians(45)

    def arguments(estimate, copies):
        rep = lambda x: np.repeat(np.asarray(x)[None], copies, axis=0)  # noqa: E731
        return (gscene, engine, rep(qpos), 0, stack([estimate] * copies), rep(centre), rep(rotation),
                np.full(copies, width), np.zeros(copies, bool), np.full(copies, goal), config)

    with make_rollout(gscene, "native", nthread=2) as engine:
        # 4 + 4 copies: alone each pads to 4 trials, together to 8 (two compiled refits, not three)
        alone = [execute(*arguments(e, copies)) for e, copies in zip(estimates, (4, 4))]
        together = run_together([execute_steps(*arguments(e, copies)) for e, copies in zip(estimates, (4, 4))],
                                config.refit)
    for one, joint in zip(alone, together):
        assert joint.final_values.shape == one.final_values.shape
        np.testing.assert_allclose(joint.final_values, one.final_values, atol=0.02)  # radians; float rounding only
        assert joint.final_values[0] > 0.8 * goal  # both opened the door
        np.testing.assert_allclose(np.asarray(joint.joints[-1].axis), np.asarray(one.joints[-1].axis), atol=0.05)
