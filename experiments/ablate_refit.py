"""The adaptive loop's refit settings compared on the *same* prepared trials (same clouds, estimates and grasps).

    python experiments/ablate_refit.py --split validation --objects 0 1 2 --trials 5 --out out/ablate_refit

Run it on the validation split: settings are chosen on training objects, never on the test splits. For each object
(its benchmark seed: `--seed` + its index in the split, as `eval manipulation` draws it) every trial
of the four tasks is prepared once (render -> estimate -> proposals -> scorer, `eval.manipulation`), then executed
under each variant below with the same engine; per trial: success (the protocol), the axis error (deg) before the
first segment and after every refit, the origin error likewise (the axis lines' distance in cm and % of the
half-diagonal, as `eval manipulation`, and the distance at the grasp point's height, `offset_at`), and psi itself.
Variants (the refit settings named explicitly, so a name means the same settings whatever the shipped defaults are;
`refit` alone is the shipped ExecuteConfig, since session 18 200 Adam steps with a Hungarian solve every 20;
`refit-full` is the 400 / 10 of the records made before):
- `open-loop`: no refit (the `no-adaptation` variant);
- `refit`: the shipped ExecuteConfig;
- `refit-paper`: the paper's loss only (no MAP prior, no held-out acceptance: the refit before issue 13's fix);
- `refit-keep-type`: the shipped settings with `redecide_type=False`;
- `refit-pull-only`: refits on pulls (the hand holds the part) but not on pushes (a sliding contact point is not a
  point of the part: its path need not follow the joint);
- `refit-map`: the paper's loss + the bounded MAP prior toward the network's estimate (axis 2 mm / 0.05 rad,
  type change 5 mm; `refit.prior_penalty`);
- `refit-accept`: the paper's loss, a refit kept only when its fit on the earlier 70 % of the points predicts the
  latest 30 % better than the estimate it would replace (`holdout_fraction=0.3`);
- `refit-map-accept`: both;
- `refit-map-push3`: `refit-map`, pushes refit only from the third segment on (`push_refit_after=3`);
- `refit-map-origin`: `refit-map` + the origin term (1 mm / 5 cm); `-accept`: + the held-out acceptance;
  `-type10`: a type change costs 10 mm instead of 5; `-free`: the given type also fitted from the data alone
  (`prior_free_start`); `-decay8`: the prior's weight falling as 1/n past 8 points (`prior_reference_points`).
  `refit-map-origin-type10-free-decay8` is the shipped setting (2026-12-16).
- `refit-slow`, `refit-depth0`, `refit-slow-depth0`: the shipped refit with the hand at half speed (0.06 units/s),
  push fingertips aimed at the contact point (`push_depth` 0), or both: execution settings against push overshoot.
  `push_depth` 0 is the default since session 11; `refit-depth1cm` is the old default (1 cm past the contact).
- push execution, each name fixing both settings: `refit-push-before-s11` (the grasps' 0.25 s approach, no
  standoff), `refit-push-approach1.25` / `-2.5` (the push's approach from 15 cm back over 1.25 / 2.5 s,
  `ExecuteConfig.push_approach_s`; no standoff), `refit-back-standoff2cm` (0.25 s; back pushes' fingertips 2 cm short
  of the seen point, `back_push_standoff`: the hidden face they meet is a panel's thickness nearer),
  `refit-push-approach1.25-back-standoff2cm` (both: the defaults of session 11),
  `refit-back-standoff3cm` / `-4cm` (1.25 s, 3 / 4 cm); `refit-grasp-approach1.25`: a grasp's approach over 1.25 s.
  These fix the push's aim (`push_depth` 0) and leave it unguarded (`push_touch_force` None). Guarded approaches
  (the hand stops where its touch sensors read 0.5 N): `refit-guard0.5` (1.25 s, 2 cm standoff), `-no-standoff`,
  `-no-standoff-depth1cm` (aimed 1 cm past the seen point, the guard stopping it), `refit-guard0.5-approach0.5-
  no-standoff` (a faster, 0.5 s approach). `refit-guard0.5-no-standoff` is the default since session 12 (`refit`).
Writes JSON (config, commit, device, per-trial rows; rewritten after every object) and a markdown table; for ratios
only on a loaded CPU. `--cache DIR` keeps each object's prepared trials (JSON) for a rerun with other variants.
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

from gamma_jax.eval.manipulation import (axis_error_deg, choice_stream, execute_prepared, origin_error,
                                        prepare_trial)
from gamma_jax.manip.tasks import TASKS, TrialSetup, outcome, parse_tasks, sample_trial

PAPER = dict(prior_axis_weight=0.0, prior_origin_weight=0.0, prior_type_cost=0.0, holdout_fraction=0.0)
# the prior as first tried: a constant weight, the fit from the prior's start only
MAP = dict(PAPER, prior_axis_weight=0.002, prior_axis_scale=0.05, prior_type_cost=0.005, prior_free_start=False,
           prior_reference_points=0)
ACCEPT = dict(PAPER, holdout_fraction=0.3)
MAP_ORIGIN = dict(MAP, prior_origin_weight=0.001, prior_origin_scale=0.05)


def _push(approach_s, standoff, touch_force=None, depth=0.0):
    """ExecuteConfig overrides naming a push's whole execution: approach time, back-push standoff, guard, aim."""
    return dict(push_approach_s=approach_s, back_push_standoff=standoff, push_touch_force=touch_force,
                push_depth=depth)


