"""Where the modeling error comes from: each stage swapped for the ground truth, and a clustering sweep.

    python experiments/diagnose_modeling.py --limit 24 --out experiments/results/diagnose_modeling

Renders views of the first `--limit` objects of the **validation** split (never a test split: the sweep chooses
clustering settings), runs the network once per view, then scores the same outputs with (a) the network's
segmentation and vectors, (b) true segmentation + predicted vectors, (c) predicted segmentation + true vectors
(offset, projection, direction), and (d) DBSCAN on subsets of at most K points a class (InferConfig.max_cluster_points; 0 = all, the authors), with
the clustering time per cloud, (e) a sweep of DBSCAN eps and of the weight of the axis-foot coordinates p + v in
the clustering feature, and (f) the origin estimators (InferConfig.origin_estimator). Writes diagnose.json and diagnose.md (config, seed, commit, device).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import itertools
import json
import sys
from pathlib import Path

import jax
import numpy as np

from gamma_jax.data.config import get_config
from gamma_jax.data.online import render_pool
from gamma_jax.eval.modeling import cloud_key, evaluate_modeling, oracle_outputs, samples_from_arrays
from gamma_jax.infer.cluster import InferConfig
from gamma_jax.infer.predict import load_predictor
from gamma_jax.model.network import NetOutput
from gamma_jax.provenance import device_description, git_commit

KEYS = ("ap75", "type_acc", "axis_err_deg", "origin_err_norm")


def mixed_predict_fn(table: dict, segmentation: str, vectors: str):
    """predict_fn taking each of segmentation / vectors from the network ("net") or the labels ("true")."""
    def predict(points_batch, up=None):
        rows = []
        for points in points_batch:
            net, true = table[cloud_key(points)]
            logits = (net if segmentation == "net" else true).seg_logits
            vec = net if vectors == "net" else true
            rows.append(NetOutput(logits, vec.offset, vec.projection, vec.direction))
        return jax.tree.map(lambda *clouds: np.stack(clouds), *rows)
    return predict


def row(name: str, results: dict) -> dict:
    return {"variant": name, **{k: results["average"][k] for k in KEYS},
            "clustering_ms": 1e3 * results["timing"]["clustering_s_per_cloud"],
            "per_category_ap75": {c: m["ap75"] for c, m in results["per_category"].items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--limit", type=int, default=24, help="first objects of the validation split")
    parser.add_argument("--views", type=int, default=2)
    parser.add_argument("--backend", default="native")
    args = parser.parse_args()

    predictor = load_predictor(args.checkpoint)
    data = get_config("gpu")
    render = dataclasses.replace(data.render, backend=args.backend, num_points=predictor.net_config.num_points)
    data = dataclasses.replace(data, states=1, views=args.views, render=render)
    samples = list(samples_from_arrays(render_pool(data, "validation", limit=args.limit)))
    table = {cloud_key(s["points"]): (predictor(s["points"], up=np.asarray(s["camera_rotation"])[2]),
                                       oracle_outputs(s)) for s in samples}
    rows = [row("network (default clustering)", evaluate_modeling(samples, mixed_predict_fn(table, "net", "net"))),
            row("true segmentation + network vectors", evaluate_modeling(samples, mixed_predict_fn(table, "true", "net"))),
            row("network segmentation + true vectors", evaluate_modeling(samples, mixed_predict_fn(table, "net", "true")))]
    for max_points in (0, 4000, 1000, 500):
        config = InferConfig(max_cluster_points=max_points)
        rows.append(row(f"DBSCAN on at most {max_points or 'all'} points a class",
                        evaluate_modeling(samples, mixed_predict_fn(table, "net", "net"), infer_config=config)))
    for weight, eps in itertools.product((0.0, 0.5, 1.0), (0.05, 0.075, 0.1, 0.15)):
        config = InferConfig(eps=eps, projection_weight=weight)
        rows.append(row(f"clustering eps {eps}, p+v weight {weight}",
                        evaluate_modeling(samples, mixed_predict_fn(table, "net", "net"), infer_config=config)))
    for estimator, fraction in (("orthogonal_median", None), ("near_axis", 0.05), ("near_axis", 0.1), ("near_axis", 0.25)):
        config = InferConfig(origin_estimator=estimator, **({"near_axis_fraction": fraction} if fraction else {}))
        rows.append(row(f"origin {estimator}" + (f" (nearest {fraction:.0%} of points)" if fraction else ""),
                        evaluate_modeling(samples, mixed_predict_fn(table, "net", "net"), infer_config=config)))
    report = {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
              "checkpoint": predictor.source, "split": "validation", "objects": args.limit, "views": args.views,
              "states": 1, "seed": data.seed, "backend": args.backend, "clouds": len(samples),
              "command": "python " + " ".join(["experiments/diagnose_modeling.py", *sys.argv[1:]]), "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "diagnose.json").write_text(json.dumps(report, indent=1) + "\n")
    categories = sorted(rows[0]["per_category_ap75"])
    lines = [f"# Modeling error by stage ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ", f"Commit `{report['commit']}`, checkpoint `{report['checkpoint']}`; "
             f"{len(samples)} views of the first {args.limit} validation objects (seed {data.seed}).", "",
             "| variant | AP75 | type % | axis deg | origin (diag-2 x 100) | clustering ms/cloud | " + " | ".join(
                 f"AP75 {c}" for c in categories) + " |", "|---" * (6 + len(categories)) + "|"]
    for r in rows:
        lines.append(f"| {r['variant']} | {r['ap75']:.1f} | {r['type_acc']:.1f} | {r['axis_err_deg']:.2f} | "
                     f"{r['origin_err_norm']:.2f} | {r['clustering_ms']:.1f} | " + " | ".join(f"{r['per_category_ap75'][c]:.1f}"
                                                            for c in categories) + " |")
    (out / "diagnose.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
