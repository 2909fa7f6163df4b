"""Does averaging the network over orderings of the cloud help? Validation only (this chooses an inference default).

    python experiments/ablate_permutations.py --limit 48 --permutations 1 4 8 --out experiments/results/test_time_permutations

Renders one view of each of the first `--limit` validation objects of the gpu preset (448x448 rays -> 10000 points,
native caster, so it runs on any CPU) once, then scores the shipped weights on the same views with
`Predictor.permutations` = K for each K (segmentation logits and axis directions averaged over K orderings, offsets
and projections from the first: `infer.predict.permutation_ensemble`), and, for each K > 1 with `--all-outputs`,
the ensemble that averages offsets and projections too (built here around the single-ordering predictor). Writes
permutations.json (config, seed, commit, device, date) and permutations.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import time
from pathlib import Path

import jax
import numpy as np

from gamma_jax.data.config import get_config
from gamma_jax.data.online import render_pool
from gamma_jax.eval.modeling import evaluate_modeling, samples_from_arrays
from gamma_jax.infer.predict import load_predictor
from gamma_jax.provenance import device_description, git_commit

KEYS = ("ap75", "type_acc", "axis_err_deg", "origin_err_norm")
FIELDS = ("seg_logits", "offset", "projection", "direction")


def all_outputs_ensemble(predictor, permutations: int):
    """predict_fn averaging every per-point output over the same orderings `permutation_ensemble` uses."""
    def run(points, up=None):
        points = np.asarray(points, np.float32)
        n = points.shape[1]
        orders = [np.arange(n)] + [np.asarray(jax.random.permutation(jax.random.fold_in(jax.random.key(0), k), n))
                                   for k in range(1, permutations)]
        runs = []
        for order in orders:
            out = predictor(points[:, order], up=up)
            inverse = np.argsort(order)
            runs.append({name: np.asarray(getattr(out, name))[:, inverse] for name in FIELDS} | {"out": out})
        return runs[0]["out"].replace(**{name: np.mean([r[name] for r in runs], axis=0) for name in FIELDS})
    return run


def rendered_views(data, limit: int, cache: str | None) -> dict:
    """The first `limit` validation objects' views, from `cache` when it holds them (else rendered, then saved)."""
    if cache and Path(cache).exists():
        with np.load(cache, allow_pickle=False) as stored:
            pool = {key: stored[key] for key in stored.files}
        if len(np.unique(pool["object"])) == limit:
            return pool
    pool = render_pool(data, "validation", limit=limit)
    if cache:
        np.savez(cache, **pool)
    return pool


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--limit", type=int, default=48, help="first objects of the validation split")
    parser.add_argument("--permutations", type=int, nargs="+", default=[1, 4, 8])
    parser.add_argument("--all-outputs", action="store_true", help="also average offsets and projections")
    parser.add_argument("--checkpoint", default=None, help="default: the shipped weights")
    parser.add_argument("--renders", default=None, help="FILE.npz: the rendered views, reused when it exists")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    base = load_predictor(args.checkpoint)
    data = get_config("gpu")
    render = dataclasses.replace(data.render, backend="native", num_points=base.net_config.num_points)
    data = dataclasses.replace(data, states=1, views=1, render=render)
    samples = list(samples_from_arrays(rendered_views(data, args.limit, args.renders)))
    variants = [(f"K={k}", dataclasses.replace(base, permutations=k)) for k in args.permutations]
    if args.all_outputs:
        variants += [(f"K={k}, all outputs", all_outputs_ensemble(base, k)) for k in args.permutations if k > 1]
    rows = []
    for name, predict_fn in variants:
        start = time.perf_counter()
        results = evaluate_modeling(samples, lambda points, up=None, f=predict_fn: f(points, up=up), batch_size=4)
        rows.append({"variant": name, **{k: results["average"][k] for k in KEYS},
                     "per_category": {c: {k: m[k] for k in KEYS} for c, m in results["per_category"].items()},
                     "seconds": time.perf_counter() - start})
        print(json.dumps(rows[-1]), flush=True)
    report = {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
              "checkpoint": base.source, "split": "validation", "objects": args.limit, "views": 1, "states": 1,
              "seed": data.seed, "backend": "native", "clouds": len(samples),
              "command": "python " + " ".join(["experiments/ablate_permutations.py", *sys.argv[1:]]), "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "permutations.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = [f"# Test-time permutation ensemble on validation ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ",
             f"Commit `{report['commit']}`, checkpoint `{base.source}`; {len(samples)} views (one each) of the first "
             f"{args.limit} validation objects (seed {data.seed}), default inference.", "",
             "| variant | AP75 | type % | axis deg | origin (diag-2 x 100) | seconds |", "|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['variant']} | {r['ap75']:.1f} | {r['type_acc']:.1f} | {r['axis_err_deg']:.2f} | "
                     f"{r['origin_err_norm']:.2f} | {r['seconds']:.0f} |")
    (out / "permutations.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