# name: (RefitConfig overrides, ExecuteConfig overrides); open-loop and refit-pull-only are handled in run_variant
VARIANTS = {"open-loop": ({}, {}), "refit": ({}, {}), "refit-paper": (PAPER, {}),
            "refit-keep-type": (dict(redecide_type=False), {}), "refit-pull-only": ({}, {}),
            "refit-map": (MAP, {}), "refit-accept": (ACCEPT, {}),
            "refit-map-accept": (dict(MAP, holdout_fraction=0.3), {}),
            "refit-map-push3": (MAP, dict(push_refit_after=3)),
            "refit-map-origin": (MAP_ORIGIN, {}),
            "refit-map-origin-accept": (dict(MAP_ORIGIN, holdout_fraction=0.3), {}),
            "refit-map-origin-type10": (dict(MAP_ORIGIN, prior_type_cost=0.01), {}),
            # + the fit from the data alone (prior_free_start); + the weight falling as 1/n past 8 points (shipped)
            "refit-map-origin-type10-free": (dict(MAP_ORIGIN, prior_type_cost=0.01, prior_free_start=True), {}),
            "refit-map-origin-type10-free-decay8": (dict(MAP_ORIGIN, prior_type_cost=0.01, prior_free_start=True,
                                                         prior_reference_points=8), {}),
            # execution, not the refit: pushes overshoot their goal (Table II, session 10); half the hand's speed,
            # fingertips aimed at the contact point rather than 1 cm past it, and both
            "refit-slow": ({}, dict(speed=0.06)), "refit-depth0": ({}, dict(push_depth=0.0)),
            "refit-slow-depth0": ({}, dict(speed=0.06, push_depth=0.0)),
            # the default before session 11 (1 cm past the contact): reproduces the session-10 `refit` records
            "refit-depth1cm": ({}, dict(push_depth=0.01)),
            # the push execution named in full, so a name keeps its meaning whatever the defaults: the approach time
            # from 15 cm back (None: the grasps' 0.25 s) and the back-push standoff
            "refit-push-approach1.25": ({}, _push(1.25, 0.0)),
            "refit-push-approach2.5": ({}, _push(2.5, 0.0)),
            "refit-grasp-approach1.25": ({}, dict(grasp_approach_s=1.25)),
            "refit-back-standoff2cm": ({}, _push(None, 0.02)),
            "refit-push-approach1.25-back-standoff2cm": ({}, _push(1.25, 0.02)),
            "refit-push-before-s11": ({}, _push(None, 0.0)),
            "refit-back-standoff3cm": ({}, _push(1.25, 0.03)),
            "refit-back-standoff4cm": ({}, _push(1.25, 0.04)),
            # a guarded approach (session 12): the push's hand stops where its touch sensors first read 0.5 N
            "refit-guard0.5": ({}, _push(1.25, 0.02, 0.5)),
            "refit-guard0.5-no-standoff": ({}, _push(1.25, 0.0, 0.5)),
            "refit-guard0.5-no-standoff-depth1cm": ({}, _push(1.25, 0.0, 0.5, depth=0.01)),
            "refit-guard0.5-approach0.5-no-standoff": ({}, _push(0.5, 0.0, 0.5)),
            # the refit's cost (session 17): fewer Hungarian solves a fit, its sequential depth on an accelerator
            # The session-17 record ran these when the shipped refit was 400 steps / a solve every 10; since session
            # 18 the shipped refit is `refit-steps200-assign20` and `refit-full` names the old one.
            "refit-assign20": (dict(steps=400, assign_every=20), {}),
            "refit-steps200": (dict(steps=200, assign_every=10), {}),
            "refit-steps200-assign20": (dict(steps=200, assign_every=20), {}),
            "refit-full": (dict(steps=400, assign_every=10), {})}


