"""The refit figure: planned paths converging onto the true one over successive refits, and the error per refit.

Left: the true path of the grasp point (from the true joint), the recorded actual points and each refit's plan,
coloured from the first (light) to the last (dark), drawn in the plane of the motion (the two principal directions
of all drawn points; for a door, the plane perpendicular to its hinge). Right: the axis error (deg, folded) of
each plan's joint against the truth, and for a revolute truth the origin error (distance between the axis lines).
"""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from gamma_jax.kinematics import axis_angle_error_deg, joint_trajectory, line_distance
from gamma_jax.manip.types import JointEstimate, Plan
from gamma_jax.plotting import save_figure
from gamma_jax.types import JointType

__all__ = ["plot_refits", "refit_errors"]


def refit_errors(plans: Sequence[Plan], true_joint: JointEstimate) -> tuple[np.ndarray, np.ndarray]:
    """(axis error deg (R,), origin error (R,), NaN unless the truth is revolute) of each plan's joint."""
    axis = np.array([float(axis_angle_error_deg(p.joint.axis, true_joint.axis)) for p in plans])
    if int(true_joint.joint_type) != JointType.REVOLUTE:
        return axis, np.full(len(plans), np.nan)
    origin = np.array([float(line_distance(p.joint.origin, p.joint.axis, true_joint.origin, true_joint.axis))
                       for p in plans])
    return axis, origin


def _plane(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre, 2 x 3 basis) of the best-fit plane of `points` (its two principal directions)."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    return centre, vt[:2]


def plot_refits(plans: Sequence[Plan], actual_points, true_joint: JointEstimate, out_path: str | Path, *,
                start_point=None, true_displacement: float | None = None, title: str = "") -> Path:
    """Write the PNG at `out_path` and return its path.

    `plans`: one (unbatched) Plan per refit, in order (the first from the initial estimate); `actual_points`
    (H, 3): the grasp point's recorded positions; `true_joint`: the truth. The true path starts at `start_point`
    (default the first actual point) and runs over `true_displacement` (default: the truth's displacement to the
    actual point farthest from the start), 10 % more at each end.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not plans:
        raise ValueError("plot_refits needs at least one Plan")
    actual = np.asarray(actual_points, np.float64).reshape(-1, 3)
    if len(actual) == 0:
        raise ValueError("plot_refits: actual_points is empty")
    start = actual[0] if start_point is None else np.asarray(start_point, np.float64)
    if true_displacement is None:
        from gamma_jax.manip.planner import joint_progress

        far = actual[np.argmax(np.linalg.norm(actual - start, axis=1))]
        true_displacement = float(joint_progress(true_joint, start, far))
    span = np.linspace(-0.1, 1.1, 200) * true_displacement
    true_path = np.asarray(joint_trajectory(true_joint.joint_type, start[None], true_joint.axis, true_joint.origin,
                                            span))[:, 0]
    planned = [np.asarray(p.points, np.float64).reshape(-1, 3) for p in plans]
    centre, basis = _plane(np.concatenate([true_path, actual, *planned]))

    def flat(x):
        return (x - centre) @ basis.T

    fig, (ax_path, ax_err) = plt.subplots(1, 2, figsize=(11, 4.8))
    colours = plt.cm.viridis(np.linspace(0.15, 0.85, len(plans)))
    t = flat(true_path)
    ax_path.plot(t[:, 0], t[:, 1], color="black", lw=2.5, label="true path")
    for i, (points, colour) in enumerate(zip(planned, colours)):
        f = flat(np.concatenate([_plan_start(plans[i], points), points]))
        label = "plan 0 (first estimate)" if i == 0 else f"plan {i} (after refit {i})"
        ax_path.plot(f[:, 0], f[:, 1], "--", color=colour, lw=1.5, label=label)
    a = flat(actual)
    ax_path.scatter(a[:, 0], a[:, 1], s=10, color="tab:red", zorder=3, label="actual grasp point")
    s = flat(start[None])
    ax_path.scatter(s[:, 0], s[:, 1], s=60, marker="*", color="tab:orange", zorder=4, label="start")
    ax_path.set_aspect("equal", adjustable="datalim")
    ax_path.set_xlabel("in-plane direction 1")
    ax_path.set_ylabel("in-plane direction 2")
    ax_path.set_title("planned paths over the refits")
    ax_path.legend(fontsize=7, loc="best")

    axis_err, origin_err = refit_errors(plans, true_joint)
    steps = np.arange(len(plans))
    ax_err.plot(steps, axis_err, "o-", color="tab:blue", label="axis error (deg)")
    ax_err.set_xlabel("refit (0 = first estimate)")
    ax_err.set_ylabel("axis error (deg)", color="tab:blue")
    ax_err.set_xticks(steps)
    ax_err.set_ylim(bottom=0)
    if np.all(np.isfinite(origin_err)):
        twin = ax_err.twinx()
        twin.plot(steps, origin_err, "s--", color="tab:green", label="origin error")
        twin.set_ylabel("origin error (axis-line distance, units of the object)", color="tab:green")
        twin.set_ylim(bottom=0)
    ax_err.set_title("joint error per refit")
    if title:
        fig.suptitle(title)
    return save_figure(fig, out_path)


def _plan_start(plan: Plan, points: np.ndarray) -> np.ndarray:
    """The plan's start point (1, 3): step 0 is one step past it, so undo one step along the plan's own joint."""
    displacements = np.asarray(plan.displacements, np.float64).reshape(-1)
    if len(displacements) < 2:
        return points[:1]
    step = displacements[1] - displacements[0]
    return np.asarray(joint_trajectory(plan.joint.joint_type, points[:1], plan.joint.axis, plan.joint.origin,
                                       np.array([-step])), np.float64)[0]
