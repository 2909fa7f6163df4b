"""Labelled clouds per second end to end: a whole split rendered into memory, set-up included (issue 14's goal).

    python experiments/bench_split_render.py --limit 160 --states 4 --workers 0 8 --out experiments/results/split_render

Renders the first `--limit` objects of the training split of the gpu data preset (`data.online.render_pool`: generate
the procedural object, write its MJCF model, build the scene, render `states x views` clouds of 448x448 rays ->
10000 labelled points) once per `--workers` value: 0 converts each object inline, N > 0 in N spawned processes
ahead of the renderer (`data.prepare`). A first small call compiles the renderer, so the figures are steady state;
the compile is reported apart. Checks that every workers value gives the same clouds. Writes split_render.json
(config, seed, commit, device, date) and split_render.md.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import time
from pathlib import Path

import numpy as np

from gamma_jax.data.config import get_config
from gamma_jax.data.online import render_pool
from gamma_jax.provenance import device_description, git_commit


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--limit", type=int, default=160, help="first objects of the training split")
    parser.add_argument("--states", type=int, default=4)
    parser.add_argument("--views", type=int, default=5)
    parser.add_argument("--variety", type=int, default=1, help="data.object_variety of the objects")
    parser.add_argument("--workers", type=int, nargs="+", default=[0, 8])
    parser.add_argument("--backend", default="polytope")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()

    data = get_config("gpu")
    data = dataclasses.replace(data, states=args.states, views=args.views, object_variety=args.variety,
                               render=dataclasses.replace(data.render, backend=args.backend))
    start = time.perf_counter()
    render_pool(data, "train", limit=2, progress=False, workers=0)
    compile_s = time.perf_counter() - start
    rows, reference = [], None
    for workers in args.workers:
        start = time.perf_counter()
        pool = render_pool(data, "train", limit=args.limit, progress=True, workers=workers)
        seconds = time.perf_counter() - start
        clouds = int(pool["points"].shape[0])
        same = None if reference is None else bool(np.array_equal(reference, pool["points"]))
        reference = pool["points"] if reference is None else reference
        rows.append({"workers": workers, "objects": args.limit, "clouds": clouds, "seconds": seconds,
                     "clouds_per_s": clouds / seconds, "objects_per_s": args.limit / seconds,
                     "same_clouds_as_first": same})
        print(json.dumps(rows[-1]), flush=True)
    report = {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
              "split": "train", "data_preset": data.name, "seed": data.seed, "states": args.states,
              "views": args.views, "variety": args.variety, "backend": args.backend,
              "points": data.render.num_points, "rays": [data.render.intrinsics.width, data.render.intrinsics.height],
              "first_call_compile_s": compile_s,
              "command": "python " + " ".join(["experiments/bench_split_render.py", *sys.argv[1:]]), "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "split_render.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = [f"# A split rendered end to end ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ",
             f"Commit `{report['commit']}`; the first {args.limit} training objects of the gpu preset (seed "
             f"{data.seed}, variety {args.variety}), {args.states} states x {args.views} views, "
             f"{data.render.intrinsics.width}x{data.render.intrinsics.height} rays -> {data.render.num_points} "
             f"points, {args.backend} caster; compile (first 2-object call) {compile_s:.1f} s, excluded.", "",
             "| conversion workers | objects | clouds | seconds | clouds/s | objects/s | same clouds |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        same = "-" if r["same_clouds_as_first"] is None else ("yes" if r["same_clouds_as_first"] else "**no**")
        lines.append(f"| {r['workers']} | {r['objects']} | {r['clouds']} | {r['seconds']:.1f} | "
                     f"{r['clouds_per_s']:.0f} | {r['objects_per_s']:.2f} | {same} |")
    lines += ["", "Goal (issue 14): >= 1,000 labelled clouds/s end to end on the gpu preset."]
    (out / "split_render.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