def variant_config(name, config):
    """The benchmark config with variant `name`'s refit and execution settings."""
    refit_overrides, execute_overrides = VARIANTS[name]
    execute = config.execute
    execute = dataclasses.replace(execute, refit=dataclasses.replace(execute.refit, **refit_overrides),
                                  **execute_overrides)
    return dataclasses.replace(config, execute=execute)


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
            record = prepare_trial(task, setup, gscene, predictor, scorer, render, key, "full", config,
                                   choice_stream(seed, t, trial))
            if not record["failure"]:
                prepared.append((setup, record))
    return prepared


def _encode(value):
    """JSON form of a prepared trial's values (arrays tagged with their dtype, so they come back as they were)."""
    if isinstance(value, np.ndarray):
        return {"__array__": value.tolist(), "dtype": str(value.dtype)}
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, dict):
        return {k: _encode(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_encode(v) for v in value]
    return value


def _decode(value):
    if isinstance(value, dict):
        if "__array__" in value:
            return np.asarray(value["__array__"], dtype=value["dtype"])
        return {k: _decode(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_decode(v) for v in value]
    return value


def save_prepared(path: Path, prepared) -> None:
    rows = [{"setup": {**_encode(dataclasses.asdict(setup)), "task": setup.task.name}, "record": _encode(record)}
            for setup, record in prepared]
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rows))


def load_prepared(path: Path):
    """The (setup, record) pairs `save_prepared` wrote; a file that is not such a cache is named in the error."""
    try:
        rows = json.loads(path.read_text())
        return [(TrialSetup(**{**_decode(row["setup"]), "task": TASKS[row["setup"]["task"]]}), _decode(row["record"]))
                for row in rows]
    except (ValueError, KeyError, TypeError) as error:
        raise SystemExit(f"{path}: not a prepared-trials cache of ablate_refit.py ({error!r}); delete it to prepare "
                         f"the trials again") from error


def offset_at(axis, origin, point, true_axis, true_origin) -> float:
    """How far psi's axis line passes from the true one at `point`'s foot on it (the centre of the grasp point's
    planned circle): the line distance of two skew lines is their closest approach anywhere, which a tilted axis
    can make small far from the grasp point."""
    u = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    foot = np.asarray(origin, np.float64) + np.dot(point - origin, u) * u
    rel = foot - np.asarray(true_origin, np.float64)
    true_u = np.asarray(true_axis, np.float64) / np.linalg.norm(true_axis)
    return float(np.linalg.norm(rel - np.dot(rel, true_u) * true_u))


def run_variant(name, gscene, engine, prepared, config, diagonal):
    """Rows of one variant: executes copies of the prepared records (pushes and pulls as separate batches for
    `refit-pull-only`)."""
    config = variant_config(name, config)
    groups = [[(s, dict(r)) for s, r in prepared]]
    if name == "refit-pull-only":
        groups = [[(s, dict(r)) for s, r in prepared if r["push"]],
                  [(s, dict(r)) for s, r in prepared if not r["push"]]]
    rows = []
    for g, group in enumerate(groups):
        if not group:
            continue
        adaptive = name != "open-loop" and (name != "refit-pull-only" or g == 1)
        done = execute_prepared(gscene, engine, group, "full" if adaptive else "no-adaptation", config, diagonal)
        for b, (setup, record) in enumerate(group):
            origin_cm = [100 * origin_error(j.axis[b], j.origin[b], record["true_axis"], record["true_origin"])
                         for j in done.joints]
            start = np.asarray(done.start_points[b], np.float64)
            at_grasp_cm = [100 * offset_at(j.axis[b], j.origin[b], start, record["true_axis"], record["true_origin"])
                           for j in done.joints]
            rows.append({"task": record["task"], "push": bool(record["push"]),
                         "success": bool(outcome(float(done.final_values[b]), setup).success),
                         "axis_err_per_refit": [round(axis_error_deg(j.axis[b], record["true_axis"]), 2)
                                                for j in done.joints],
                         "origin_cm_per_refit": [round(e, 2) for e in origin_cm],
                         "origin_pct_per_refit": [round(e * 2.0 / diagonal, 2) for e in origin_cm],
                         "origin_at_grasp_cm_per_refit": [round(e, 2) for e in at_grasp_cm],
                         "joints": [{"type": int(j.joint_type[b]), "axis": np.round(np.asarray(j.axis[b]), 5).tolist(),
                                     "origin": np.round(np.asarray(j.origin[b]), 5).tolist()} for j in done.joints],
                         "start": np.round(start, 5).tolist(),
                         "type_per_refit": [int(j.joint_type[b]) for j in done.joints],
                         "final_minus_goal": float(done.final_values[b] - setup.goal),
                         "start_value": float(setup.start), "goal_value": float(setup.goal),
                         "contact_value": round(float(done.contact_value[b]), 4),
                         "value_per_segment": [round(float(v), 4) for v in done.segment_values[b]],
                         "opening_at_end": round(float(done.opening_at_end[b]), 5),
                         "touch_step": int(done.touch_step[b]),
                         "part": int(record["part"]), "contact_part": record.get("contact_part")})
    return rows


