"""`make demo`: the whole of GAMMA end to end on an embedded default object.

1. object: a procedural object is generated, written as a PartNet-Mobility folder, read back, converted to MJCF and
   drawn with its joint axes (`<name>.png`);
2. one trial of the manipulation protocol (`manip.tasks`): pull a door, the paper's signature case, or, when the
   object has no door the protocol admits, pull a drawer (`DemoConfig.tasks`: the first task with an eligible part);
3. the trial exactly as the manipulation benchmark runs it (`eval.manipulation.prepare_trial_details` and
   `execute_prepared`, shared with `gamma-jax eval manipulation`): one labelled partial cloud rendered at the
   trial's initial state; the articulation estimated with the shipped weights (`<name>_prediction.png`, estimate
   vs truth); grasp proposals on the estimated part scored by the shipped affordance scorer and the top-1 chosen
   (`<name>_grasps.png`); the receding-horizon pull in the native MuJoCo engine with the joint refitted between
   segments (`<name>_refits.png`: planned vs actual grasp-point paths over the refits and the joint error per
   refit; `<name>_joint.png`: the part's joint value over time against the start, the goal and the success band);
4. one JSON of every number (`demo.json`, also returned and printed by the command line): the object, the
   estimate's errors, the chosen grasp and its score, the refit's errors per segment, the final joint value, the
   goal, the protocol's outcome, wall time per stage, the pictures and the config.

Without the articulation weights the object half still runs and the rest is recorded as skipped; without the grasp
scorer the grasp is a random valid proposal (recorded).
"""

from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
from pathlib import Path
from typing import Callable

import numpy as np

from gamma_jax.eval.manipulation import ManipBenchConfig
from gamma_jax.grasp.proposals import ProposalConfig
from gamma_jax.manip.execute import ExecuteConfig


@dataclasses.dataclass(frozen=True)
class DemoConfig:
    """What the demo runs (recorded in demo.json). The defaults are the manipulation benchmark's."""

    tasks: tuple[str, ...] = ("pull-door", "pull-drawer")  # the first task the object has an eligible part for
    attempts: int = 3  # trial draws tried in turn until one reaches execution (each failure is recorded)
    engine: str = "native"  # the rollout engine: native MuJoCo (the CPU path) or "mjx"
    manip: ManipBenchConfig = ManipBenchConfig(
        trials=1, proposal=ProposalConfig(num_grasps=128, grasp_candidates=1024, num_pushes=64, push_candidates=256),
        execute=ExecuteConfig())

    def __post_init__(self):
        from gamma_jax.manip.tasks import TASKS

        unknown = [t for t in self.tasks if t not in TASKS]
        if unknown or not self.tasks:
            raise ValueError(f"DemoConfig.tasks: unknown {unknown or self.tasks!r}; expected names of {list(TASKS)}")
        if self.attempts < 1:
            raise ValueError("DemoConfig.attempts must be >= 1")


STAGES = {
    "object": "object: generate, write as PartNet-Mobility, read back, convert to MJCF, draw",
    "weights": "load the articulation network and the grasp scorer",
    "scene": "the object with the hand in MuJoCo, the trial drawn, the native rollout engine",
    "render": "render one labelled partial cloud at the trial's initial state",
    "estimate": "articulation network + clustering: parts, joint types, axes, origins",
    "proposals": "grasp proposals on the estimated part",
    "scores": "affordance scorer: score the proposals, choose the top-1",
    "execute": "adaptive pull in MuJoCo: receding-horizon segments, the joint refitted between them",
    "figures": "figures and demo.json",
}


def print_progress(stage: str, elapsed: float) -> None:
    """The command line's progress: one line a stage on stderr (stdout carries the JSON)."""
    print(f"[demo {elapsed:6.1f} s] {STAGES.get(stage, stage)}", file=sys.stderr, flush=True)


