"""Each manipulation trial record sorts into one outcome class; hand-made records of every class, each way round."""

from __future__ import annotations

import math

import pytest

from gamma_jax.eval.failures import (CLASSES, classify_trial, contact_moved, failure_table, markdown, on_other_part,
                                    wrong_estimate)

DELTA = math.radians(40.0)


def _trial(task, start, final, **extra):
    direction = 1 if task.startswith("pull") else -1
    return {"task": task, "start": start, "goal": start + direction * DELTA, "delta": DELTA, "final": final,
            "failure": "", "success": abs(final - (start + direction * DELTA)) <= 0.15 * DELTA, **extra}


@pytest.mark.parametrize("task,start,final,extra,expected", [
    ("pull-door", 0.2, 0.2 + DELTA, {}, "success"),
    ("pull-door", 0.2, 0.2 + 0.5 * DELTA, {"opening_at_end": -0.0017}, "lost grip"),
    ("pull-door", 0.2, 0.2 + 0.5 * DELTA, {"opening_at_end": 0.03}, "undershoot"),
    ("pull-door", 0.2, 0.2 + 0.5 * DELTA, {}, "undershoot"),  # an older record: no gap recorded
    ("pull-door", 0.2, 0.2 + 1.5 * DELTA, {"opening_at_end": 0.03}, "overshoot"),
    ("pull-door", 0.4, 0.4 - 0.5 * DELTA, {"opening_at_end": 0.03}, "wrong way"),
    ("pull-drawer", 0.1, 0.1 + 0.05 * DELTA, {"opening_at_end": 0.02}, "no motion"),
    ("push-door", 1.2, 1.2 - 1.5 * DELTA, {"opening_at_end": -0.0017}, "overshoot"),  # pushes hold nothing
    ("push-door", 1.2, 1.2 - 0.5 * DELTA, {}, "undershoot"),
    ("push-drawer", 0.3, 0.3 + 0.5 * DELTA, {}, "wrong way"),
])
def test_classes(task, start, final, extra, expected):
    assert classify_trial(_trial(task, start, final, **extra)) == expected


def test_perception_failures_and_bad_records():
    never_ran = {"task": "pull-drawer", "failure": "no estimated part overlaps the target (best IoU 0.05)",
                 "success": False, "start": 0.0, "goal": 0.2, "delta": 0.2}
    assert classify_trial(never_ran) == "perception" and not contact_moved(never_ran)
    with pytest.raises(ValueError, match="'failure'"):
        classify_trial({"task": "pull-door", "success": False})
    with pytest.raises(ValueError, match="'final'"):
        classify_trial({"task": "pull-door", "success": False, "failure": "", "start": 0, "goal": 1, "delta": 1})
    with pytest.raises(ValueError, match="unknown task 'open-lid'"):
        classify_trial({"task": "open-lid", "success": False, "failure": "", "start": 0, "goal": 1, "delta": 1,
                        "final": 0.5})


def test_table_counts_and_markdown():
    trials = [_trial("pull-door", 0.2, 0.2 + DELTA, contact_value=0.2 + 0.5 * DELTA, part=1, contact_part=1),
              _trial("pull-door", 0.2, 0.2, opening_at_end=0.02, contact_value=0.21, part=1, contact_part=2),
              _trial("push-door", 1.2, 1.2 - 2 * DELTA)]
    table = failure_table(trials)
    assert table["pull-door"]["n"] == 2 and table["pull-door"]["success"] == 1
    assert table["pull-door"]["no motion"] == 1 and table["pull-door"]["contact_moved"] == 1
    assert table["pull-door"]["other_part"] == 1 and table["push-door"]["other_part"] == 0  # unknown: not counted
    assert on_other_part({"part": 0, "contact_part": -1, "failure": ""})  # the body
    assert not on_other_part({"part": 0, "contact_part": 1, "failure": "no valid proposal"})  # never ran
    assert table["push-door"]["overshoot"] == 1 and sum(table["push-door"][c] for c in CLASSES) == 1
    lines = markdown({"full": table})
    assert lines[0].count("|") == len(CLASSES) + 7 and len(lines) == 4  # header, rule, pull-door, push-door
    assert lines[2].startswith("| full | push-door | 1 |")  # tasks in the protocol's order


def test_a_failure_from_a_wrong_first_estimate_is_flagged():
    door = dict(joint_type=1, axis_err_before=86.0)
    assert wrong_estimate(_trial("pull-door", 0.8, 0.8, **door))  # a side hinge read as a bottom hinge
    assert not wrong_estimate(_trial("pull-door", 0.8, 0.8 + DELTA, **door))  # it succeeded all the same
    assert not wrong_estimate(_trial("pull-door", 0.8, 0.8, joint_type=1, axis_err_before=12.0))
    assert wrong_estimate(_trial("pull-drawer", 0.1, 0.1, joint_type=1, axis_err_before=3.0))  # read as a door
    assert not wrong_estimate({"task": "pull-door", "success": False, "failure": "no valid proposal",
                               "joint_type": 2})  # never ran
    assert not wrong_estimate(_trial("pull-door", 0.8, 0.8))  # an older record without the estimate
    table = failure_table([_trial("pull-door", 0.8, 0.8, **door), _trial("pull-door", 0.8, 0.8 + DELTA, **door)])
    assert table["pull-door"]["wrong_estimate"] == 1
    assert markdown({"full": table})[2].endswith("| 1 |")
