"""The manipulation benchmark: the whole of GAMMA per trial, on any objects, in the paper's four tasks.

Per trial (`manip.tasks` protocol): draw the part, Delta and the initial state; render one partial cloud there; the
articulation network + clustering estimate the parts; the estimated part that overlaps the target part most is the
one manipulated (none overlapping: the trial fails, a modeling failure); proposals on it (grasps for pull, pushes
for push) are ranked (`grasp.affordance`) and the best is executed with the receding-horizon loop
(`manip.execute`), then the protocol's outcomes are measured on the true joint value.
Variants: `full` (scorer + adaptation), `no-affordance` (a random proposal), `no-adaptation` (open loop from the
first estimate), `oracle` (the true joint and the true part's points, adaptation off).
Trials of one object and one variant run as one batch on the rollout engine.
The per-trial pieces are shared with `gamma_jax.demo` (one trial, with figures): `prepare_trial_details` (the record
and the cloud, estimate, proposals and scores behind it; `eval.prepare`, where an object's trials are prepared as one
batch) and `execute_prepared` (the batch's execution and outcomes).
"""

from __future__ import annotations

import dataclasses
import time

import jax
import numpy as np

from gamma_jax import kinematics
from gamma_jax.eval.prepare import (PreparedTrial, approaches_from_behind, prepare_groups,  # noqa: F401 (the API)
                                    prepare_trial, prepare_trial_details, prepare_trials)
from gamma_jax.grasp.proposals import ProposalConfig
from gamma_jax.manip.batching import run_alone
from gamma_jax.manip.execute import ExecuteConfig, execute_steps
from gamma_jax.manip.tasks import Task, outcome, sample_trial
from gamma_jax.manip.types import JointEstimate, stack
from gamma_jax.sim.gripper import GripperScene
from gamma_jax.types import JointType

VARIANTS = ("full", "no-affordance", "no-adaptation", "oracle")


@dataclasses.dataclass(frozen=True)
class ManipBenchConfig:
    trials: int = 5  # per task and object (the paper's count)
    min_iou: float = 0.3  # the estimated part must overlap the target part this much
    push_lead_weight: float = 0.0  # drawer pushes: weight of the leading face in affordance.push_prior
    proposal: ProposalConfig = ProposalConfig(num_grasps=128, grasp_candidates=1024, num_pushes=64,
                                              push_candidates=256)
    execute: ExecuteConfig = ExecuteConfig()
    # `--engine mjx`: every rollout in chunks of this many control steps (`sim.engine_mjx.MjxRollout`), so that
    # segments of any length share one compiled program a batch size (each length its own: first calls of 68-87 s
    # on an H100); a segment's last chunk holds its last target (at most 0.48 s more at 50 Hz). Native ignores it.
    mjx_chunk: int = 25

    def __post_init__(self):
        if not 0.0 <= self.push_lead_weight <= 1.0:
            raise ValueError(f"ManipBenchConfig.push_lead_weight must lie in [0, 1], got {self.push_lead_weight!r}")
        if not (isinstance(self.mjx_chunk, int) and self.mjx_chunk >= 1):
            raise ValueError(f"ManipBenchConfig.mjx_chunk must be a positive number of control steps, "
                             f"got {self.mjx_chunk!r}")

    @classmethod
    def cpu(cls) -> "ManipBenchConfig":
        return cls()

    @classmethod
    def gpu(cls) -> "ManipBenchConfig":
        """The same trials as `cpu` (the same refit since session 18), each object's proposals from one device
        program, normals included (`ProposalConfig.device_batch`)."""
        return cls(proposal=dataclasses.replace(cls().proposal, device_batch=True), execute=ExecuteConfig.gpu())


def axis_error_deg(axis, true_axis) -> float:
    return float(kinematics.axis_angle_error_deg(np.asarray(axis, np.float32), np.asarray(true_axis, np.float32)))


def origin_error(axis, origin, true_axis, true_origin) -> float:
    """Distance between the two axis lines (object units)."""
    return float(kinematics.line_distance(np.asarray(origin, np.float32), np.asarray(axis, np.float32),
                                          np.asarray(true_origin, np.float32), np.asarray(true_axis, np.float32)))


def choice_stream(seed: int, task_index: int, trial: int) -> np.random.Generator:
    """The trial's own generator for its random choices (no-affordance's proposal). Drawing them from the
    generator that draws the trials would shift every later trial's draw in that variant alone."""
    return np.random.default_rng([int(seed) % 2**63, 100 * task_index + trial])