class _Clock:
    """Wall time per stage: `start(name)` ends the running stage and begins `name` (told to `progress_fn`)."""

    def __init__(self, progress_fn: Callable[[str, float], None] | None):
        self.progress_fn = progress_fn
        self.begun = time.perf_counter()
        self.seconds: dict[str, float] = {}
        self._name, self._since = None, self.begun

    def start(self, name: str | None) -> None:
        now = time.perf_counter()
        if self._name is not None:
            self.seconds[self._name] = round(self.seconds.get(self._name, 0.0) + now - self._since, 3)
        self._name, self._since = name, now
        if name is not None and self.progress_fn is not None:
            self.progress_fn(name, now - self.begun)

    def stop(self) -> dict[str, float]:
        self.start(None)
        return {**self.seconds, "total": round(time.perf_counter() - self.begun, 3)}


def run_demo(category: str = "cabinet", seed: int = 0, out: str | Path = "out/demo", *, cache_dir=None,
             checkpoint=None, scorer_checkpoint=None, config: DemoConfig = DemoConfig(),
             progress_fn: Callable[[str, float], None] | None = None) -> dict:
    """Run the demo into `out`; returns the JSON-able summary also written to `out/demo.json`: the converted
    object's summary (as `objects convert` reports it) and its `picture`, `object` (the same in brief), then
    `prediction`, `trial`, `grasp`, `manipulation`, `seconds` (wall time per stage), `pictures`, `config`, `seed`,
    `commit`, `device`, `json`.
    `progress_fn(stage, elapsed_s)` is called as each stage begins (`print_progress` prints it)."""
    from gamma_jax.objects.mjcf import convert
    from gamma_jax.objects.partnet import load_partnet
    from gamma_jax.objects.plot import plot_model
    from gamma_jax.objects.procedural import generate_folders

    clock = _Clock(progress_fn)
    clock.start("object")
    out = Path(out)
    (folder,) = generate_folders(category, 1, seed, out / "objects")
    obj = load_partnet(folder)
    result = convert(obj, out / "mjcf" / folder.name, cache_dir=cache_dir)
    summary = result.summary()
    movable = tuple(part["joint"] for part in summary["movable_parts"])
    summary["picture"] = str(plot_model(result.model, out / f"{folder.name}.png", open_fraction=0.6,
                                        movable_joints=movable,
                                        title=f"{obj.category} (seed {seed}): {len(movable)} movable parts"))
    pictures = [summary["picture"]]
    summary["object"] = {"name": obj.name, "category": obj.category, "seed": seed, "folder": str(folder),
                         "xml": str(result.xml_path), "movable_parts": len(movable), "picture": summary["picture"]}

    clock.start("weights")
    from gamma_jax.infer.predict import load_predictor

    try:
        predictor = load_predictor(checkpoint)
    except FileNotFoundError as err:  # no weights: the object half of the demo still stands
        summary["prediction"] = {"skipped": str(err)}
    else:
        if checkpoint is not None and scorer_checkpoint is None:  # the shipped scorer reads the shipped network
            scorer, scorer_source = None, ("none: the shipped scorer was trained on the shipped network's features, "
                                           "not on --checkpoint's; a random valid grasp (give --scorer to score)")
        else:
            scorer, scorer_source = _load_scorer(predictor, scorer_checkpoint)
        summary.update(_run_trial(clock, config, out, obj, folder.name, result.xml_path, seed, predictor, scorer,
                                  scorer_source, pictures))
    return _finish(summary, pictures, clock, config, out, seed)


def _load_scorer(predictor, path):
    from gamma_jax.assets import CHECKPOINTS
    from gamma_jax.cli.grasp import DEFAULT_SCORER, load_scorer_for

    try:
        return load_scorer_for(predictor, path), str(path or CHECKPOINTS / DEFAULT_SCORER)
    except FileNotFoundError as err:  # no scorer: the grasp is a random valid proposal
        return None, f"none ({err}): a random valid grasp"


