"""The manipulation benchmark over many objects: trials, the protocol's rates, the refit's errors, throughput.

`run_manipulation_benchmark` runs `eval.manipulation.run_object` on every object (one batch of trials each) and
`write_manipulation_report` writes FILE.json (`{"per_task", "per_category", "refit", "variant", "commit", "device",
"seed", ...}`, rates in percent; tasks with no eligible part are absent, never 0 or 100) and FILE.md.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import tempfile
import time
from pathlib import Path

from gamma_jax.eval.manipulation import ManipBenchConfig, run_objects, summarise
from gamma_jax.infer.cluster import InferConfig


def run_manipulation_benchmark(objects, predictor, scorer, render_config, tasks, variant: str,
                               config: ManipBenchConfig, *, seed: int, engine_name: str = "native", gripper=None,
                               cache_dir=None, progress: bool = True, deadline_s: float | None = None,
                               infer_config=None, object_batch: int = 1) -> dict:
    """`objects`: (name, category, ArticulatedObject) triples; `scorer`: (ScorerConfig, params) or None;
    `infer_config`: the clustering (None: the default `InferConfig`; clusterer "jax" clusters each object's batch
    of trials in one device call); `object_batch`: objects whose executions are stepped together, each segment's
    refits of all their trials in one batch (`eval.manipulation.run_objects`; 1: one object at a time).

    `deadline_s`: start no new object (group) after this many seconds (a time-boxed run); the record then says how
    many of the objects ran (`objects`, `objects_requested`)."""
    from tqdm import tqdm

    from gamma_jax.objects.mjcf import convert
    from gamma_jax.provenance import device_description, git_commit
    from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
    from gamma_jax.sim.rollout import make_rollout

    gripper = gripper or GripperConfig.cpu()
    if object_batch < 1:
        raise ValueError(f"object_batch must be >= 1, got {object_batch}")
    trials, absent, steps, timing = [], {}, 0, []
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        bar = tqdm(total=len(objects), desc=f"manipulation ({variant})", unit="obj", disable=not progress,
                   dynamic_ncols=True)
        ran = 0
        for first in range(0, len(objects), object_batch):
            if deadline_s is not None and time.perf_counter() - started > deadline_s:
                break
            group_start = time.perf_counter()
            group, engines = [], []
            try:
                for index in range(first, min(first + object_batch, len(objects))):
                    name, category, obj = objects[index]
                    result = convert(obj, Path(work) / f"{index:04d}", cache_dir=cache_dir)
                    gscene = build_gripper_scene(result.xml_path, gripper)
                    options = {"chunk": config.mjx_chunk} if engine_name == "mjx" else {}
                    engines.append(make_rollout(gscene, engine_name, **options))
                    group.append((name, (gscene, engines[-1], seed + index, 2 * gscene.scene.radius, category)))
                outs = run_objects([item for _, item in group], predictor, scorer, render_config, tasks, variant,
                                   config, infer_config)
            finally:
                for engine in engines:
                    getattr(engine, "close", lambda: None)()
            ran += len(group)
            for (name, _), out in zip(group, outs):
                for row in out["trials"]:
                    row["object"] = name
                trials += out["trials"]
                absent[name] = out["absent"]
                steps += out["steps"]
            timing.append({"object": ",".join(name for name, _ in group), "objects": len(group),
                           "trials": sum(len(out["trials"]) for out in outs), "steps": sum(o["steps"] for o in outs),
                           "seconds": time.perf_counter() - group_start,
                           "prepare_s": sum(out["prepare_s"] for out in outs), "execute_s": outs[0]["execute_s"]})
            bar.update(len(group))
            done = [r for r in trials if "final" in r]
            bar.set_postfix(trials=len(trials), success=f"{sum(r['success'] for r in trials) / max(len(trials), 1):.2f}",
                            ran=len(done))
        bar.close()
    seconds = time.perf_counter() - started
    summary = summarise(trials, tasks)
    return {**summary, "variant": variant, "tasks": [t.name for t in tasks], "objects": ran,
            "objects_requested": len(objects), "deadline_s": deadline_s,
            "trials": trials, "absent": absent, "n_trials": len(trials), "physics_steps": steps, "seconds": seconds,
            "trials_per_minute": 60.0 * len(trials) / max(seconds, 1e-9), **steady_state(timing),
            "per_object_timing": timing, "object_batch": object_batch, "engine": engine_name, "seed": seed,
            "infer": dataclasses.asdict(infer_config or InferConfig()),
            "trials_per_task_and_object": config.trials, "commit": git_commit(), "device": device_description(),
            "date": datetime.date.today().isoformat()}


def steady_state(timing: list[dict]) -> dict:
    """Throughput without the first object or group (which pays every compile): trials/min, physics steps a trial,
    and the share of time in perception + grasp choice vs execution; None with fewer than two of them."""
    rest = [t for t in timing[1:] if t["trials"]]
    if not rest:
        return {"steady_trials_per_minute": None, "steady_prepare_fraction": None, "steps_per_trial": None}
    seconds = sum(t["seconds"] for t in rest)
    trials = sum(t["trials"] for t in rest)
    return {"steady_trials_per_minute": 60.0 * trials / max(seconds, 1e-9),
            "steady_prepare_fraction": sum(t["prepare_s"] for t in rest) / max(seconds, 1e-9),
            "steps_per_trial": sum(t["steps"] for t in rest) / trials}


def write_manipulation_report(results: dict, out_json: str | Path, command: str = "") -> Path:
    out_json = Path(out_json)
    out_json.parent.mkdir(parents=True, exist_ok=True)
    results = {**results, "command": command}
    out_json.write_text(json.dumps(results, indent=1) + "\n")
    refit = results["refit"]

    def num(value, fmt="{:.2f}"):
        return "-" if value is None else fmt.format(value)

    lines = [f"# Manipulation benchmark, variant `{results['variant']}` ({results['device']}, {results['date']})", "",
             f"Command: `{command}`  ",
             f"Commit `{results['commit']}`, seed {results['seed']}, engine {results['engine']}: "
             f"{results['n_trials']} trials on {results['objects']} objects"
             + (f" (of {results['objects_requested']} requested: stopped at the {results['deadline_s']:.0f} s deadline)"
                if results.get("objects_requested", results["objects"]) > results["objects"] else "") + " "
             f"({results['trials_per_task_and_object']} a task and object), {results['physics_steps']} physics steps, "
             f"{results['trials_per_minute']:.1f} whole-pipeline trials/min"
             + (f" ({results['steady_trials_per_minute']:.1f} after the first object, which compiles; "
                f"{100 * results['steady_prepare_fraction']:.0f} % of it perception and grasp choice, "
                f"{results['steps_per_trial']:.0f} physics steps a trial)"
                if results.get("steady_trials_per_minute") is not None else "") + ".", "",
             "| task | success % (q_T within 0.15 Delta of the goal) | moved % (Where2Act) | normalised distance | trials |",
             "|---|---|---|---|---|"]
    for task, m in results["per_task"].items():
        lines.append(f"| {task} | {m['success_rate']:.1f} | {m['moved_rate']:.1f} | {m['normalised_distance']:.2f} | "
                     f"{m['n_trials']} |")
    lines += ["", "| category | " + " | ".join(results["per_task"]) + " |", "|---" * (1 + len(results["per_task"])) + "|"]
    for category, tasks in results["per_category"].items():
        lines.append(f"| {category} | " + " | ".join(
            f"{tasks[t]['success_rate']:.0f} ({tasks[t]['n_trials']})" if t in tasks else "absent"
            for t in results["per_task"]) + " |")
    lines += ["", f"Refit ({refit['n_trials']} executed trials): axis error {num(refit['axis_err_deg_before'])} -> "
              f"{num(refit['axis_err_deg_after'])} deg, origin error (revolute, diag-2 x 100) "
              f"{num(refit['origin_err_norm_before'])} -> {num(refit['origin_err_norm_after'])}.",
              "", "Failures before execution: " + (", ".join(f"{k}: {v}" for k, v in results["failures"].items())
                                                   or "none") + "."]
    out_json.with_suffix(".md").write_text("\n".join(lines) + "\n")
    return out_json
