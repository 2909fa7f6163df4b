"""Does the grasp scorer want more labelled objects or more epochs? A learning curve on grasp labels.

    gamma-jax data grasp --split train --limit 144 --set grasp.states=2 --set grasp.views=2 \
        --set grasp.proposals_per_part=32 --out LABELS/train
    gamma-jax data grasp --split validation --limit 16 (same --set) --out LABELS/validation
    python experiments/scorer_data_curve.py --labels LABELS/train --val-labels LABELS/validation \
        --objects 12 24 48 96 144 --epochs 25 --seeds 0 1 2 --out experiments/results/scorer_data_curve

For each (training objects K, epochs E, weight decay, seed): the scorer preset (`--config`, default gpu) trained on the first K
training shards, scored on every validation trial: ROC AUC, and per (cloud, part) the success of the top-scoring
proposal against a random one (`eval.grasp.group_metrics`, the grasp benchmark's metrics). Validation objects only
choose; the test splits are never touched. `--add-local FIELD ...` appends the log of a label column (e.g.
`contact_vote_ratio`) to the local feature of train and validation trials: a candidate input, tried here before the
library grows it. `--baseline-scorer DIR` also scores the validation trials with a saved scorer (e.g. the shipped
`gamma_jax/assets/checkpoints/affordance_gpu`, trained on other labels): the row to beat, on the same trials.
Writes curve.json, curve.md and curve.png.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import itertools
import json
import sys
from pathlib import Path

import numpy as np

from gamma_jax import configs
from gamma_jax.eval.grasp import group_metrics
from gamma_jax.grasp.dataset import inputs_from_arrays, load_labels, part_groups
from gamma_jax.grasp.scorer import evaluate_scores, score, train_scorer
from gamma_jax.types import JointType
from gamma_jax.provenance import device_description, git_commit


def with_extra_local(labels: dict, fields) -> dict:
    """Labels with log(field) appended to the local feature x_local for each of `fields` (diagnostic label columns,
    e.g. contact_vote_ratio): a scorer input tried here before the library grows it."""
    for field in fields or ():
        if field not in labels:
            raise ValueError(f"--add-local {field}: the label shards have no such column (made before it was added?)")
        extra = np.log(np.maximum(labels[field].astype(np.float32), 1e-6))[:, None]
        labels = {**labels, "x_local": np.concatenate([labels["x_local"], extra], axis=1)}
    return labels


def run(args) -> dict:
    base = configs.get("scorer", args.config)
    val = with_extra_local(load_labels(args.val_labels), args.add_local)
    val_inputs, val_success = inputs_from_arrays(val), val["success"].astype(np.float32)
    rows = []
    for count in args.objects:
        train = with_extra_local(load_labels(args.labels, count), args.add_local)
        objects = int(len(np.unique(train["object"])))
        decays = args.weight_decay or [base.weight_decay]
        for epochs, decay, seed in itertools.product(args.epochs, decays, args.seeds):
            config = dataclasses.replace(base, epochs=epochs, weight_decay=decay, seed=seed)
            params, history = train_scorer(config, inputs_from_arrays(train), train["success"].astype(np.float32))
            scores = np.asarray(score(config, params, val_inputs))
            metrics = group_metrics(scores, val_success, part_groups(val))
            drawers = val["true_type"] == int(JointType.PRISMATIC)
            metrics["roc_auc_prismatic"] = evaluate_scores(scores[drawers], val_success[drawers])["roc_auc"]
            rows.append({"objects": objects, "shards": count, "epochs": epochs, "weight_decay": decay, "seed": seed,
                         "train_trials": int(len(train["success"])), "final_loss": history[-1]["loss"],
                         "saturated": float(np.mean(scores > 0.999)), **metrics})
            print(json.dumps(rows[-1]), flush=True)
    baseline = None
    if args.baseline_scorer:
        from gamma_jax.grasp.features import example_inputs
        from gamma_jax.grasp.scorer import load_scorer

        example = example_inputs(val["x_global_feature"].shape[1], val["x_part_feature"].shape[1])
        saved, params = load_scorer(args.baseline_scorer, example)
        scores = np.asarray(score(saved, params, val_inputs))
        baseline = {"scorer": args.baseline_scorer, **group_metrics(scores, val_success, part_groups(val))}
        print(json.dumps(baseline), flush=True)
    return {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
            "baseline": baseline,
            "command": "python " + " ".join(["experiments/scorer_data_curve.py", *sys.argv[1:]]),
            "config": configs.to_dict(base), "add_local": list(args.add_local), "labels": args.labels, "val_labels": args.val_labels,
            "val_trials": int(len(val_success)), "val_objects": int(len(np.unique(val["object"]))), "rows": rows}


def summary(report: dict) -> list[dict]:
    """Mean and spread over seeds of each (objects, epochs)."""
    out = []
    key = lambda r: (r["objects"], r["epochs"], r["weight_decay"])  # noqa: E731
    for objects, epochs, decay in sorted({key(r) for r in report["rows"]}):
        rows = [r for r in report["rows"] if key(r) == (objects, epochs, decay)]
        pick = lambda name: np.array([r[name] for r in rows], float)  # noqa: E731
        out.append({"objects": objects, "epochs": epochs, "weight_decay": decay, "seeds": len(rows), "train_trials": rows[0]["train_trials"],
                    "roc_auc": float(pick("roc_auc").mean()), "roc_auc_std": float(pick("roc_auc").std()),
                    "roc_auc_prismatic": (float(np.mean([r["roc_auc_prismatic"] for r in rows]))
                                          if all(r.get("roc_auc_prismatic") is not None for r in rows) else None),
                    "top1": float(pick("top1_success").mean()), "top1_std": float(pick("top1_success").std()),
                    "random": rows[0]["random_success"], "saturated": float(pick("saturated").mean())})
    return out


def write(report: dict, out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    report["summary"] = summary(report)
    (out / "curve.json").write_text(json.dumps(report, indent=1))
    lines = [f"# Grasp scorer learning curve ({report['date']}, {report['device']}, commit {report['commit']})", "",
             f"`{report['command']}`", "",
             *([f"Extra local inputs (log): {', '.join(report['add_local'])}.", ""] if report.get("add_local") else []),
             f"Validation: {report['val_objects']} objects, {report['val_trials']} trials; random proposal "
             f"{report['summary'][0]['random']:.1f} % per (cloud, part). Mean +- std over seeds.", "",
             *([f"Baseline `{report['baseline']['scorer']}` on the same trials: ROC AUC "
                f"{report['baseline']['roc_auc']:.3f}, top-1 {report['baseline']['top1_success']:.1f} %.", ""]
               if report.get("baseline") else []),
             "| train objects | trials | epochs | weight decay | seeds | val ROC AUC | drawer ROC AUC | val top-1 % | "
             "scores > 0.999 |", "|---|---|---|---|---|---|---|---|---|"]
    for s in report["summary"]:
        lines.append(f"| {s['objects']} | {s['train_trials']} | {s['epochs']} | {s['weight_decay']:g} | {s['seeds']} | "
                     f"{s['roc_auc']:.3f} +- {s['roc_auc_std']:.3f} | "
                     f"{'-' if s.get('roc_auc_prismatic') is None else format(s['roc_auc_prismatic'], '.3f')} | "
                     f"{s['top1']:.1f} +- {s['top1_std']:.1f} | "
                     f"{100 * s['saturated']:.0f} % |")
    (out / "curve.md").write_text("\n".join(lines) + "\n")
    figure, (left, right) = plt.subplots(1, 2, figsize=(9, 3.5))
    for epochs, decay in sorted({(s["epochs"], s["weight_decay"]) for s in report["summary"]}):
        rows = [s for s in report["summary"] if (s["epochs"], s["weight_decay"]) == (epochs, decay)]
        if len(rows) < 2:
            continue
        x = [s["objects"] for s in rows]
        left.errorbar(x, [s["roc_auc"] for s in rows], [s["roc_auc_std"] for s in rows], marker="o",
                      label=f"{epochs} epochs, decay {decay:g}", capsize=3)
        right.errorbar(x, [s["top1"] for s in rows], [s["top1_std"] for s in rows], marker="o", capsize=3)
    right.axhline(report["summary"][0]["random"], color="grey", ls="--", label="random proposal")
    for axis, name in ((left, "validation ROC AUC"), (right, "validation top-1 success %")):
        axis.set_xscale("log")
        axis.set_xlabel("training objects")
        axis.set_ylabel(name)
        axis.grid(alpha=0.3)
    for axis in (left, right):
        if axis.get_legend_handles_labels()[0]:
            axis.legend()
    figure.tight_layout()
    figure.savefig(out / "curve.png", dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--labels", required=True, help="grasp-label folder of training objects")
    parser.add_argument("--val-labels", required=True, help="grasp-label folder of validation objects")
    parser.add_argument("--config", default="gpu", choices=configs.names("scorer"))
    parser.add_argument("--objects", type=int, nargs="+", default=[12, 24, 48, 96, 144])
    parser.add_argument("--epochs", type=int, nargs="+", default=[25])
    parser.add_argument("--weight-decay", type=float, nargs="+", default=None, help="(default: the preset's)")
    parser.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    parser.add_argument("--add-local", nargs="*", default=[],
                        help="label columns appended (as logs) to the scorer's local feature, e.g. contact_vote_ratio")
    parser.add_argument("--baseline-scorer", default=None, help="a saved scorer folder to score the validation trials with")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    write(run(args), Path(args.out))


if __name__ == "__main__":
    main()
