"""DBSCAN alone against DBSCAN + the HDBSCAN split of chained clusters (`InferConfig.split_fraction`), on validation.
The variant names are the records' (made while DBSCAN alone was the default); the split is the default since.

    python experiments/ablate_clusterers.py --limit 32 --views 2 --out experiments/results/ablate_clusterers

Renders `--views` views of the first `--limit` objects of the **validation** split (never a test split: this
chooses an inference setting) at uniform joint states, and again with every joint nearly closed
(`--closed-fraction`, the pull trials' starting states), runs the shipped network once per view, and scores the same
outputs with each clustering variant (AP75, type, axis, origin, per category AP75, clustering ms/cloud). Writes
ablate_clusterers.json and .md (config, seed, commit, device).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
from pathlib import Path

import jax
import numpy as np

from gamma_jax.data.config import get_config
from gamma_jax.data.online import render_pool
from gamma_jax.eval.modeling import cloud_key, evaluate_modeling, samples_from_arrays
from gamma_jax.infer.cluster import InferConfig
from gamma_jax.infer.predict import load_predictor
from gamma_jax.provenance import device_description, git_commit

VARIANT_SETS = {
    # session 15's choice of the HDBSCAN split (its records' names: DBSCAN alone was the default then)
    "hdbscan": {"DBSCAN (default)": InferConfig(split_fraction=0.0),
                "DBSCAN + split, fraction 0.2, separation 0.1": InferConfig(split_fraction=0.2, split_separation=0.1),
                "DBSCAN + split, fraction 0.2, separation 0.2": InferConfig(split_fraction=0.2, split_separation=0.2),
                "DBSCAN + split, fraction 0.3, separation 0.1": InferConfig(split_fraction=0.3, split_separation=0.1)},
    # the split's children from DBSCAN at a smaller radius (what the device clusterer can run) against HDBSCAN's
    "split-methods": {"DBSCAN alone": InferConfig(split_fraction=0.0),
                      "HDBSCAN split (default)": InferConfig(),
                      **{f"DBSCAN split, eps x {f:g}": InferConfig(split_method="dbscan", split_eps_fraction=f)
                         for f in (0.4, 0.5, 0.6, 0.7)}},
    # points marked moving by their summed moving probability (InferConfig.moving_threshold), the default otherwise
    "moving-threshold": {"argmax (default)": InferConfig(),
                         **{f"moving probability >= {t:g}": InferConfig(moving_threshold=t)
                            for t in (0.5, 0.4, 0.3, 0.2)}},
}
VARIANTS = VARIANT_SETS["hdbscan"]


def score(samples, predictor, variants=None) -> list[dict]:
    table = {cloud_key(s["points"]): predictor(s["points"], up=np.asarray(s["camera_rotation"])[2]) for s in samples}

    def predict(points_batch, up=None):
        return jax.tree.map(lambda *clouds: np.stack(clouds), *[table[cloud_key(p)] for p in points_batch])

    rows = []
    for name, config in (variants or VARIANTS).items():
        result = evaluate_modeling(samples, predict, infer_config=config)
        a = result["average"]
        rows.append({"variant": name, "ap75": a["ap75"], "type_acc": a["type_acc"], "axis_err_deg": a["axis_err_deg"],
                     "origin_err_norm": a["origin_err_norm"],
                     "clustering_ms": 1e3 * result["timing"]["clustering_s_per_cloud"],
                     "per_category_ap75": {c: m["ap75"] for c, m in result["per_category"].items()}})
        print(json.dumps(rows[-1]), flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--limit", type=int, default=32, help="first objects of the validation split")
    parser.add_argument("--views", type=int, default=2)
    parser.add_argument("--closed-fraction", type=float, default=1.0, help="the nearly-closed pass's closed_fraction")
    parser.add_argument("--backend", default="native")
    parser.add_argument("--variants", choices=sorted(VARIANT_SETS), default="hdbscan",
                        help="hdbscan: session 15's split settings; split-methods: DBSCAN-made children against HDBSCAN's; "
                        "moving-threshold: the summed moving probability that marks a point moving")
    args = parser.parse_args()
    if args.limit < 1 or args.views < 1:
        parser.error(f"--limit {args.limit} and --views {args.views}: both need to be at least 1")
    if not 0.0 <= args.closed_fraction <= 1.0:
        parser.error(f"--closed-fraction {args.closed_fraction}: must lie in [0, 1]")

    predictor = load_predictor(args.checkpoint)
    variants = VARIANT_SETS[args.variants]
    data = get_config("gpu")
    render = dataclasses.replace(data.render, backend=args.backend, num_points=predictor.net_config.num_points)
    passes = {}
    for label, closed in (("uniform states", 0.0), ("nearly closed", args.closed_fraction)):
        config = dataclasses.replace(data, states=1, views=args.views, render=render, closed_fraction=closed)
        samples = list(samples_from_arrays(render_pool(config, "validation", limit=args.limit)))
        passes[label] = {"closed_fraction": closed, "clouds": len(samples), "rows": score(samples, predictor, variants)}
    report = {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
              "checkpoint": predictor.source, "split": "validation", "objects": args.limit, "views": args.views,
              "seed": data.seed, "backend": args.backend,
              "variant_set": args.variants,
              "variants": {name: dataclasses.asdict(config) for name, config in variants.items()},
              "command": "python " + " ".join(["experiments/ablate_clusterers.py", *sys.argv[1:]]), "passes": passes}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "ablate_clusterers.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = [f"# Clustering variants on validation ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ", f"Commit `{report['commit']}`, checkpoint `{report['checkpoint']}`; "
             f"{args.views} views of the first {args.limit} validation objects (seed {data.seed}).", ""]
    for label, run in passes.items():
        categories = sorted(run["rows"][0]["per_category_ap75"])
        lines += [f"## {label} (closed_fraction {run['closed_fraction']:g}, {run['clouds']} clouds)", "",
                  "| variant | AP75 | type % | axis deg | origin | clustering ms/cloud | "
                  + " | ".join(f"AP75 {c}" for c in categories) + " |", "|---" * (6 + len(categories)) + "|"]
        for r in run["rows"]:
            lines.append(f"| {r['variant']} | {r['ap75']:.1f} | {r['type_acc']:.1f} | {r['axis_err_deg']:.2f} | "
                         f"{r['origin_err_norm']:.2f} | {r['clustering_ms']:.1f} | "
                         + " | ".join(f"{r['per_category_ap75'][c]:.1f}" for c in categories) + " |")
        lines.append("")
    (out / "ablate_clusterers.md").write_text("\n".join(lines))
    print("\n".join(lines))


if __name__ == "__main__":
    main()
