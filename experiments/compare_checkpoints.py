"""Validation figures of several articulation checkpoints on the same rendered views (to decide what ships).

    python experiments/compare_checkpoints.py --checkpoints gamma_jax/assets/checkpoints/gamma_gpu out/stage3 \
        --limit 32 --views 2 --out experiments/results/compare_checkpoints

Renders views of the first `--limit` objects of the **validation** split once (never a test split: this chooses
weights), runs every checkpoint with the default inference on the same views, and writes compare.json and
compare.md (AP75, type accuracy, axis and origin error, per category AP75; config, seed, commit, device).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
from pathlib import Path

from gamma_jax.data.config import get_config
from gamma_jax.data.online import render_pool
from gamma_jax.eval.modeling import evaluate_modeling, samples_from_arrays
from gamma_jax.infer.predict import load_predictor
from gamma_jax.provenance import device_description, git_commit

KEYS = ("ap75", "type_acc", "axis_err_deg", "origin_err_norm")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoints", nargs="+", required=True)
    parser.add_argument("--out", required=True)
    parser.add_argument("--limit", type=int, default=32, help="first objects of the validation split")
    parser.add_argument("--views", type=int, default=2)
    parser.add_argument("--backend", default="native")
    parser.add_argument("--variety", type=int, default=0,
                        help="procedural generator level of the validation objects (data.object_variety)")
    args = parser.parse_args()

    predictors = [load_predictor(path) for path in args.checkpoints]
    data = get_config("gpu")
    render = dataclasses.replace(data.render, backend=args.backend, num_points=predictors[0].net_config.num_points)
    data = dataclasses.replace(data, states=1, views=args.views, render=render, object_variety=args.variety)
    samples = list(samples_from_arrays(render_pool(data, "validation", limit=args.limit)))
    rows = []
    for path, predictor in zip(args.checkpoints, predictors):
        results = evaluate_modeling(samples, lambda points, up=None, p=predictor: p(points, up=up))
        rows.append({"checkpoint": path, **{k: results["average"][k] for k in KEYS},
                     "per_category_ap75": {c: m["ap75"] for c, m in results["per_category"].items()},
                     "per_category_axis_err_deg": {c: m["axis_err_deg"] for c, m in results["per_category"].items()}})
    report = {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
              "split": "validation", "variety": args.variety, "objects": args.limit, "views": args.views, "states": 1,
              "seed": data.seed,
              "backend": args.backend, "clouds": len(samples),
              "command": "python " + " ".join(["experiments/compare_checkpoints.py", *sys.argv[1:]]), "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "compare.json").write_text(json.dumps(report, indent=1) + "\n")
    categories = sorted(rows[0]["per_category_ap75"])
    lines = [f"# Checkpoints on validation ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ", f"Commit `{report['commit']}`; {len(samples)} views of the first "
             f"{args.limit} validation objects (seed {data.seed}, generator variety {args.variety}), default "
             "inference.", "",
             "| checkpoint | AP75 | type % | axis deg | origin (diag-2 x 100) | "
             + " | ".join(f"AP75 {c}" for c in categories) + " | "
             + " | ".join(f"axis {c}" for c in categories) + " |", "|---" * (5 + 2 * len(categories)) + "|"]
    for r in rows:
        lines.append(f"| `{r['checkpoint']}` | {r['ap75']:.1f} | {r['type_acc']:.1f} | {r['axis_err_deg']:.2f} | "
                     f"{r['origin_err_norm']:.2f} | "
                     + " | ".join(f"{r['per_category_ap75'][c]:.1f}" for c in categories) + " | "
                     + " | ".join(f"{r['per_category_axis_err_deg'][c]:.2f}" for c in categories) + " |")
    (out / "compare.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