def run_object(gscene: GripperScene, engine, predictor, scorer, render_config, tasks, variant: str,
               config: ManipBenchConfig, seed: int, diagonal: float, category: str, infer_config=None) -> dict:
    """Every trial of every task on one object: {"trials": [records], "absent": [task names], "steps": int,
    "prepare_s": perception + grasp choice, "execute_s": the batched execution with its refits}."""
    return run_objects([(gscene, engine, seed, diagonal, category)], predictor, scorer, render_config, tasks,
                       variant, config, infer_config)[0]


def run_objects(objects, predictor, scorer, render_config, tasks, variant: str, config: ManipBenchConfig,
                infer_config=None) -> list[dict]:
    """`run_object` for several objects: their trials prepared together (`eval.prepare.prepare_groups`: one network
    call, one sampler and one scorer program for the group) and their executions stepped together, so that each
    segment's refits of every object's trials run as one batch (`manip.batching.run_together`). `objects`: (gscene,
    engine, seed, diagonal, category) tuples. Each object's "prepare_s" is its share of the group's preparation, its
    "execute_s" the group's shared execution time."""
    if variant not in VARIANTS:
        raise ValueError(f"unknown variant {variant!r}: expected one of {VARIANTS}")
    from gamma_jax.manip.batching import run_together

    group_start = time.perf_counter()
    draws = [_draw_trials(gscene, tasks, config, seed, diagonal) for gscene, _, seed, diagonal, _ in objects]
    details = prepare_groups([(drawn, item[0]) for (drawn, _), item in zip(draws, objects)], predictor, scorer,
                             render_config, variant, config, infer_config)
    prepare_s = (time.perf_counter() - group_start) / len(objects)  # each object's share of the group's
    staged = []
    for (gscene, engine, _, _, _), (drawn, absent), done in zip(objects, draws, details):
        prepared = [(setup, trial.record) for (_, setup, _, _), trial in zip(drawn, done)]
        runnable = [(s, r) for s, r in prepared if not r["failure"]]
        steps = _execution_steps(gscene, engine, runnable, variant, config) if runnable else None
        staged.append((prepared, runnable, steps, absent, prepare_s))
    prepared_at = time.perf_counter()
    running = [i for i, stage in enumerate(staged) if stage[2] is not None]
    executions = dict(zip(running, run_together([staged[i][2] for i in running], config.execute.refit)))
    execute_s = time.perf_counter() - prepared_at
    results = []
    for i, ((gscene, _, _, diagonal, category), (prepared, runnable, _, absent, prepare_s)) in enumerate(
            zip(objects, staged)):
        done = executions.get(i)
        if done is not None:
            record_outcomes(done, runnable, diagonal)
        trials = []
        for setup, record in prepared:
            if record["failure"]:
                record.update(success=False, moved=False, normalised_distance=1.0)
            trials.append({k: _plain(v) for k, v in record.items() if k not in ("object_qpos",)}
                          | {"category": category})
        results.append({"trials": trials, "absent": sorted(set(absent)),
                        "steps": 0 if done is None else done.physics_steps * len(runnable), "prepare_s": prepare_s,
                        "execute_s": execute_s})
    return results


def _draw_trials(gscene: GripperScene, tasks, config: ManipBenchConfig, seed: int, diagonal: float):
    """The object's drawn trials, (task, setup, key, choice stream) each, and the tasks it has no part for."""
    rng = np.random.default_rng(seed)  # draws the trials only: every variant runs the same ones
    scene, model = gscene.scene, gscene.model
    adr = model.jnt_qposadr[scene.part_joints]
    drawn, absent = [], []
    for t, task in enumerate(tasks):
        for trial in range(config.trials):
            setup = sample_trial(rng, task, scene.part_type, adr, scene.state_low, scene.state_high, model.qpos0,
                                 diagonal)
            if setup is None:
                absent.append(task.name)
                break
            key = jax.random.fold_in(jax.random.key(seed % 2**31), 100 * t + trial)
            drawn.append((task, setup, key, choice_stream(seed, t, trial)))
    return drawn, absent


def _execution_steps(gscene: GripperScene, engine, runnable, variant: str, config: ManipBenchConfig):
    """The `manip.execute.execute_steps` generator of an object's runnable trials, as one batch."""
    joints = stack([JointEstimate.create(r["joint_type"], r["axis"], r["origin"]) for _, r in runnable])
    return execute_steps(gscene, engine, np.stack([r["object_qpos"] for _, r in runnable]),
                         np.array([r["part"] for _, r in runnable]), joints,
                         np.stack([r["position"] for _, r in runnable]), np.stack([r["rotation"] for _, r in runnable]),
                         np.array([r["width"] for _, r in runnable]), np.array([r["push"] for _, r in runnable]),
                         np.array([r["goal_psi"] for _, r in runnable]), config.execute,
                         adaptive=variant in ("full", "no-affordance"),
                         back_push=np.array([bool(r.get("back_push", False)) for _, r in runnable]))