def _run_trial(clock, config: DemoConfig, out: Path, obj, name: str, xml_path, seed: int, predictor, scorer,
               scorer_source: str, pictures: list) -> dict:
    """Steps 2 and 3 of the module docstring: {"trial", "prediction", "grasp", "manipulation"}."""
    import jax
    import mujoco

    from gamma_jax.data.config import cpu_config
    from gamma_jax.eval.manipulation import execute_prepared, prepare_trial_details
    from gamma_jax.manip.tasks import TASKS, eligible_parts, sample_trial
    from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
    from gamma_jax.sim.rollout import make_rollout

    clock.start("scene")
    render = dataclasses.replace(cpu_config().render, num_points=predictor.net_config.num_points)
    gscene = build_gripper_scene(xml_path, GripperConfig.cpu())
    scene, model = gscene.scene, gscene.model
    diagonal = 2 * scene.radius  # as the benchmark takes it
    adr = model.jnt_qposadr[scene.part_joints]
    low, high = scene.state_low[adr], scene.state_high[adr]
    trial = {"rule": f"the first of {list(config.tasks)} the object has an eligible part for", "task": None,
             "failed_attempts": []}
    task = next((TASKS[t] for t in config.tasks if eligible_parts(TASKS[t], scene.part_type, low, high, diagonal)),
                None)
    if task is None:
        reason = f"no movable part is eligible for {list(config.tasks)}"
        return {"trial": trial, **{k: {"skipped": reason} for k in ("prediction", "grasp", "manipulation")}}
    trial["task"] = task.name
    rng = np.random.default_rng(seed)
    engine = make_rollout(gscene, config.engine)
    estimated = None
    try:
        for attempt in range(config.attempts):
            setup = sample_trial(rng, task, scene.part_type, adr, scene.state_low, scene.state_high, model.qpos0,
                                 diagonal)
            key = jax.random.fold_in(jax.random.key(seed % 2**31), attempt)
            prepared = prepare_trial_details(task, setup, gscene, predictor, scorer, render, key, "full",
                                             config.manip, rng, stage_fn=clock.start)
            if prepared.estimate is not None:
                estimated = prepared  # the latest attempt that got as far as an estimate: drawn even if it failed
            if not prepared.record["failure"]:
                break
            trial["failed_attempts"].append(prepared.record["failure"])
        record = prepared.record
        joint = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, int(scene.part_joints[setup.part]))
        trial.update(part=setup.part, part_joint=joint, joint_type=task.joint_type.name.lower(), delta=setup.delta,
                     start=setup.start, goal=setup.goal, failure=record["failure"], diagonal=diagonal,
                     object_qpos=np.asarray(setup.object_qpos)[adr].tolist())
        sections = {"trial": trial}
        if estimated is None:
            sections["prediction"] = {"skipped": record["failure"]}
        else:
            sections["prediction"] = _prediction(estimated, obj, out, name, diagonal, predictor, pictures)
            if estimated is not prepared:
                sections["prediction"]["attempt"] = "an earlier attempt's cloud (the last one failed before estimation)"
        if record["failure"]:
            return {**sections, "grasp": {"skipped": record["failure"]},
                    "manipulation": {"skipped": record["failure"]}}
        trial["contact_part"] = record["contact_part"]  # the true part under the chosen contact (-1: the body)
        clock.start("execute")
        done = execute_prepared(gscene, engine, [(setup, record)], "full", config.manip, diagonal)
    finally:
        getattr(engine, "close", lambda: None)()
    clock.start("figures")
    sections["grasp"] = _grasp(prepared, out, name, config, scorer_source, pictures)
    sections["manipulation"] = _manipulation(gscene, setup, record, done, out, name, diagonal, config, pictures)
    return sections