def main() -> None:
    from gamma_jax import configs
    from gamma_jax.cli.grasp import load_scorer_for
    from gamma_jax.data.splits import split_objects
    from gamma_jax.infer.predict import load_predictor
    from gamma_jax.objects.mjcf import convert
    from gamma_jax.objects.procedural import generate
    from gamma_jax.provenance import git_commit
    from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
    from gamma_jax.sim.rollout import make_rollout

    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--split", default="validation", choices=("train", "validation"),
                        help="settings are chosen on training objects only, never on the test splits")
    parser.add_argument("--objects", type=int, nargs="+", default=[0], help="indices into the split")
    parser.add_argument("--trials", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--variants", nargs="+", default=["open-loop", "refit-paper", "refit-map", "refit-accept",
                                                          "refit-map-accept"], choices=list(VARIANTS))
    parser.add_argument("--tasks", default="push-door,pull-door,push-drawer,pull-drawer")
    parser.add_argument("--back-push-fraction", type=float, default=None,
                        help="override ProposalConfig.back_push_fraction of the benchmark's proposals")
    parser.add_argument("--push-edge-radius", type=float, default=None,
                        help="override ProposalConfig.push_edge_radius (the push contacts' edge test; 0: off)")
    parser.add_argument("--push-lead-weight", type=float, default=None,
                        help="override ManipBenchConfig.push_lead_weight (drawer pushes prefer the leading face)")
    parser.add_argument("--out", required=True)
    parser.add_argument("--cache", default=None, help="folder for each object's prepared trials (reused if there)")
    args = parser.parse_args()

    predictor = load_predictor(None)
    scorer = load_scorer_for(predictor, None)
    render = dataclasses.replace(configs.get("render", "cpu"), num_points=predictor.net_config.num_points)
    config = dataclasses.replace(configs.get("manip", "cpu"), trials=args.trials)
    if args.back_push_fraction is not None:
        config = dataclasses.replace(config, proposal=dataclasses.replace(
            config.proposal, back_push_fraction=args.back_push_fraction))
    if args.push_edge_radius is not None:
        config = dataclasses.replace(config, proposal=dataclasses.replace(
            config.proposal, push_edge_radius=args.push_edge_radius))
    if args.push_lead_weight is not None:
        config = dataclasses.replace(config, push_lead_weight=args.push_lead_weight)
    tasks = parse_tasks(args.tasks)
    specs = split_objects(configs.get("data", "gpu"), args.split)
    results = {v: [] for v in args.variants}
    execute_s = {}  # a variant's execution seconds over the objects (its first object pays its compiles)
    args.execute_s = execute_s
    started = time.perf_counter()
    args.commit = git_commit()  # the code that runs: read once, before a concurrent commit can move HEAD
    with tempfile.TemporaryDirectory() as work:
        for index in args.objects:
            spec = specs[index]
            gscene = build_gripper_scene(convert(generate(spec.category, spec.seed), Path(work) / spec.name).xml_path,
                                         GripperConfig.cpu())
            diagonal = 2 * gscene.scene.radius
            cached = None if not args.cache else (
                Path(args.cache) / (f"{spec.name}_{args.tasks}_{args.trials}_{args.seed}_{args.back_push_fraction}"
                                    + ("" if args.push_edge_radius is None else f"_edge{args.push_edge_radius}")
                                    + ("" if args.push_lead_weight is None else f"_lead{args.push_lead_weight}")
                                    + ".json"))
            if cached is not None and cached.exists():
                prepared = load_prepared(cached)
            else:
                prepared = prepare_object(gscene, predictor, scorer, render, tasks, config, args.seed + index, diagonal)
                if cached is not None:
                    save_prepared(cached, prepared)
            with make_rollout(gscene, "native") as engine:
                for variant in args.variants:
                    variant_start = time.perf_counter()
                    rows = run_variant(variant, gscene, engine, prepared, config, diagonal)
                    execute_s[variant] = execute_s.get(variant, 0.0) + time.perf_counter() - variant_start
                    results[variant] += [{**r, "object": spec.name} for r in rows]
                    print(variant, spec.name, f"{np.mean([r['success'] for r in rows]):.2f}", flush=True)
            record = write_records(Path(args.out), args, config, results, tasks, started)
    print("\n".join(table(record, tasks)))


