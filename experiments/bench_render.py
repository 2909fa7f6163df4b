"""Labelled clouds per second: 448x448 rays -> 10000 labelled points, per backend, object and batch size.

    python experiments/bench_render.py --backends polytope mjx --batches 16 64 128 --out experiments/results

Objects: procedural objects of the training categories and the real PartNet-Mobility cabinet 46236 (if ../shared is
there). Each figure is the median of `--repeats` timed calls after a warm-up call (compile excluded, reported
separately). Writes JSON (config, commit, device, date) and a markdown table.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import platform
import statistics
import tempfile
import time
from pathlib import Path

import jax
import mujoco
import numpy as np

from gamma_jax.provenance import device_description, git_commit
from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.partnet import load_partnet
from gamma_jax.objects.procedural import generate
from gamma_jax.sim.camera import Intrinsics
from gamma_jax.sim.polytope import polytope_table
from gamma_jax.sim.render import RenderConfig, make_renderer
from gamma_jax.sim.scene import build_scene, sample_states

REPO = Path(__file__).resolve().parents[1]


def scene_stats(scene) -> dict:
    model = scene.model
    geoms = np.nonzero(scene.object_geom)[0]
    meshes = [g for g in geoms if model.geom_type[g] == int(mujoco.mjtGeom.mjGEOM_MESH)]
    triangles = int(sum(model.mesh_facenum[model.geom_dataid[g]] for g in meshes))
    planes = polytope_table(model, geoms).offsets.shape[1]
    return {"geoms": int(len(geoms)), "mesh_geoms": len(meshes), "triangles": triangles, "max_planes": int(planes),
            "parts": scene.num_parts}


def time_backend(scene, config: RenderConfig, batch: int, repeats: int) -> dict:
    renderer = make_renderer(scene, config)
    states = np.asarray(sample_states(jax.random.key(0), scene, batch))
    keys = jax.random.split(jax.random.key(1), batch)
    start = time.perf_counter()
    jax.block_until_ready(renderer(keys, states))
    first = time.perf_counter() - start
    times = []
    for r in range(repeats):
        keys = jax.random.split(jax.random.key(2 + r), batch)
        start = time.perf_counter()
        clouds = jax.block_until_ready(renderer(keys, states))
        times.append(time.perf_counter() - start)
    median = statistics.median(times)
    return {"batch": batch, "median_s": median, "clouds_per_s": batch / median, "first_call_s": first,
            "mean_hits": float(np.mean(np.asarray(clouds.num_hits)))}


def objects(shared: Path, work: Path):
    for category, seed in (("cabinet", 0), ("refrigerator", 1), ("microwave", 2)):
        obj = generate(category, seed)
        yield f"procedural {category} (seed {seed})", convert(obj, work / obj.name).xml_path
    real = shared / "partnet_mobility_samples" / "46236"
    if real.is_dir():
        yield "PartNet-Mobility 46236 (real cabinet)", convert(load_partnet(real), work / "46236").xml_path


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--backends", nargs="+", default=["polytope", "mjx"],
                        help="mjx, native, polytope (stops at N hits), polytope-full (casts every ray)")
    parser.add_argument("--batches", nargs="+", type=int, default=[16, 64])
    parser.add_argument("--mjx-batch", type=int, default=8, help="batch for the (slow) mjx backend")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--size", type=int, default=448)
    parser.add_argument("--points", type=int, default=10000)
    parser.add_argument("--chunk", type=int, default=8192)
    parser.add_argument("--shared", default=str(REPO.parent / "shared"))
    parser.add_argument("--out", default=str(REPO / "experiments" / "results"))
    parser.add_argument("--tag", default="")
    args = parser.parse_args()

    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, xml in objects(Path(args.shared), Path(tmp)):
            scene = build_scene(xml)
            stats = scene_stats(scene)
            for backend in args.backends:
                config = RenderConfig(intrinsics=Intrinsics(args.size, args.size), num_points=args.points,
                                      chunk=args.chunk, backend=backend.removesuffix("-full"),
                                      stop_at_enough_hits=not backend.endswith("-full"))
                batches = [args.mjx_batch] if backend == "mjx" else args.batches
                if backend == "native":
                    batches = [min(args.batches)]
                for batch in batches:
                    result = time_backend(scene, config, batch, args.repeats)
                    rows.append({"object": label, "backend": backend, **stats, **result})
                    print(json.dumps(rows[-1]), flush=True)
    device = device_description()
    record = {"benchmark": "labelled clouds per second", "image": f"{args.size}x{args.size}",
              "points": args.points, "chunk": args.chunk, "repeats": args.repeats, "device": device,
              "host": platform.processor() or platform.machine(), "commit": git_commit(),
              "date": datetime.date.today().isoformat(), "jax": jax.__version__, "mujoco": mujoco.__version__,
              "command": "python " + " ".join(["experiments/bench_render.py", *sys.argv[1:]]), "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = "render_benchmark" + (f"_{args.tag}" if args.tag else "")
    (out / f"{stem}.json").write_text(json.dumps(record, indent=1))
    lines = [f"# Labelled clouds per second ({args.size}x{args.size} rays -> {args.points} labelled points)", "",
             f"Device: {device}; date {record['date']}; commit {record['commit']}; median of {args.repeats} calls "
             "after a warm-up call.", "", f"Command: `{record['command']}`", "",
             "| object | geoms (meshes / triangles) | max planes | backend | batch | clouds/s | first call s |",
             "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['object']} | {r['geoms']} ({r['mesh_geoms']} / {r['triangles']}) | {r['max_planes']} | "
                     f"{r['backend']} | {r['batch']} | {r['clouds_per_s']:.1f} | {r['first_call_s']:.1f} |")
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