def _prediction(prepared, obj, out: Path, name: str, diagonal: float, predictor, pictures: list) -> dict:
    """The estimate vs the truth on the trial's cloud: its errors and the figure."""
    from gamma_jax.eval.metrics import evaluate_sample
    from gamma_jax.eval.modeling import samples_from_arrays
    from gamma_jax.eval.report import plot_prediction

    sample = next(samples_from_arrays({**prepared.arrays, "category": obj.category, "object": obj.name,
                                       "diagonal": diagonal}))
    estimate = prepared.estimate
    scored = evaluate_sample(estimate, sample)
    picture = plot_prediction(sample, estimate, out / f"{name}_prediction.png",
                              title=f"{obj.category}: predicted (solid) vs true (dashed) axes")
    (out / f"{name}_prediction.json").write_text(estimate.to_json())
    pictures.append(str(picture))
    return {"checkpoint": predictor.source, "picture": str(picture), "parts_found": len(estimate.parts),
            "parts_visible": int(scored.num_true), "message": estimate.message,
            "axis_err_deg": [round(float(e), 2) for e in scored.pair_axis_err_deg],
            "origin_err_cm": [round(100 * float(e), 2) for e in scored.origin_err_m],
            "types": [int(p.joint_type) for p in estimate.parts]}


def _grasp(prepared, out: Path, name: str, config: DemoConfig, scorer_source: str, pictures: list) -> dict:
    """The chosen grasp among the scored proposals: numbers and the figure."""
    from gamma_jax.grasp.plot import plot_proposals
    from gamma_jax.grasp.types import ProposalKind, take

    record, proposals, arrays = prepared.record, prepared.proposals, prepared.arrays
    points = np.asarray(arrays["points"][0])
    valid = np.asarray(proposals.valid) & (np.asarray(proposals.kind) == ProposalKind.GRASP)
    target = np.asarray(arrays["instance"][0]) == record["part"] + 1
    mask = np.zeros(len(points), bool)
    mask[np.asarray(prepared.part.point_indices)] = True
    scores = None if prepared.scores is None else np.asarray(prepared.scores, np.float64)
    grasps = np.nonzero(np.asarray(proposals.kind) == ProposalKind.GRASP)[0]  # the figure: grasps only (a pull)
    picture = plot_proposals(out / f"{name}_grasps.png", points, take(proposals, grasps),
                             None if scores is None else scores[grasps], part=mask,
                             chosen=int(np.searchsorted(grasps, prepared.index)),
                             hand=config.manip.proposal, camera_rotation=arrays["camera_rotation"][0],
                             camera_position=arrays["camera_position"][0],
                             title=f"{int(valid.sum())} valid grasps on the estimated part, coloured by the "
                                   f"scorer; the chosen #{prepared.index} as a hand (score "
                                   f"{record['score'] if record['score'] is not None else float('nan'):.3f})")
    pictures.append(str(picture))
    valid_scores = scores[valid] if scores is not None else np.array([])
    return {"scorer": scorer_source, "num_proposals": int(proposals.num), "num_grasp_proposals": int(len(grasps)),
            "num_valid_grasps": int(valid.sum()),
            "chosen": int(prepared.index), "score": record["score"],
            "score_rank": None if scores is None else int(np.sum(valid_scores > scores[prepared.index])) + 1,
            "valid_score_min": float(valid_scores.min()) if valid_scores.size else None,
            "valid_score_median": float(np.median(valid_scores)) if valid_scores.size else None,
            "valid_score_max": float(valid_scores.max()) if valid_scores.size else None,
            "width": record["width"], "position_world": np.asarray(record["position"]).tolist(),
            "rotation_world": np.asarray(record["rotation"]).tolist(),
            "estimated_part_iou": float(np.sum(mask & target) / max(np.sum(mask | target), 1)),
            "estimated_part_type": int(prepared.part.joint_type), "picture": str(picture)}


