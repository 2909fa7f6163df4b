"""The four manipulation tasks and their protocol (Where2Act / VAT-Mart, as GAMMA evaluates them).

push door, pull door, push drawer, pull drawer. Doors are revolute parts, drawers prismatic parts, of any category.
A trial draws (seeded): one eligible part, a goal displacement Delta and the initial state:
- doors: `Delta ~ U[10 deg, min(70 deg, range)]`; drawers: `Delta ~ U[0.05, 0.225] x` the object's bounding-box
  diagonal (0.10-0.45 on PartNet-Mobility's diagonal-2 scale), clipped to the range;
- the other joints uniform in their ranges; the target joint `q0 ~ U[lower + Delta, upper]` for push (push closes:
  the goal is `q0 - Delta`) and `U[lower, upper - Delta]` for pull (pull opens: the goal is `q0 + Delta`).
A part is eligible when its range admits the smallest Delta (10 deg, or 0.05 x diagonal).
Outcomes (`outcome`): success `|q_T - q_goal| <= 0.15 Delta` (VAT-Mart); moved (Where2Act's looser rule: more than
half of Delta in the commanded direction); the normalised distance `|q_T - q_goal| / Delta` (FlowBot3D).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from gamma_jax.types import JointType

MIN_DOOR_DELTA, MAX_DOOR_DELTA = math.radians(10.0), math.radians(70.0)
DRAWER_DELTA_FRACTION = (0.05, 0.225)  # of the bounding-box diagonal
SUCCESS_TOLERANCE = 0.15  # of Delta (VAT-Mart)
MOVED_FRACTION = 0.5  # of Delta (Where2Act)


@dataclasses.dataclass(frozen=True)
class Task:
    """One of the four tasks: the part's joint type and the direction (+1 pull opens, -1 push closes)."""

    name: str
    joint_type: JointType
    direction: int

    @property
    def needs_grasp(self) -> bool:
        return self.direction > 0


TASKS = {
    "push-door": Task("push-door", JointType.REVOLUTE, -1),
    "pull-door": Task("pull-door", JointType.REVOLUTE, +1),
    "push-drawer": Task("push-drawer", JointType.PRISMATIC, -1),
    "pull-drawer": Task("pull-drawer", JointType.PRISMATIC, +1),
}


def parse_tasks(text: str) -> tuple[Task, ...]:
    """'push-door,pull-drawer' -> the Tasks; ValueError naming an unknown task."""
    names = [name.strip() for name in text.split(",") if name.strip()]
    unknown = [name for name in names if name not in TASKS]
    if unknown or not names:
        raise ValueError(f"unknown task(s) {unknown or text!r}: expected a comma-separated list of {list(TASKS)}")
    return tuple(TASKS[name] for name in names)


@dataclasses.dataclass(frozen=True)
class TrialSetup:
    """One trial: which part, its start and goal (joint values), and the whole object's initial qpos."""

    task: Task
    part: int  # movable part index (scene.part_links order)
    delta: float  # |goal - start| (rad or length)
    start: float  # q0
    goal: float  # q0 + direction * delta
    object_qpos: np.ndarray  # (nq,) the object's joints (hand joints at qpos0)


def delta_bounds(task: Task, low: float, high: float, diagonal: float) -> tuple[float, float] | None:
    """The protocol's range of Delta for a part with joint range [low, high]; None when it is not eligible."""
    span = high - low
    if task.joint_type == JointType.REVOLUTE:
        lo, hi = MIN_DOOR_DELTA, min(MAX_DOOR_DELTA, span)
    else:
        lo, hi = DRAWER_DELTA_FRACTION[0] * diagonal, min(DRAWER_DELTA_FRACTION[1] * diagonal, span)
    return (lo, hi) if hi >= lo else None


def eligible_parts(task: Task, part_type, low, high, diagonal: float) -> list[int]:
    """Indices of the movable parts a task can be tried on."""
    return [k for k, kind in enumerate(np.asarray(part_type))
            if int(kind) == task.joint_type and delta_bounds(task, float(low[k]), float(high[k]), diagonal)]


def sample_trial(rng: np.random.Generator, task: Task, part_type, part_qpos_adr, state_low, state_high,
                 qpos0, diagonal: float) -> TrialSetup | None:
    """Draw one trial of `task` (None when the object has no eligible part).

    `part_type` (K,), `part_qpos_adr` (K,) the parts' qpos addresses, `state_low/high` (nq,) each joint's sampling
    range (`Scene.state_low/high`), `qpos0` (nq,) the model's default qpos (the hand's joints keep it).
    """
    adr = np.asarray(part_qpos_adr)
    low, high = np.asarray(state_low)[adr], np.asarray(state_high)[adr]
    parts = eligible_parts(task, part_type, low, high, diagonal)
    if not parts:
        return None
    part = int(rng.choice(parts))
    lo, hi = delta_bounds(task, float(low[part]), float(high[part]), diagonal)
    delta = float(rng.uniform(lo, hi))
    qpos = np.array(qpos0, np.float64)
    for k, a in enumerate(adr):  # other movable parts uniform in their ranges
        qpos[a] = rng.uniform(low[k], high[k])
    if task.direction < 0:
        start = float(rng.uniform(low[part] + delta, high[part]))
    else:
        start = float(rng.uniform(low[part], high[part] - delta))
    qpos[adr[part]] = start
    return TrialSetup(task=task, part=part, delta=delta, start=start, goal=start + task.direction * delta,
                      object_qpos=qpos)


@dataclasses.dataclass(frozen=True)
class Outcome:
    success: bool
    moved: bool
    normalised_distance: float


def outcome(final_value: float, setup: TrialSetup) -> Outcome:
    """The protocol's three measures of where the part ended (`final_value`, the joint value q_T)."""
    error = abs(final_value - setup.goal)
    progress = setup.task.direction * (final_value - setup.start)
    return Outcome(success=bool(error <= SUCCESS_TOLERANCE * setup.delta),
                   moved=bool(progress > MOVED_FRACTION * setup.delta),
                   normalised_distance=float(error / setup.delta))
