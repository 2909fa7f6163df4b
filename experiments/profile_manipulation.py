"""Where a manipulation trial's time goes: the stages of `eval manipulation` on one test object, timed.

    python experiments/profile_manipulation.py --out experiments/results/profile_manipulation_cpu

Draws the protocol's trials on the first object of `--split` (4 tasks x `--trials`), prepares them as one batch
(`eval.manipulation.prepare_trials`: render, network + clustering, proposals, scores, each stage timed through its
`stage_fn`) and executes them (`execute_prepared`, the full variant, the refits timed apart), `--repeats` times:
the first pass pays the compiles, the last is the steady state. With `--refit-chunks 0 8` the execution also runs
with each `RefitConfig.batch_chunk` and reports whether the outcomes match the default's. Writes profile.json and
profile.md (commit, device, date, command).
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import datetime
import json
import sys
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from gamma_jax import configs
from gamma_jax.cli.grasp import load_scorer_for
from gamma_jax.data.splits import split_objects
from gamma_jax.eval import manipulation
from gamma_jax.infer.predict import load_predictor
from gamma_jax.manip import batching as refit_module  # where the execution's refit_batch is called
from gamma_jax.manip.tasks import parse_tasks, sample_trial
from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.procedural import generate
from gamma_jax.provenance import device_description, git_commit
from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
from gamma_jax.sim.rollout import make_rollout


class StageClock:
    """Seconds per stage name, fed by `prepare_trials`' stage_fn (each call ends the stage before it)."""

    def __init__(self):
        self.seconds, self.current, self.since = collections.defaultdict(float), None, time.perf_counter()

    def __call__(self, name):
        now = time.perf_counter()
        if self.current is not None:
            self.seconds[self.current] += now - self.since
        self.current, self.since = name, now