def _manipulation(gscene, setup, record: dict, done, out: Path, name: str, diagonal: float, config: DemoConfig,
                  pictures: list) -> dict:
    """The pull: outcome, per-segment refit errors, and the two figures."""
    from gamma_jax.eval.manipulation import axis_error_deg, origin_error
    from gamma_jax.manip.plot import plot_refits
    from gamma_jax.manip.types import JointEstimate
    from gamma_jax.sim import primitives
    from gamma_jax.types import JointType

    revolute = int(setup.task.joint_type) == JointType.REVOLUTE
    true_axis, true_origin = np.asarray(record["true_axis"]), np.asarray(record["true_origin"])
    refits = []
    for segment, joint in enumerate(done.joints):
        axis, origin = np.asarray(joint.axis[0]), np.asarray(joint.origin[0])
        line = origin_error(axis, origin, true_axis, true_origin) if revolute else None
        refits.append({"after_segment": segment, "joint_type": int(joint.joint_type[0]),
                       "axis_err_deg": axis_error_deg(axis, true_axis),
                       "origin_err_m": line, "origin_err_norm": None if line is None else line * 200.0 / diagonal,
                       "axis": axis.tolist(), "origin": origin.tolist()})
    plans = _plans(done)
    truth = JointEstimate.create(setup.task.joint_type, true_axis, true_origin)
    start = _plan_start(plans[0])
    segments = len(plans)
    plans.append(_final_plan(done, start, float(record["goal_psi"]), config.manip.execute.horizon))
    refit_png = plot_refits(plans, done.actual_points[0], truth, out / f"{name}_refits.png", start_point=start,
                            true_displacement=setup.delta,
                            title=f"{setup.task.name} in MuJoCo: {segments} segments of "
                                  f"{config.manip.execute.horizon} waypoints, the joint refitted after each "
                                  f"(plan {segments}: what the last refit would still do)")
    values = np.asarray(done.part_values[0], np.float64)
    joint_png = plot_joint_value(values, gscene.config.control_dt, setup, out / f"{name}_joint.png",
                                 contact_steps=primitives.grasp_steps(gscene.config))
    pictures += [str(refit_png), str(joint_png)]
    unit = "rad" if revolute else "m"
    return {"engine": config.engine, "unit": unit, "start": setup.start, "goal": setup.goal, "delta": setup.delta,
            "final": record["final"], "success": record["success"], "moved": record["moved"],
            "normalised_distance": record["normalised_distance"],
            "success_rule": "|q_T - q_goal| <= 0.15 Delta (VAT-Mart)",
            "goal_psi": float(record["goal_psi"]), "segments": segments, "refits": refits,
            "axis_err_deg_before": record["axis_err_before"], "axis_err_deg_after": record["axis_err_after"],
            "origin_err_norm_before": record["origin_err_before"] if revolute else None,
            "origin_err_norm_after": record["origin_err_after"] if revolute else None,
            "opening_after_contact": float(done.opening_after_contact[0]), "control_steps": int(done.control_steps),
            "physics_steps": int(done.physics_steps), "simulated_s": float(len(values) * gscene.config.control_dt),
            "max_value": float(values.max()), "min_value": float(values.min()),
            "refits_picture": str(refit_png), "joint_picture": str(joint_png)}


def _plans(done) -> list:
    """The executed trial's plans (one a segment) as unbatched Plans (their displacements: equal steps along
    the plan's own joint, which is all `plot_refits` reads of them)."""
    import jax.numpy as jnp

    from gamma_jax.manip.planner import joint_progress
    from gamma_jax.manip.types import JointEstimate, Plan

    plans = []
    for joint, points in zip(done.joints, done.planned_points):  # joints[-1], after the last refit, planned nothing
        one = JointEstimate(joint_type=joint.joint_type[0], axis=joint.axis[0], origin=joint.origin[0])
        points = np.asarray(points[0], np.float64)
        step = float(joint_progress(one, points[0], points[1])) if len(points) > 1 else 0.0
        plans.append(Plan(joint=one, points=jnp.asarray(points), displacements=jnp.arange(len(points)) * step,
                          rotations=jnp.broadcast_to(jnp.eye(3), (len(points), 3, 3))))
    return plans


