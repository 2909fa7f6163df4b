"""The manipulation protocol: Delta, q0 and goal drawn as Where2Act / VAT-Mart do, and the three outcome rules."""

import math

import numpy as np
import pytest

from gamma_jax.manip.tasks import TASKS, delta_bounds, outcome, parse_tasks, sample_trial
from gamma_jax.types import JointType

PART_TYPE = np.array([JointType.REVOLUTE, JointType.PRISMATIC, JointType.REVOLUTE])
ADR = np.array([0, 1, 2])
LOW = np.array([0.0, 0.0, 0.0, -1.0])
HIGH = np.array([math.radians(100), 0.4, math.radians(5), 1.0])  # the third part turns only 5 deg


@pytest.mark.parametrize("name", list(TASKS))
def test_sampled_trials_follow_the_protocol(name):
    task = TASKS[name]
    rng = np.random.default_rng(0)
    for _ in range(200):
        setup = sample_trial(rng, task, PART_TYPE, ADR, LOW, HIGH, np.zeros(4), diagonal=1.0)
        assert setup.part == (0 if task.joint_type == JointType.REVOLUTE else 1)  # the 5 deg door is not eligible
        lo, hi = LOW[setup.part], HIGH[setup.part]
        if task.joint_type == JointType.REVOLUTE:
            assert math.radians(10) <= setup.delta <= math.radians(70)
        else:
            assert 0.05 <= setup.delta <= 0.225
        assert lo - 1e-12 <= setup.start <= hi + 1e-12 and lo - 1e-12 <= setup.goal <= hi + 1e-12
        assert setup.goal == pytest.approx(setup.start + task.direction * setup.delta)
        assert setup.object_qpos[setup.part] == setup.start
        assert setup.object_qpos[3] == 0.0  # a joint that is not a movable part keeps qpos0


def test_ineligible_objects_and_bounds():
    rng = np.random.default_rng(1)
    only_doors = np.array([JointType.REVOLUTE])
    assert sample_trial(rng, TASKS["pull-drawer"], only_doors, [0], [0.0], [1.0], [0.0], 1.0) is None
    assert delta_bounds(TASKS["pull-drawer"], 0.0, 0.3, diagonal=2.0) == pytest.approx((0.1, 0.3))
    assert delta_bounds(TASKS["push-door"], 0.0, math.radians(8), diagonal=2.0) is None
    with pytest.raises(ValueError, match="open-door"):
        parse_tasks("pull-door,open-door")
    assert [t.name for t in parse_tasks("push-door, pull-drawer")] == ["push-door", "pull-drawer"]


def test_outcome_rules():
    rng = np.random.default_rng(2)
    setup = sample_trial(rng, TASKS["pull-door"], PART_TYPE, ADR, LOW, HIGH, np.zeros(4), 1.0)
    exact = outcome(setup.goal, setup)
    assert exact.success and exact.moved and exact.normalised_distance == 0.0
    near = outcome(setup.goal - 0.1 * setup.delta, setup)
    assert near.success and near.moved and near.normalised_distance == pytest.approx(0.1)
    short = outcome(setup.start + 0.6 * setup.delta, setup)
    assert not short.success and short.moved
    wrong_way = outcome(setup.start - 0.6 * setup.delta, setup)
    assert not wrong_way.success and not wrong_way.moved
    assert wrong_way.normalised_distance == pytest.approx(1.6)