def timed_refits(seconds: dict):
    """`refit_batch` wrapped so that its calls' wall time (results ready) adds to seconds["refit"]."""
    original = refit_module.refit_batch

    def refit_batch(*args, **kwargs):
        start = time.perf_counter()
        result = jax.block_until_ready(original(*args, **kwargs))
        seconds["refit"] += time.perf_counter() - start
        seconds["refit_calls"] += 1
        return result

    return original, refit_batch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--split", default="unseen-instances", choices=("unseen-instances", "unseen-categories"))
    parser.add_argument("--trials", type=int, default=5, help="trials a task")
    parser.add_argument("--repeats", type=int, default=2, help="passes; the first compiles")
    parser.add_argument("--refit-chunks", type=int, nargs="+", default=[0], help="RefitConfig.batch_chunk values")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--manip", default="cpu", help="the benchmark preset (cpu and gpu share the refit since "
                        "session 18; the session-17 records compared 400 / 10 against 200 / 20)")
    args = parser.parse_args()
    if args.trials < 1 or args.repeats < 1 or min(args.refit_chunks) < 0:
        parser.error("--trials and --repeats must be >= 1 and --refit-chunks >= 0")

    predictor = load_predictor(None)
    scorer = load_scorer_for(predictor, None)
    render = dataclasses.replace(configs.get("render", "cpu"), num_points=predictor.net_config.num_points)
    base = configs.get("manip", args.manip)
    spec = split_objects(configs.get("data", "gpu"), args.split)[0]
    with tempfile.TemporaryDirectory() as work:
        converted = convert(generate(spec.category, spec.seed, spec.variety), Path(work) / spec.name)
        gscene = build_gripper_scene(converted.xml_path, GripperConfig.cpu())
    scene, model = gscene.scene, gscene.model
    adr = model.jnt_qposadr[scene.part_joints]
    rng = np.random.default_rng(args.seed)
    drawn = []
    for t, task in enumerate(parse_tasks("push-door,pull-door,push-drawer,pull-drawer")):
        for trial in range(args.trials):
            setup = sample_trial(rng, task, scene.part_type, adr, scene.state_low, scene.state_high, model.qpos0,
                                 2 * scene.radius)
            if setup is None:
                break
            drawn.append((task, setup, jax.random.fold_in(jax.random.key(args.seed), 100 * t + trial),
                          manipulation.choice_stream(args.seed, t, trial)))
    engine = make_rollout(gscene, "native")
    passes, outcomes = [], {}
    for repeat in range(args.repeats):
        clock = StageClock()
        prepared = manipulation.prepare_trials(drawn, gscene, predictor, scorer, render, "full", base,
                                               stage_fn=clock)
        clock(None)
        runnable = [(setup, p.record) for (_, setup, _, _), p in zip(drawn, prepared) if not p.record["failure"]]
        row = {"pass": repeat, "trials": len(drawn), "executed": len(runnable),
               "prepare_s": dict(clock.seconds), "execute": {}}
        for chunk in args.refit_chunks:
            config = dataclasses.replace(base, execute=dataclasses.replace(
                base.execute, refit=dataclasses.replace(base.execute.refit, batch_chunk=chunk)))
            seconds = collections.defaultdict(float)
            original, wrapped = timed_refits(seconds)
            refit_module.refit_batch = wrapped
            try:
                records = [(setup, dict(record)) for setup, record in runnable]
                start = time.perf_counter()
                done = manipulation.execute_prepared(gscene, engine, records, "full", config, 2 * scene.radius)
                total = time.perf_counter() - start
            finally:
                refit_module.refit_batch = original
            row["execute"][str(chunk)] = {"seconds": total, "refit_s": seconds["refit"],
                                          "refit_calls": int(seconds["refit_calls"]),
                                          "physics_steps_a_trial": done.physics_steps}
            outcomes[chunk] = (np.asarray(done.final_values), [r["success"] for _, r in records])
        passes.append(row)
        print(json.dumps(row), flush=True)
    first = args.refit_chunks[0]
    agreement = {str(c): {"max_final_value_difference": float(np.abs(outcomes[c][0] - outcomes[first][0]).max()),
                          "same_success": outcomes[c][1] == outcomes[first][1]} for c in args.refit_chunks[1:]}
    report = {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
              "object": spec.name, "seed": args.seed, "manip": args.manip, "passes": passes,
              "chunk_agreement": agreement,
              "command": "python " + " ".join(["experiments/profile_manipulation.py", *sys.argv[1:]])}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "profile.json").write_text(json.dumps(report, indent=1) + "\n")
    steady = passes[-1]
    n, m = steady["trials"], max(steady["executed"], 1)
    lines = [f"# Where a manipulation trial's time goes ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ", f"Commit `{report['commit']}`; object {spec.name}, {n} trials "
             f"({steady['executed']} executed), full variant, manip preset `{args.manip}`, "
             f"pass {steady['pass'] + 1} of {args.repeats} "
             "(the first compiles).", "", "| stage | seconds | a trial |", "|---|---|---|"]
    lines += [f"| prepare: {name} | {value:.2f} | {value / n:.3f} |" for name, value in steady["prepare_s"].items()]
    for chunk, timing in steady["execute"].items():
        lines.append(f"| execute (batch_chunk {chunk}) | {timing['seconds']:.2f} | {timing['seconds'] / m:.3f} |")
        lines.append(f"| of which {timing['refit_calls']} refits | {timing['refit_s']:.2f} | "
                     f"{timing['refit_s'] / m:.3f} |")
    lines += ["", "First pass (compiles): prepare " + ", ".join(f"{k} {v:.1f} s" for k, v in
                                                                passes[0]["prepare_s"].items())
              + "; execute " + ", ".join(f"chunk {c} {t['seconds']:.1f} s" for c, t in passes[0]["execute"].items())
              + "."]
    if agreement:
        lines.append("Outcomes against batch_chunk " + str(first) + ": " + "; ".join(
            f"chunk {c}: final values within {a['max_final_value_difference']:.4f}, "
            f"{'the same' if a['same_success'] else 'different'} successes" for c, a in agreement.items()) + ".")
    (out / "profile.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