def write_records(out, args, config, results, tasks, started) -> dict:
    """The JSON record and the markdown table of what ran so far."""
    from gamma_jax import configs
    from gamma_jax.provenance import device_description

    out.mkdir(parents=True, exist_ok=True)
    options = {k: v for k, v in vars(args).items() if k not in ("commit", "execute_s") and v is not None}
    record = {"command": "python experiments/ablate_refit.py " + " ".join(
        f"--{k.replace('_', '-')} {' '.join(map(str, v)) if isinstance(v, list) else v}" for k, v in options.items()),
        "commit": args.commit, "device": device_description(), "date": datetime.date.today().isoformat(),
        "seconds": time.perf_counter() - started, "config": configs.to_dict(config),
        "variants": {v: {"refit": VARIANTS[v][0], "execute": VARIANTS[v][1]} for v in args.variants},
        "execute_s": dict(args.execute_s),
        "results": results}
    (out / "ablate_refit.json").write_text(json.dumps(record, indent=1) + "\n")
    (out / "ablate_refit.md").write_text("\n".join(table(record, tasks)) + "\n")
    return record


def table(record, tasks) -> list[str]:
    lines = [f"# Refit ablation on the same prepared trials ({record['device']}, {record['date']})", "",
             f"Command: `{record['command']}`; commit `{record['commit']}`.", "",
             "Axis error (deg) and door origin error (cm: the estimated hinge line's distance from the true one at "
             "the grasp point's height) before the first segment -> after the last refit; 'worst rise' is the "
             "largest rise over the first estimate at any refit.", "",
             "| variant | task | success % | axis mean before -> after | axis median after | axis worst rise | "
             "origin mean before -> after | origin median after | origin worst rise | type changed | trials |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for variant, rows in record["results"].items():
        for task in [t.name for t in tasks] + ["all"]:
            mine = [r for r in rows if task in ("all", r["task"])]
            if not mine:
                continue
            axis = np.array([[r["axis_err_per_refit"][0], r["axis_err_per_refit"][-1], max(r["axis_err_per_refit"])]
                             for r in mine])
            doors = np.array([r["origin_at_grasp_cm_per_refit"] for r in mine if "door" in r["task"]]).reshape(-1, 6)
            origin = (f"{doors[:, 0].mean():.2f} -> {doors[:, -1].mean():.2f} | {np.median(doors[:, -1]):.2f} | "
                      f"{np.max(doors.max(1) - doors[:, 0]):.1f}") if len(doors) else "- | - | -"
            changed = sum(len(set(r["type_per_refit"])) > 1 for r in mine)
            lines.append(f"| {variant} | {task} | {100 * np.mean([r['success'] for r in mine]):.0f} | "
                         f"{axis[:, 0].mean():.2f} -> {axis[:, 1].mean():.2f} | {np.median(axis[:, 1]):.2f} | "
                         f"{np.max(axis[:, 2] - axis[:, 0]):.1f} | {origin} | {changed} | {len(mine)} |")
    if record.get("execute_s"):
        lines += ["", "Execution seconds a variant, all objects (each variant's first object compiles): "
                  + ", ".join(f"{v} {t:.1f}" for v, t in record["execute_s"].items()) + "."]
    return lines

if __name__ == "__main__":
    main()