def execute_prepared(gscene: GripperScene, engine, runnable, variant: str, config: ManipBenchConfig,
                     diagonal: float):
    """Execute prepared trials of one object as one batch and add the protocol's outcomes and the refit's errors
    to their records (in place). `runnable`: (TrialSetup, record) pairs whose record has no failure. Returns the
    `manip.execute.Execution` (None when there is nothing to run)."""
    if not runnable:
        return None
    done = run_alone(_execution_steps(gscene, engine, runnable, variant, config), config.execute.refit)
    record_outcomes(done, runnable, diagonal)
    return done


def record_outcomes(done, runnable, diagonal: float) -> None:
    """Add the protocol's outcomes and the refit's errors of an Execution to its trials' records (in place)."""
    for b, (setup, record) in enumerate(runnable):
        result = outcome(float(done.final_values[b]), setup)
        first, last = done.joints[0], done.joints[-1]
        record.update(success=result.success, moved=result.moved, normalised_distance=result.normalised_distance,
                      final=float(done.final_values[b]),
                      contact_value=float(done.contact_value[b]),
                      value_per_segment=[round(float(v), 4) for v in done.segment_values[b]],
                      opening_after_contact=float(done.opening_after_contact[b]),
                      opening_at_end=float(done.opening_at_end[b]), touch_step=int(done.touch_step[b]),
                      axis_err_before=axis_error_deg(first.axis[b], record["true_axis"]),
                      axis_err_after=axis_error_deg(last.axis[b], record["true_axis"]),
                      origin_err_before=origin_error(first.axis[b], first.origin[b], record["true_axis"],
                                                     record["true_origin"]) * 2.0 / diagonal * 100.0,
                      origin_err_after=origin_error(last.axis[b], last.origin[b], record["true_axis"],
                                                    record["true_origin"]) * 2.0 / diagonal * 100.0,
                      revolute=int(setup.task.joint_type) == JointType.REVOLUTE,
                      axis_err_per_refit=[round(axis_error_deg(j.axis[b], record["true_axis"]), 3)
                                          for j in done.joints],
                      origin_err_per_refit=[round(origin_error(j.axis[b], j.origin[b], record["true_axis"],
                                                               record["true_origin"]) * 200.0 / diagonal, 3)
                                            for j in done.joints])


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return value


def summarise(trials: list[dict], tasks) -> dict:
    """Per task and per category: success / moved rates (percent), mean normalised distance, trial count; the
    refit's axis and origin errors before and after (trials that ran). Tasks without trials are left out."""
    def rates(rows):
        return {"success_rate": 100.0 * float(np.mean([r["success"] for r in rows])),
                "moved_rate": 100.0 * float(np.mean([r["moved"] for r in rows])),
                "normalised_distance": float(np.mean([min(r["normalised_distance"], 10.0) for r in rows])),
                "n_trials": len(rows)}

    per_task = {t.name: rates([r for r in trials if r["task"] == t.name]) for t in tasks
                if any(r["task"] == t.name for r in trials)}
    per_category = {}
    for category in sorted({r["category"] for r in trials}):
        rows = [r for r in trials if r["category"] == category]
        per_category[category] = {t: rates([r for r in rows if r["task"] == t]) for t in per_task
                                  if any(r["task"] == t for r in rows)}
    ran = [r for r in trials if "axis_err_before" in r]
    revolute = [r for r in ran if r.get("revolute")]
    refit = {"axis_err_deg_before": float(np.mean([r["axis_err_before"] for r in ran])) if ran else None,
             "axis_err_deg_after": float(np.mean([r["axis_err_after"] for r in ran])) if ran else None,
             "origin_err_norm_before": float(np.mean([r["origin_err_before"] for r in revolute])) if revolute else None,
             "origin_err_norm_after": float(np.mean([r["origin_err_after"] for r in revolute])) if revolute else None,
             "n_trials": len(ran)}
    failures = {}
    for r in trials:
        if r.get("failure"):
            reason = r["failure"].split(" (")[0]
            failures[reason] = failures.get(reason, 0) + 1
    return {"per_task": per_task, "per_category": per_category, "refit": refit, "failures": failures}


def trials_per_minute(num_trials: int, seconds: float) -> float:
    return 60.0 * num_trials / max(seconds, 1e-9)


