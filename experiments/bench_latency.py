"""Cloud-to-model latency: one cloud (metres) -> ArticulationEstimate, network + DBSCAN clustering + voting.

    python experiments/bench_latency.py --out experiments/results/latency [--checkpoint CKPT] [--shared DIR]
    python experiments/bench_latency.py --quick --out /tmp/latency      # CPU smoke run (cpu weights, 2 clouds)

Clouds are rendered at the network's point count: unseen-instance objects of the gpu data preset (procedural),
and the real PartNet-Mobility objects under `--shared` when given. Each cloud goes through `predict` (host array in,
estimate out: transfer, jitted normalisation + network, transfer back, clustering and voting on the host) after a
warm-up call; the network and the clustering are also timed apart. Reports the median and 90th percentile over
`--repeats` calls per cloud, per FPS mode. Writes latency.json and latency.md (device, date, commit, checkpoint).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import time
from pathlib import Path

import jax
import numpy as np

from gamma_jax.data.config import get_config as get_data_config
from gamma_jax.data.frames import up_in_camera
from gamma_jax.data.online import render_pool
from gamma_jax.infer.cluster import InferConfig
from gamma_jax.infer.estimate import estimate_articulation
from gamma_jax.infer.predict import load_predictor, predict
from gamma_jax.provenance import device_description, git_commit


def clouds_to_time(num_points: int, objects: int, shared: str | None, backend: str) -> list[tuple]:
    """(label, cloud, up) triples (up: the world's up in the camera frame): one view of each procedural
    unseen-instance object, two of each real object."""
    config = get_data_config("gpu")
    render = dataclasses.replace(config.render, num_points=num_points, backend=backend)
    config = dataclasses.replace(config, states=1, views=1, render=render)
    pool = render_pool(config, "unseen-instances", limit=objects, progress=False)
    clouds = [(f"{cat}/{name}", points, up) for cat, name, points, up in
              zip(pool["category"], pool["object"], pool["points"], up_in_camera(pool["camera_rotation"]))]
    if shared:
        from gamma_jax.eval.modeling_benchmark import folder_samples

        folders = sorted(p for p in Path(shared).iterdir() if (p / "mobility.urdf").exists())
        for sample in folder_samples(folders, 1, 2, seed=0, render=render):
            clouds.append((f"real/{Path(str(sample['object'])).name}", np.asarray(sample["points"]),
                           up_in_camera(sample["camera_rotation"])))
    return clouds


def percentiles(seconds: list[float]) -> dict:
    ms = np.asarray(seconds) * 1e3
    return {"median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)), "calls": len(ms)}


def time_mode(checkpoint, fps: str, clouds, repeats: int, infer_config: InferConfig) -> dict:
    predictor = load_predictor(checkpoint, fps=fps)
    start = time.perf_counter()
    predict(clouds[0][1], predictor, infer_config, up=clouds[0][2])
    compile_s = time.perf_counter() - start
    total, network, clustering, parts = [], [], [], []
    for _, cloud, up in clouds:
        predict(cloud, predictor, infer_config, up=up)  # warm this cloud's host-side paths
        for _ in range(repeats):
            start = time.perf_counter()
            estimate = predict(cloud, predictor, infer_config, up=up)
            total.append(time.perf_counter() - start)
            start = time.perf_counter()
            out = predictor(cloud, up=up)
            network.append(time.perf_counter() - start)
            start = time.perf_counter()
            estimate_articulation(np.asarray(cloud, np.float32), out, config=infer_config)
            clustering.append(time.perf_counter() - start)
        parts.append(len(estimate.parts))
    return {"fps": fps, "compile_and_first_call_s": compile_s, "cloud_to_model": percentiles(total),
            "network": percentiles(network), "clustering_and_voting": percentiles(clustering),
            "parts_found_mean": float(np.mean(parts))}


def markdown(report: dict) -> str:
    lines = [f"# Cloud-to-model latency ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ", f"Commit `{report['commit']}`, checkpoint `{report['checkpoint']}`, "
             f"{report['clouds']} clouds of {report['num_points']} points ({', '.join(report['cloud_kinds'])}).", "",
             "| FPS mode | cloud -> model median (ms) | p90 (ms) | network median (ms) | clustering + voting median (ms) |",
             "|---|---|---|---|---|"]
    for row in report["modes"]:
        lines.append(f"| {row['fps']} | {row['cloud_to_model']['median_ms']:.1f} | {row['cloud_to_model']['p90_ms']:.1f}"
                     f" | {row['network']['median_ms']:.1f} | {row['clustering_and_voting']['median_ms']:.1f} |")
    lines += ["", "Goal (issue 5): <= 50 ms cloud to model on one H100."]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--checkpoint", default=None, help="default: the shipped weights")
    parser.add_argument("--shared", default=None, help="folder of PartNet-Mobility objects to time as well")
    parser.add_argument("--modes", nargs="+", default=["exact", "fused"])
    parser.add_argument("--objects", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--backend", default="polytope", help="renderer of the clouds")
    parser.add_argument("--quick", action="store_true", help="2 clouds, 2 repeats, exact FPS only (CPU smoke run)")
    args = parser.parse_args()
    if args.quick:
        args.objects, args.repeats, args.modes, args.backend = 2, 2, ["exact"], "native"

    predictor = load_predictor(args.checkpoint)
    clouds = clouds_to_time(predictor.net_config.num_points, args.objects, None if args.quick else args.shared,
                            args.backend)
    modes = [time_mode(args.checkpoint, fps, clouds, args.repeats, InferConfig()) for fps in args.modes]
    report = {"device": device_description(), "date": datetime.date.today().isoformat(), "commit": git_commit(),
              "checkpoint": predictor.source, "net": predictor.net_config.name,
              "num_points": predictor.net_config.num_points, "clouds": len(clouds),
              "cloud_kinds": sorted({label.split("/")[0] for label, _, _ in clouds}), "repeats": args.repeats,
              "command": "python experiments/bench_latency.py " + " ".join(
                  f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
                  if v not in (None, False) and k not in ("quick", "modes")) + " --modes " + " ".join(args.modes),
              "modes": modes}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "latency.json").write_text(json.dumps(report, indent=1) + "\n")
    (out / "latency.md").write_text(markdown(report))
    print(markdown(report), flush=True)
    print(f"jax backend {jax.default_backend()}", flush=True)


if __name__ == "__main__":
    main()
