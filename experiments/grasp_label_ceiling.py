"""How high can a grasp scorer's ROC AUC go when a trial's label hangs on millimetres? Trials repeated from jittered poses.

    python experiments/grasp_label_ceiling.py --limit 8 --repeats 4 --out experiments/results/grasp_label_ceiling

On the first `--limit` validation objects (training categories; never a test split), the labelling protocol of the
shipped scorer's labels (`gamma-jax data grasp`, grasp preset cpu with states 2, views 2, 32 proposals a part) runs
every trial as labelled and `--repeats` more times with the grasp pose jittered (TCP by N(0, sigma_p) a coordinate,
the hand turned by N(0, sigma_a) a rotation-vector coordinate; `grasp.trials.PoseJitter`). Reports, over all trials
and per true joint type:
- agreement: how often a jittered repeat gives the labelled pose's label;
- ceiling AUC: the ROC AUC, against the label, of the jittered success rate p (mean over repeats) - what a scorer
  knowing each grasp's success probability under that pose noise, but not the exact millimetre, would reach;
- the shipped scorer's ROC AUC against the label, and against p > 0.5 (the label a jittered arm would see most).
Groups: all trials, per true joint type, and per type split by whether the proposal's contact point lies on the
trial's true part or on another part (a merged segment: the grasp pulls the neighbour, which no part-level score can
foresee).
Writes ceiling.json (config, seed, commit, device, date, command) and ceiling.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np
from sklearn.metrics import roc_auc_score

from gamma_jax.types import JointType

def auc(labels: np.ndarray, scores: np.ndarray) -> float | None:
    labels = np.asarray(labels) > 0.5
    return float(roc_auc_score(labels, scores)) if 0 < labels.sum() < len(labels) else None


def summarise(rows: dict) -> dict:
    """Agreement and AUCs of one group of trials (`rows`: success, success_jitter (B, R), scores)."""
    label, repeats, scores = rows["success"].astype(bool), rows["success_jitter"].astype(bool), rows["scores"]
    rate = repeats.mean(axis=1)
    return {"trials": int(len(label)), "success_rate": float(label.mean()),
            "jittered_success_rate": float(repeats.mean()),
            "agreement": float((repeats == label[:, None]).mean()),
            "flipped_by_some_repeat": float((repeats != label[:, None]).any(axis=1).mean()),
            "ceiling_auc": auc(label, rate + 1e-6 * scores),  # scores only break the ties of equal rates
            "scorer_auc": auc(label, scores), "scorer_auc_vs_majority": auc(rate > 0.5, scores)}


def vote_mode_gate(merged: dict, ratios=(1.25, 1.5, 2.0, 3.0)) -> dict:
    """Can the cloud alone tell a contact on a merged neighbour? The AUC of -contact_vote_ratio for contact on the
    trial's part, and the scorer's AUC against the label when scores are multiplied by [ratio <= r]."""
    on, ratio, scores, label = merged["on_target"], merged["vote_ratio"], merged["scores"], merged["success"]
    prismatic = merged["true_type"] == int(JointType.PRISMATIC)
    gates = [{"max_ratio": r, "gated_fraction": float(np.mean(ratio > r)),
              "gated_on_other_part": float(np.mean(~on[ratio > r])) if np.any(ratio > r) else None,
              "scorer_auc": auc(label, scores * (ratio <= r) + 1e-6 * scores),
              "prismatic_scorer_auc": auc(label[prismatic], (scores * (ratio <= r) + 1e-6 * scores)[prismatic])}
             for r in ratios]
    return {"on_part_auc": auc(on, -ratio), "median_ratio_on_part": float(np.median(ratio[on])),
            "median_ratio_on_other_part": float(np.median(ratio[~on])) if np.any(~on) else None, "gates": gates}


def run(args) -> dict:
    from gamma_jax.cli.grasp import load_scorer_for
    from gamma_jax.data.config import get_config
    from gamma_jax.data.splits import split_objects
    from gamma_jax.grasp.dataset import GraspDataConfig, inputs_from_arrays, label_object
    from gamma_jax.grasp.scorer import score
    from gamma_jax.grasp.trials import PoseJitter
    from gamma_jax.infer.predict import load_predictor
    from gamma_jax.objects.mjcf import convert
    from gamma_jax.objects.procedural import generate
    from gamma_jax.sim.gripper import build_gripper_scene
    from gamma_jax.provenance import device_description, git_commit
    from gamma_jax.sim.rollout import make_rollout
    from tqdm import tqdm

    data_config = get_config("gpu")
    config = dataclasses.replace(GraspDataConfig.cpu(), states=2, views=2, proposals_per_part=32)
    jitter = PoseJitter(repeats=args.repeats, position=args.position_mm / 1000, angle=math.radians(args.angle_deg))
    predictor = load_predictor(args.checkpoint)
    scorer_config, params = load_scorer_for(predictor, args.scorer)
    render = dataclasses.replace(data_config.render, num_points=predictor.net_config.num_points)
    specs = split_objects(data_config, "validation")[:args.limit]
    parts: list[dict] = []
    with tempfile.TemporaryDirectory() as work:
        for spec in tqdm(specs, desc="jittered grasp trials", unit="obj", dynamic_ncols=True):
            result = convert(generate(spec.category, spec.seed, spec.variety), Path(work) / spec.name)
            gscene = build_gripper_scene(result.xml_path, config.gripper)
            engine = make_rollout(gscene, "native")
            try:
                arrays = label_object(gscene, engine, predictor, render, spec.seed, 2 * gscene.scene.radius, config,
                                      jitter=jitter)
            finally:
                getattr(engine, "close", lambda: None)()
            if arrays:
                parts.append({"category": spec.category, "true_type": arrays["true_type"],
                              "success": arrays["success"], "success_jitter": arrays["success_jitter"],
                              "on_target": arrays["contact_part"] == arrays["part"],
                              "vote_ratio": arrays["contact_vote_ratio"],
                              "scores": np.asarray(score(scorer_config, params, inputs_from_arrays(arrays)))})
    if not parts:
        raise SystemExit(f"grasp_label_ceiling: none of the first {args.limit} validation objects gave a trial")
    merged = {key: np.concatenate([p[key] for p in parts]) for key in ("true_type", "success", "success_jitter",
                                                                         "scores", "on_target", "vote_ratio")}
    groups = {"all": np.ones(len(merged["success"]), bool)}
    for name, joint in (("revolute", JointType.REVOLUTE), ("prismatic", JointType.PRISMATIC)):
        typed = merged["true_type"] == int(joint)
        groups.update({name: typed, f"{name}, contact on the part": typed & merged["on_target"],
                       f"{name}, contact on another part": typed & ~merged["on_target"]})
    vote_mode = vote_mode_gate(merged)
    results = {name: summarise({k: v[mask] for k, v in merged.items()}) for name, mask in groups.items() if mask.any()}
    return {"results": results, "vote_mode": vote_mode, "objects": [s.name for s in specs], "objects_with_trials": len(parts),
            "config": {"split": "validation", "limit": args.limit, "repeats": args.repeats,
                       "position_mm": args.position_mm, "angle_deg": args.angle_deg, "grasp": "cpu preset, states 2, "
                       "views 2, proposals_per_part 32", "checkpoint": args.checkpoint or "shipped",
                       "scorer": args.scorer or "shipped"},
            "seed": config.seed, "command": "python " + " ".join([Path(sys.argv[0]).as_posix(), *sys.argv[1:]]),
            "commit": git_commit(), "device": device_description(), "date": datetime.date.today().isoformat()}


def write(record: dict, out: Path) -> None:
    out.mkdir(parents=True, exist_ok=True)
    (out / "ceiling.json").write_text(json.dumps(record, indent=1))
    c = record["config"]
    fmt = lambda x: "-" if x is None else f"{x:.3f}"  # noqa: E731
    lines = [f"# Grasp labels under pose jitter ({record['device']}, {record['date']})", "",
             f"Command: `{record['command']}`; commit `{record['commit']}`.", "",
             f"{record['objects_with_trials']} validation objects with trials; every trial repeated {c['repeats']} "
             f"times with the grasp pose jittered by {c['position_mm']} mm / {c['angle_deg']} deg (sd a coordinate).",
             "", "| trials | n | success % | jittered success % | agreement % | flipped by a repeat % | ceiling AUC "
             "| scorer AUC | scorer AUC vs majority |", "|---|---|---|---|---|---|---|---|---|"]
    for name, r in record["results"].items():
        lines.append(f"| {name} | {r['trials']} | {100 * r['success_rate']:.1f} | "
                     f"{100 * r['jittered_success_rate']:.1f} | {100 * r['agreement']:.1f} | "
                     f"{100 * r['flipped_by_some_repeat']:.1f} | {fmt(r['ceiling_auc'])} | {fmt(r['scorer_auc'])} | "
                     f"{fmt(r['scorer_auc_vs_majority'])} |")
    v = record["vote_mode"]
    lines += ["", f"Contact on the part vs a merged neighbour from the cloud alone (`contact_vote_ratio`): AUC "
              f"{fmt(v['on_part_auc'])}; median ratio {v['median_ratio_on_part']:.2f} on the part, "
              f"{fmt(v['median_ratio_on_other_part'])} on another. Scores gated by ratio <= r (chosen on these same "
              "validation trials: optimistic):", "", "| r | gated % | of them on another part % | scorer AUC | "
              "drawer scorer AUC |", "|---|---|---|---|---|"]
    for g in v["gates"]:
        other = "-" if g["gated_on_other_part"] is None else f"{100 * g['gated_on_other_part']:.1f}"
        lines.append(f"| {g['max_ratio']:g} | {100 * g['gated_fraction']:.1f} | {other} | {fmt(g['scorer_auc'])} | "
                     f"{fmt(g['prismatic_scorer_auc'])} |")
    (out / "ceiling.md").write_text("\n".join(lines) + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--limit", type=int, default=8, help="first validation objects")
    parser.add_argument("--repeats", type=int, default=4)
    parser.add_argument("--position-mm", type=float, default=3.0)
    parser.add_argument("--angle-deg", type=float, default=3.0)
    parser.add_argument("--checkpoint", default=None, help="articulation network (default: the shipped one)")
    parser.add_argument("--scorer", default=None, help="affordance scorer (default: the shipped one)")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    if args.limit < 1:
        parser.error(f"--limit {args.limit}: needs at least one validation object")
    record = run(args)
    write(record, Path(args.out))
    print((Path(args.out) / "ceiling.md").read_text())


if __name__ == "__main__":
    main()
