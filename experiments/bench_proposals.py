"""Grasp and push proposals per part: time and yield on rendered clouds (448x448 -> 10000 points, native caster).

    python experiments/bench_proposals.py --config cpu --out experiments/results

Objects: procedural objects of the training categories, one view each (the paper's camera ranges), every movable
part with at least `--min-points` points. Per cloud: `surface_cloud` (checks, PCA normals by cKDTree, padding);
per part: `sample_grasps` and `sample_pushes`, each the median of `--repeats` timed calls after a warm-up call
(compile excluded, reported separately), wall and process CPU time (the CPU time is what a call costs whatever else
runs on the machine). Writes JSON (config, commit, device, load average, date) and a markdown table.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.grasp.proposals import ProposalConfig, sample_grasps, sample_pushes, surface_cloud
from gamma_jax.grasp.types import count_valid
from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.procedural import generate
from gamma_jax.provenance import device_description, git_commit
from gamma_jax.sim.camera import Intrinsics
from gamma_jax.sim.render import RenderConfig, render_clouds
from gamma_jax.sim.scene import build_scene, sample_states

REPO = Path(__file__).resolve().parents[1]


def timed(fn, repeats: int):
    """(median wall s, median CPU s, first-call wall s, last result) of `fn()`."""
    start = time.perf_counter()
    jax.block_until_ready(fn())
    first = time.perf_counter() - start
    walls, cpus = [], []
    for _ in range(repeats):
        wall, cpu = time.perf_counter(), time.process_time()
        result = jax.block_until_ready(fn())
        walls.append(time.perf_counter() - wall)
        cpus.append(time.process_time() - cpu)
    return statistics.median(walls), statistics.median(cpus), first, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", choices=("cpu", "gpu"), default="cpu")
    parser.add_argument("--categories", nargs="+", default=["cabinet", "microwave", "refrigerator", "door"])
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--min-points", type=int, default=50)
    parser.add_argument("--out", default=str(REPO / "experiments" / "results"))
    args = parser.parse_args()

    config = getattr(ProposalConfig, args.config)()
    render = RenderConfig(intrinsics=Intrinsics(448, 448), num_points=10000, backend="native")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for category in args.categories:
            for seed in args.seeds:
                scene = build_scene(convert(generate(category, seed), Path(tmp) / f"{category}_{seed}").xml_path)
                states = sample_states(jax.random.key(seed), scene, 1)
                cloud = render_clouds(scene, jax.random.key(100 + seed), states, render)
                points, instance = np.asarray(cloud.points[0]), np.asarray(cloud.labels.instance[0])
                prep_wall, prep_cpu, _, surface = timed(lambda: surface_cloud(points, config), args.repeats)
                pad = surface.points.shape[0] - len(points)
                for part in range(1, int(instance.max()) + 1):
                    count = int(np.sum(instance == part))
                    if count < args.min_points:
                        continue
                    this = surface.replace(part=jnp.asarray(np.pad(instance == part, (0, pad))))
                    row = {"object": f"{category} {seed}", "part": part, "part_points": count,
                           "cloud_points": len(points), "surface_cloud_s": prep_wall, "surface_cloud_cpu_s": prep_cpu}
                    for name, fn in (("grasps", sample_grasps), ("pushes", sample_pushes)):
                        wall, cpu, first, proposals = timed(lambda: fn(jax.random.key(part), this, config),
                                                            args.repeats)
                        row.update({f"{name}_s": wall, f"{name}_cpu_s": cpu, f"{name}_first_s": first,
                                    f"{name}_valid": count_valid(proposals), f"{name}_requested": proposals.num})
                    rows.append(row)
                    print(json.dumps(row), flush=True)
    device = device_description()
    record = {"benchmark": "grasp and push proposals per part", "config": dataclasses.asdict(config),
              "preset": args.config, "render": "448x448 -> 10000 points, native", "repeats": args.repeats,
              "device": device, "load_average": os.getloadavg(), "commit": git_commit(),
              "date": datetime.date.today().isoformat(), "jax": jax.__version__, "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = f"proposals_{args.config}"
    (out / f"{stem}.json").write_text(json.dumps(record, indent=1))
    med = {k: statistics.median(r[k] for r in rows) for k in rows[0] if isinstance(rows[0][k], (int, float))}
    lines = [f"# Grasp and push proposals per part ({args.config} preset: {config.grasp_candidates} grasp candidates "
             f"-> {config.grasp_screened} exact -> {config.num_grasps} returned; {config.push_candidates} push "
             f"candidates -> {config.num_pushes})", "",
             f"Device: {device}; load average {record['load_average'][0]:.1f} while measuring; date {record['date']}; "
             f"commit {record['commit']}; median of {args.repeats} calls after a warm-up call.", "",
             "Command: `python " + " ".join(["experiments/bench_proposals.py", *sys.argv[1:]]) + "`", "",
             "| object | part | part points | valid grasps | grasps s (CPU s) | valid pushes | pushes s (CPU s) | "
             "normals + padding s (CPU s) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows + [{**med, "object": "**median**", "part": ""}]:
        lines.append(f"| {r['object']} | {r['part']} | {r['part_points']:.0f} | {r['grasps_valid']:.0f} | "
                     f"{r['grasps_s']:.3f} ({r['grasps_cpu_s']:.3f}) | {r['pushes_valid']:.0f} | "
                     f"{r['pushes_s']:.3f} ({r['pushes_cpu_s']:.3f}) | {r['surface_cloud_s']:.3f} "
                     f"({r['surface_cloud_cpu_s']:.3f}) |")
    lines += ["", f"Compile (the first call of the run): grasps {max(r['grasps_first_s'] for r in rows):.1f} s, "
              f"pushes {max(r['pushes_first_s'] for r in rows):.1f} s; one program per preset and point bucket."]
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
