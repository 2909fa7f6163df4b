"""Why manipulation trials fail: each trial record of `eval manipulation` sorted into one outcome class.

Classes, in the order they are tested (a trial gets the first that applies):
- `success`: the protocol's rule (`manip.tasks.outcome`);
- `perception`: the trial never ran: the target part not visible, no estimated part overlapping it, or no valid
  proposal on it (the record's `failure` reason);
- `lost grip`: a pull whose finger pad gap ended below `MIN_OPENING` (the hand closed on nothing or let go);
  records written before the gap was recorded (2026-12-17) never get this class;
- `wrong way`: the part ended on the far side of its start from the goal by more than the success tolerance (the
  estimate's opening direction was wrong, or a push closed it the other way);
- `no motion`: it moved less than the success tolerance either way;
- `overshoot`: it passed the goal by more than the tolerance;
- `undershoot`: it moved toward the goal but stopped short of the tolerance.
`contact_moved` (a flag beside the class, for records that hold `contact_value`): closing the hand or touching the
part moved it by more than the tolerance before the first segment. `on_other_part` (a flag, for records that hold
`contact_part`, written from 2026-12-17 on): the chosen contact's cloud point belongs to another part or the body,
not the target: the estimated part that was manipulated had taken in a neighbour (a segmentation failure, even when
the class says `no motion`). `wrong_estimate` (a flag, for executed trials that failed): the first estimate the
hand acted on had the wrong joint type or an axis more than `WRONG_AXIS_DEG` off, and the refit did not recover it
(the part barely moves along a wrong arc, which leaves the refit little to fit): the failure began in modeling.
"""

from __future__ import annotations

from collections import Counter

from gamma_jax.manip.tasks import SUCCESS_TOLERANCE, TASKS

MIN_OPENING = 1e-3  # m, as the grasp labels' `TrialConfig.min_opening`
WRONG_AXIS_DEG = 45.0
CLASSES = ("success", "perception", "lost grip", "wrong way", "no motion", "overshoot", "undershoot")


def classify_trial(record: dict) -> str:
    """The outcome class (module docstring) of one trial record; ValueError naming a field that is missing."""
    for field in ("task", "success", "failure"):
        if field not in record:
            raise ValueError(f"trial record has no {field!r} field: not a trial of `eval manipulation`")
    if record["success"]:
        return "success"
    if record["failure"]:
        return "perception"
    for field in ("start", "goal", "delta", "final"):
        if record.get(field) is None:
            raise ValueError(f"trial record of task {record['task']!r} has no {field!r}")
    task = TASKS.get(record["task"])
    if task is None:
        raise ValueError(f"trial record has unknown task {record['task']!r}; expected one of {list(TASKS)}")
    tolerance = SUCCESS_TOLERANCE * float(record["delta"])
    progress = task.direction * (float(record["final"]) - float(record["start"]))
    remaining = task.direction * (float(record["goal"]) - float(record["final"]))
    opening = record.get("opening_at_end")
    if task.needs_grasp and opening is not None and float(opening) < MIN_OPENING:
        return "lost grip"
    if progress < -tolerance:
        return "wrong way"
    if abs(progress) <= tolerance:
        return "no motion"
    return "overshoot" if remaining < -tolerance else "undershoot"


def contact_moved(record: dict) -> bool:
    """Whether the part moved by more than the success tolerance before the first segment (False when unknown)."""
    if record.get("contact_value") is None or record.get("start") is None:
        return False
    return abs(float(record["contact_value"]) - float(record["start"])) > SUCCESS_TOLERANCE * float(record["delta"])


def on_other_part(record: dict) -> bool:
    """Whether the trial's chosen contact lies on a part other than the target (False when unknown or not run)."""
    if record.get("contact_part") is None or record.get("failure"):
        return False
    return int(record["contact_part"]) != int(record["part"])


def wrong_estimate(record: dict) -> bool:
    """Whether an executed trial failed from a first estimate of the wrong type or an axis more than `WRONG_AXIS_DEG`
    off (False for successes, trials that never ran, and records without the fields)."""
    if record.get("success") or record.get("failure") or record.get("joint_type") is None:
        return False
    task = TASKS.get(record.get("task"))
    if task is not None and int(record["joint_type"]) != int(task.joint_type):
        return True
    return record.get("axis_err_before") is not None and float(record["axis_err_before"]) > WRONG_AXIS_DEG


def failure_table(trials: list[dict]) -> dict:
    """{task: {class: count, ..., "n": trials, "contact_moved": count, "other_part": count, "wrong_estimate":
    count}} over the records."""
    table: dict[str, Counter] = {}
    for record in trials:
        counts = table.setdefault(record["task"], Counter())
        counts[classify_trial(record)] += 1
        counts["n"] += 1
        counts["contact_moved"] += int(contact_moved(record))
        counts["other_part"] += int(on_other_part(record))
        counts["wrong_estimate"] += int(wrong_estimate(record))
    return {task: {name: int(counts.get(name, 0)) for name in (*CLASSES, "n", "contact_moved", "other_part",
                                                              "wrong_estimate")}
            for task, counts in table.items()}


def markdown(tables: dict[str, dict]) -> list[str]:
    """Rows of one markdown table: a row per (record name, task), a column per class."""
    lines = ["| record | task | trials | " + " | ".join(CLASSES) + " | moved at contact | contact on another part | "
             f"failed from a wrong first estimate (type, or axis > {WRONG_AXIS_DEG:.0f} deg) |",
             "|---|---|---|" + "---|" * len(CLASSES) + "---|---|---|"]
    for name, table in tables.items():
        for task in TASKS:
            if task in table:
                row = table[task]
                lines.append(f"| {name} | {task} | {row['n']} | " + " | ".join(str(row[c]) for c in CLASSES)
                             + f" | {row['contact_moved']} | {row['other_part']} | {row['wrong_estimate']} |")
    return lines
