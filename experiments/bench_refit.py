"""Speed (and accuracy) of one jitted, vmapped refit (`gamma_jax.manip.refit.refit_batch`) at several batch sizes.

    python experiments/bench_refit.py --out experiments/results/bench_refit_cpu [--config cpu|gpu]
        [--batches 1 64 1024] [--points 48] [--repeats 3] [--batch-chunk K]
    python experiments/bench_refit.py --out experiments/results/bench_refit_cpu --figure   # the figure only

Trials are synthetic and half doors, half drawers: a trial-long buffer of `--points` grasp-point positions (doors: a
grasp point 0.3-0.5 m from a near-vertical hinge opened 30-70 deg; drawers: 10-20 cm along a near-horizontal
slide), 2 mm RMS noise, the prior joint 20 deg and 10 cm off (the joint type right). Each batch size is compiled
once (reported apart), then timed over `--repeats` calls (median). Accuracy (axis error before / after, the
revolute origin error, the type kept) is measured on the largest batch. Writes bench_refit.json and bench_refit.md
(device, date, commit, config, command); with `--batch-chunk K` (overriding the preset's `batch_chunk`: 0 vmaps the
whole batch, K > 0 vmaps K trials at a time) bench_refit_chunkK.json / .md. `--figure` instead runs a kinematic
receding-horizon loop (a door whose grasp point follows the true arc wherever the plan pulls it, 1 mm noise; no
physics) and writes refits_door.png / refits_door.json: the planned arcs converging onto the true arc.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.kinematics import axis_angle_error_deg, joint_trajectory, line_distance, rodrigues
from gamma_jax.manip import planner
from gamma_jax.manip.plot import plot_refits, refit_errors
from gamma_jax.manip.refit import RefitConfig, refit_batch, refit_jit
from gamma_jax.manip.types import JointEstimate
from gamma_jax.provenance import device_description, git_commit
from gamma_jax.types import JointType

NOISE_RMS = 0.002


def _unit(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def synthetic_trials(batch: int, points: int, seed: int) -> dict:
    """Batched (true joints, prior joints, start points, actual points) of `batch` trials, half doors."""
    rng = np.random.default_rng(seed)
    types = np.where(np.arange(batch) % 2 == 0, int(JointType.REVOLUTE), int(JointType.PRISMATIC))
    door = types == JointType.REVOLUTE
    axis = _unit(rng.normal(size=(batch, 3)) * np.where(door[:, None], [0.1, 0.1, 1.0], [1.0, 1.0, 0.1]))
    origin = rng.uniform(-0.5, 0.5, (batch, 3))
    radial = _unit(np.cross(axis, rng.normal(size=(batch, 3))))
    grasp = origin + rng.uniform(0.3, 0.5, (batch, 1)) * radial + rng.uniform(-0.3, 0.3, (batch, 1)) * axis
    motion = np.where(door, np.radians(rng.uniform(30, 70, batch)), rng.uniform(0.10, 0.20, batch))
    motion *= rng.choice([-1.0, 1.0], batch)
    values = motion[:, None] * np.linspace(0.0, 1.0, points + 1)[None]
    path = jax.vmap(lambda t, p, u, q, v: joint_trajectory(t, p[None], u, q, v)[:, 0])(
        types, grasp, axis, origin, values)
    path = np.asarray(path) + rng.normal(scale=NOISE_RMS / np.sqrt(3), size=(batch, points + 1, 3))
    tilt_about = _unit(np.cross(axis, rng.normal(size=(batch, 3))))
    prior_axis = np.einsum("bij,bj->bi", np.asarray(jax.vmap(rodrigues)(tilt_about, np.full(batch, np.radians(20)))),
                           axis)
    shift = rng.normal(size=(batch, 3))
    shift = _unit(shift - np.sum(shift * axis, axis=1, keepdims=True) * axis)
    as_joint = lambda a, q: JointEstimate(joint_type=jnp.asarray(types, jnp.int32), axis=jnp.asarray(a, jnp.float32),
                                          origin=jnp.asarray(q, jnp.float32))
    return {"true": as_joint(axis, origin), "prior": as_joint(prior_axis, origin + 0.1 * shift),
            "start": jnp.asarray(path[:, 0], jnp.float32), "actual": jnp.asarray(path[:, 1:], jnp.float32)}


def accuracy(trials: dict, result) -> dict:
    true, prior, fitted = trials["true"], trials["prior"], result.joint
    door = np.asarray(true.joint_type) == JointType.REVOLUTE
    before = np.asarray(axis_angle_error_deg(prior.axis, true.axis))
    after = np.asarray(axis_angle_error_deg(fitted.axis, true.axis))
    origin = np.asarray(line_distance(fitted.origin, fitted.axis, true.origin, true.axis))
    summary = {"axis_err_deg_before_median": float(np.median(before))}
    for name, mask in (("door", door), ("drawer", ~door)):
        summary[f"{name}_axis_err_deg_after_median"] = float(np.median(after[mask]))
        summary[f"{name}_axis_err_deg_after_p90"] = float(np.percentile(after[mask], 90))
        summary[f"{name}_type_kept_rate"] = float(np.mean(np.asarray(fitted.joint_type)[mask]
                                                          == np.asarray(true.joint_type)[mask]))
    summary["door_origin_err_m_after_median"] = float(np.median(origin[door]))
    summary["door_origin_err_m_after_p90"] = float(np.percentile(origin[door], 90))
    return summary


def time_batch(config: RefitConfig, batch: int, points: int, repeats: int, seed: int) -> tuple[dict, dict, object]:
    trials = synthetic_trials(batch, points, seed)
    args = (trials["prior"], trials["start"], trials["actual"])
    start = time.perf_counter()
    jax.block_until_ready(refit_batch(*args, config=config))
    compile_s = time.perf_counter() - start
    seconds = []
    for _ in range(repeats):
        start = time.perf_counter()
        result = jax.block_until_ready(refit_batch(*args, config=config))
        seconds.append(time.perf_counter() - start)
    median = float(np.median(seconds))
    row = {"batch": batch, "compile_and_first_call_s": compile_s, "median_s": median, "repeats": repeats,
           "trials_per_s": batch / median, "ms_per_trial": 1e3 * median / batch}
    return row, trials, result


def markdown(report: dict) -> str:
    cfg = report["config"]
    lines = [f"# Refit speed ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ",
             f"Commit `{report['commit']}`. Config `{report['config_name']}`: {cfg['steps']} Adam steps a fit, the "
             f"Hungarian every {cfg['assign_every']} (so {cfg['steps'] // cfg['assign_every']} solves a fit), "
             f"L = {cfg['num_plan_points']} planned points, H = {report['points']} actual points a trial, "
             f"type re-decision {'on (two fits a trial)' if cfg['redecide_type'] else 'off'}, batches "
             + (f"vmapped {cfg['batch_chunk']} trials at a time." if cfg.get("batch_chunk") else "vmapped whole.")
             + "", "",
             f"Host: {report['cpu_count']} CPU cores; 1-minute load average before / after each batch "
             f"{', '.join(f'{x:.1f}' for x in report['load_average_1min'])} (other work shared the machine).", "",
             "| batch | compile + first call (s) | median call (s) | trials/s | ms a trial |", "|---|---|---|---|---|"]
    for row in report["rows"]:
        lines.append(f"| {row['batch']} | {row['compile_and_first_call_s']:.1f} | {row['median_s']:.3f} | "
                     f"{row['trials_per_s']:.1f} | {row['ms_per_trial']:.2f} |")
    acc = report["accuracy"]
    lines += ["", f"Accuracy on the batch of {report['accuracy_batch']} (half doors 30-70 deg, half drawers 10-20 cm, "
              f"2 mm RMS noise, prior 20 deg / 10 cm off): axis error {acc['axis_err_deg_before_median']:.1f} deg -> "
              f"doors median {acc['door_axis_err_deg_after_median']:.2f} (p90 "
              f"{acc['door_axis_err_deg_after_p90']:.2f}), drawers median {acc['drawer_axis_err_deg_after_median']:.2f}"
              f" (p90 {acc['drawer_axis_err_deg_after_p90']:.2f}); door origin (axis-line distance) median "
              f"{100 * acc['door_origin_err_m_after_median']:.2f} cm "
              f"(p90 {100 * acc['door_origin_err_m_after_p90']:.2f});"
              f" type kept: doors {100 * acc['door_type_kept_rate']:.1f} %, drawers "
              f"{100 * acc['drawer_type_kept_rate']:.1f} %."]
    return "\n".join(lines) + "\n"


def receding_horizon_figure(out: Path, segments: int = 4, horizon: int = 10, seed: int = 0) -> dict:
    """Plan, follow the true door for H steps, refit on every point so far, replan; write the PNG and JSON."""
    rng = np.random.default_rng(seed)
    true = JointEstimate.create("revolute", [0.0, 0.0, 1.0], [0.0, 0.0, 0.5])
    prior = JointEstimate.create("revolute", np.asarray(rodrigues(np.array([1.0, 0.0, 0.0]), np.radians(15.0)))[:, 2],
                                 [0.06, -0.03, 0.5])
    start = np.array([0.0, 0.45, 0.9], np.float32)
    goal = np.radians(60.0)
    psi, point, rotation = prior, jnp.asarray(start), jnp.eye(3)
    buffer, valid = np.zeros((segments * horizon, 3), np.float32), np.zeros(segments * horizon, bool)
    plans = []
    for segment in range(segments):
        plan = planner.replan(psi, start, point, rotation, goal, horizon * (segments - segment))
        plans.append(plan)
        head = planner.plan_head(plan, horizon)
        # The part moves only along its true arc: the grasp point goes where the true joint puts the waypoint.
        reached = planner.joint_progress(true, start, head.points)
        actual = np.asarray(joint_trajectory(true.joint_type, start[None], true.axis, true.origin, reached))[:, 0]
        actual = actual + rng.normal(scale=1e-3 / np.sqrt(3), size=actual.shape)
        buffer[segment * horizon:(segment + 1) * horizon], valid[segment * horizon:(segment + 1) * horizon] = \
            actual, True
        psi = refit_jit(psi, start, buffer, valid, config=RefitConfig()).joint
        point, rotation = jnp.asarray(actual[-1]), head.rotations[-1]
    plans.append(planner.replan(psi, start, point, rotation, goal, horizon))
    axis_err, origin_err = refit_errors(plans, true)
    png = plot_refits(plans, buffer, true, out / "refits_door.png", start_point=start, true_displacement=goal,
                      title="kinematic door (hinge 0.45 m away, prior 15 deg / 6.7 cm off), 4 segments of 10 steps")
    report = {"axis_err_deg_per_plan": axis_err.tolist(), "origin_err_m_per_plan": origin_err.tolist(),
              "final_angle_deg": float(np.degrees(planner.joint_progress(true, start, buffer[-1]))),
              "goal_deg": 60.0, "segments": segments, "horizon": horizon, "seed": seed, "png": png.name,
              "commit": git_commit(), "device": device_description(), "command": "python " + " ".join(sys.argv)}
    (out / "refits_door.json").write_text(json.dumps(report, indent=1) + "\n")
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--config", choices=["cpu", "gpu"], default="cpu")
    parser.add_argument("--batches", type=int, nargs="+", default=[1, 64, 1024])
    parser.add_argument("--points", type=int, default=48, help="H, actual points a trial")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch-chunk", type=int, default=None, help="override the preset's batch_chunk")
    parser.add_argument("--figure", action="store_true", help="only the kinematic receding-horizon figure")
    args = parser.parse_args()
    if args.figure:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        print(json.dumps(receding_horizon_figure(out), indent=1))
        return
    config = getattr(RefitConfig, args.config)()
    if args.batch_chunk is not None:
        config = dataclasses.replace(config, batch_chunk=args.batch_chunk)
    rows, last, load = [], None, [os.getloadavg()[0]]
    for batch in args.batches:
        row, trials, result = time_batch(config, batch, args.points, args.repeats if batch < 1024 else 1, args.seed)
        rows.append(row)
        load.append(os.getloadavg()[0])
        print(json.dumps(row), flush=True)
        last = (batch, trials, result)
    report = {"device": device_description(), "date": datetime.date.today().isoformat(), "commit": git_commit(),
              "command": "python " + " ".join(sys.argv), "config_name": args.config,
              "config": dataclasses.asdict(config), "cpu_count": os.cpu_count(),
              "load_average_1min": load, "points": args.points, "seed": args.seed, "rows": rows,
              "accuracy_batch": last[0], "accuracy": accuracy(last[1], last[2])}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    name = "bench_refit" if args.batch_chunk is None else f"bench_refit_chunk{args.batch_chunk}"
    (out / f"{name}.json").write_text(json.dumps(report, indent=1) + "\n")
    (out / f"{name}.md").write_text(markdown(report))
    print(markdown(report))


if __name__ == "__main__":
    main()