def _final_plan(done, start, goal: float, horizon: int):
    """The plan the last refit makes from where the grasp point ended (drawn, never executed)."""
    from gamma_jax.manip.planner import replan
    from gamma_jax.manip.types import JointEstimate

    last = done.joints[-1]
    joint = JointEstimate(joint_type=last.joint_type[0], axis=last.axis[0], origin=last.origin[0])
    return replan(joint, np.asarray(start, np.float32), np.asarray(done.actual_points[0, -1], np.float32),
                  np.eye(3, dtype=np.float32), np.float32(goal), horizon)


def _plan_start(plan) -> np.ndarray:
    """Where the grasp point started the trial: one step back from the first plan's first waypoint."""
    from gamma_jax.kinematics import joint_trajectory

    points = np.asarray(plan.points, np.float64)
    step = float(plan.displacements[1] - plan.displacements[0]) if len(points) > 1 else 0.0
    return np.asarray(joint_trajectory(plan.joint.joint_type, points[:1], plan.joint.axis, plan.joint.origin,
                                       np.array([-step])), np.float64)[0, 0]


def plot_joint_value(values: np.ndarray, dt: float, setup, out_path: Path, contact_steps: int = 0) -> Path:
    """PNG: the target part's joint value after every control step, with the start, the goal, the success band
    (goal +- 0.15 Delta) and the first `contact_steps` (approach and grip) shaded."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from gamma_jax.manip.tasks import SUCCESS_TOLERANCE
    from gamma_jax.plotting import save_figure
    from gamma_jax.types import JointType

    revolute = int(setup.task.joint_type) == JointType.REVOLUTE
    scale, unit = (180.0 / math.pi, "deg") if revolute else (100.0, "cm")
    t = np.arange(1, len(values) + 1) * dt
    fig, ax = plt.subplots(figsize=(8, 4.2))
    band = SUCCESS_TOLERANCE * setup.delta
    ax.axhspan((setup.goal - band) * scale, (setup.goal + band) * scale, color="tab:green", alpha=0.15,
               label="success band (goal +- 0.15 Delta)")
    ax.axhline(setup.goal * scale, color="tab:green", lw=1.5, label="goal")
    ax.axhline(setup.start * scale, color="grey", ls="--", lw=1, label="start")
    if contact_steps:
        ax.axvspan(0.0, contact_steps * dt, color="grey", alpha=0.12, label="approach and grip")
    ax.plot(t, values * scale, color="tab:blue", lw=2, label="joint value (MuJoCo)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(f"joint value ({unit})")
    ax.set_title(f"{setup.task.name}: final {values[-1] * scale:.1f} {unit}, goal {setup.goal * scale:.1f} {unit}")
    ax.legend(fontsize=8, loc="best")
    return save_figure(fig, out_path)


def _finish(summary: dict, pictures: list, clock: _Clock, config: DemoConfig, out: Path, seed: int) -> dict:
    from gamma_jax import configs
    from gamma_jax.provenance import device_description, git_commit

    summary.update(seed=seed, pictures=pictures, config=configs.to_dict(config), commit=git_commit(),
                   device=device_description())
    summary["seconds"] = clock.stop()
    path = out / "demo.json"
    summary["json"] = str(path)
    path.write_text(json.dumps(_plain(summary), indent=1, allow_nan=False) + "\n")
    return _plain(summary)


def _plain(value):
    """JSON-ready: numpy scalars and arrays as Python numbers and lists, non-finite floats as None."""
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, (np.bool_, bool)):
        return bool(value)
    if isinstance(value, (np.integer, int)):
        return int(value)
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    return value
