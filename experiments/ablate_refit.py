"""The adaptive loop's refit settings compared on the *same* prepared trials (same clouds, estimates and grasps).

    python experiments/ablate_refit.py --split validation --objects 0 1 2 --trials 5 --out out/ablate_refit

Run it on the validation split: settings are chosen on training objects, never on the test splits. For each object
(its benchmark seed: `--seed` + its index in the split, as `eval manipulation` draws it) every trial
of the four tasks is prepared once (render -> estimate -> proposals -> scorer, `eval.manipulation`), then executed
under each variant below with the same engine; per trial: success (the protocol), the axis error (deg) before the
first segment and after every refit, and the joint type after each refit. Variants:
- `open-loop`: no refit (the `no-adaptation` variant);
- `refit`: the shipped ExecuteConfig (RefitConfig: type re-decided from the data);
- `refit-keep-type`: the same with `redecide_type=False`;
- `refit-pull-only`: refits on pulls (the hand holds the part) but not on pushes (a sliding contact point is not a
  point of the part: its path need not follow the joint).
Writes JSON (config, commit, device, per-trial rows) and a markdown table; for ratios only on a loaded CPU.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import tempfile
import time
from pathlib import Path

import jax
import numpy as np

from gamma_jax.eval.manipulation import (ManipBenchConfig, axis_error_deg, execute_prepared, prepare_trial)
from gamma_jax.manip.tasks import outcome, parse_tasks, sample_trial

VARIANTS = ("open-loop", "refit", "refit-keep-type", "refit-pull-only")


def prepare_object(gscene, predictor, scorer, render, tasks, config, seed, diagonal):
    """(setup, record) pairs of every runnable trial, drawn exactly as `eval.manipulation.run_object` draws them."""
    rng = np.random.default_rng(seed)
    scene, model = gscene.scene, gscene.model
    adr = model.jnt_qposadr[scene.part_joints]
    prepared = []
    for t, task in enumerate(tasks):
        for trial in range(config.trials):
            setup = sample_trial(rng, task, scene.part_type, adr, scene.state_low, scene.state_high, model.qpos0,
                                 diagonal)
            if setup is None:
                break
            key = jax.random.fold_in(jax.random.key(seed % 2**31), 100 * t + trial)
            record = prepare_trial(task, setup, gscene, predictor, scorer, render, key, "full", config, rng)
            if not record["failure"]:
                prepared.append((setup, record))
    return prepared


def run_variant(name, gscene, engine, prepared, config, diagonal):
    """Rows of one variant: executes copies of the prepared records (pushes and pulls as separate batches for
    `refit-pull-only`)."""
    refit = config.execute.refit
    if name == "refit-keep-type":
        config = dataclasses.replace(config, execute=dataclasses.replace(
            config.execute, refit=dataclasses.replace(refit, redecide_type=False)))
    groups = [[(s, dict(r)) for s, r in prepared]]
    if name == "refit-pull-only":
        groups = [[(s, dict(r)) for s, r in prepared if r["push"]], [(s, dict(r)) for s, r in prepared if not r["push"]]]
    rows = []
    for g, group in enumerate(groups):
        if not group:
            continue
        adaptive = name in ("refit", "refit-keep-type") or (name == "refit-pull-only" and g == 1)
        done = execute_prepared(gscene, engine, group, "full" if adaptive else "no-adaptation", config, diagonal)
        for b, (setup, record) in enumerate(group):
            rows.append({"task": record["task"], "success": bool(outcome(float(done.final_values[b]), setup).success),
                         "axis_err_per_refit": [round(axis_error_deg(j.axis[b], record["true_axis"]), 2)
                                                for j in done.joints],
                         "type_per_refit": [int(j.joint_type[b]) for j in done.joints],
                         "final_minus_goal": float(done.final_values[b] - setup.goal)})
    return rows


def main() -> None:
    from gamma_jax import configs
    from gamma_jax.cli.grasp import load_scorer_for
    from gamma_jax.data.splits import split_objects
    from gamma_jax.infer.predict import load_predictor
    from gamma_jax.objects.mjcf import convert
    from gamma_jax.objects.procedural import generate
    from gamma_jax.provenance import device_description, git_commit
    from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
    from gamma_jax.sim.rollout import make_rollout

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--split", default="validation", choices=("train", "validation"),
                        help="settings are chosen on training objects only, never on the test splits")
    parser.add_argument("--objects", type=int, nargs="+", default=[0], help="indices into the split")
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=VARIANTS)
    parser.add_argument("--tasks", default="push-door,pull-door,push-drawer,pull-drawer")
    parser.add_argument("--back-push-fraction", type=float, default=None,
                        help="override ProposalConfig.back_push_fraction of the benchmark's proposals")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    predictor = load_predictor(None)
    scorer = load_scorer_for(predictor, None)
    render = dataclasses.replace(configs.get("render", "cpu"), num_points=predictor.net_config.num_points)
    config = dataclasses.replace(configs.get("manip", "cpu"), trials=args.trials)
    if args.back_push_fraction is not None:
        config = dataclasses.replace(config, proposal=dataclasses.replace(
            config.proposal, back_push_fraction=args.back_push_fraction))
    tasks = parse_tasks(args.tasks)
    specs = split_objects(configs.get("data", "gpu"), args.split)
    results = {v: [] for v in args.variants}
    started = time.perf_counter()
    with tempfile.TemporaryDirectory() as work:
        for index in args.objects:
            spec = specs[index]
            gscene = build_gripper_scene(convert(generate(spec.category, spec.seed), Path(work) / spec.name).xml_path,
                                         GripperConfig.cpu())
            diagonal = 2 * gscene.scene.radius
            prepared = prepare_object(gscene, predictor, scorer, render, tasks, config, args.seed + index, diagonal)
            with make_rollout(gscene, "native") as engine:
                for variant in args.variants:
                    rows = run_variant(variant, gscene, engine, prepared, config, diagonal)
                    results[variant] += [{**r, "object": spec.name} for r in rows]
                    print(variant, spec.name, f"{np.mean([r['success'] for r in rows]):.2f}", flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record = {"command": "python experiments/ablate_refit.py " + " ".join(
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}" for k, v in vars(args).items()),
        "commit": git_commit(), "device": device_description(), "date": datetime.date.today().isoformat(),
        "seconds": time.perf_counter() - started, "config": configs.to_dict(config), "results": results}
    (out / "ablate_refit.json").write_text(json.dumps(record, indent=1) + "\n")
    lines = [f"# Refit ablation on the same prepared trials ({record['device']}, {record['date']})", "",
             f"Command: `{record['command']}`; commit `{record['commit']}`.", "",
             "| variant | task | success % | median axis err before -> after (deg) | max after | type changed | trials |",
             "|---|---|---|---|---|---|---|"]
    for variant, rows in results.items():
        for task in [t.name for t in tasks]:
            mine = [r for r in rows if r["task"] == task]
            if not mine:
                continue
            before = np.median([r["axis_err_per_refit"][0] for r in mine])
            after = np.median([r["axis_err_per_refit"][-1] for r in mine])
            changed = sum(len(set(r["type_per_refit"])) > 1 for r in mine)
            lines.append(f"| {variant} | {task} | {100 * np.mean([r['success'] for r in mine]):.0f} | {before:.2f} -> "
                         f"{after:.2f} | {max(r['axis_err_per_refit'][-1] for r in mine):.1f} | {changed} | "
                         f"{len(mine)} |")
    (out / "ablate_refit.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
