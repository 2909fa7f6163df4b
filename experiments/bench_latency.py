"""Cloud-to-model latency: one cloud (metres) -> ArticulationEstimate, network + DBSCAN clustering + voting, with the
host clusterer (scikit-learn) and the accelerator one (`InferConfig.clusterer="jax"`), and batched throughput.

    python experiments/bench_latency.py --out experiments/results/latency [--checkpoint CKPT] [--shared DIR]
    python experiments/bench_latency.py --quick --checkpoint gamma_jax/assets/checkpoints/gamma_cpu --out out/lat
                                        # CPU smoke run: 2 clouds, 2 repeats, exact FPS, batch 4

Clouds are rendered at the network's point count: unseen-instance objects of the gpu data preset (procedural),
and the real PartNet-Mobility objects under `--shared` when given. For each FPS mode and clusterer, each cloud goes
through `predict` (host array in, estimate out) after a warm-up call: with "sklearn" the network's outputs come to
the host and are clustered there; with "jax" network, clustering and voting are one jitted device call and only the
fixed-shape part arrays come back. The two halves are also timed apart: the network alone (outputs brought to the
host), and the clustering alone (host: `estimate_articulation` on host outputs; jax: the jitted device estimate on
outputs already on the device, plus the conversion to `ArticulationEstimate`). Medians and 90th percentiles over
`--repeats` calls per cloud. Then, per clusterer, the batched throughput at `--batch` clouds a call (`predict_batch`:
to host estimates), and for jax also the device-only rate (`Predictor.estimate`, results left on the device: what an
evaluation sweep that never leaves the accelerator pays). Every cloud's jax estimate is compared with the sklearn one
(same parts, point sets, axes/origins), and the agreement is recorded. Writes latency.json and latency.md (device,
date, commit, checkpoint, infer config).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.data.config import get_config as get_data_config
from gamma_jax.data.frames import up_in_camera
from gamma_jax.data.online import render_pool
from gamma_jax.infer import device
from gamma_jax.infer.cluster import InferConfig, gpu_config
from gamma_jax.infer.estimate import estimate_articulation
from gamma_jax.infer.predict import load_predictor, predict, predict_batch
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


def timed(fn):
    start = time.perf_counter()
    value = fn()
    return value, time.perf_counter() - start


def clustering_only(cloud, outputs, config: InferConfig):
    """The clustering + voting step alone: host outputs for sklearn, device-resident outputs for jax."""
    if config.clusterer == "jax":
        tables = device.device_tables(len(cloud), config)
        return lambda: device.to_estimate(device.device_estimate(cloud, outputs, tables, config), config)
    return lambda: estimate_articulation(cloud, outputs, config=config)


def agreement(host, ours) -> dict:
    """How the jax estimate of a cloud compares with the sklearn one."""
    same = len(host.parts) == len(ours.parts) and all(
        a.joint_type == b.joint_type and np.array_equal(a.point_indices, b.point_indices)
        for a, b in zip(host.parts, ours.parts))
    errors = [max(np.abs(a.axis - b.axis).max(), np.abs(a.origin - b.origin).max())
              for a, b in zip(host.parts, ours.parts)] if same else []
    return {"same_parts": bool(same), "max_axis_origin_diff": float(max(errors, default=0.0)),
            "parts": [len(host.parts), len(ours.parts)]}


def time_mode(checkpoint, fps: str, clouds, repeats: int, config: InferConfig) -> tuple[dict, list]:
    predictor = load_predictor(checkpoint, fps=fps)
    _, compile_s = timed(lambda: predict(clouds[0][1], predictor, config, up=clouds[0][2]))
    total, network, clustering, parts, estimates = [], [], [], [], []
    for _, cloud, up in clouds:
        cloud = np.asarray(cloud, np.float32)
        outputs = predictor(cloud, up=up)
        if config.clusterer == "jax":
            outputs = jax.device_put(outputs.replace(global_feature=None))
        step = clustering_only(cloud if config.clusterer == "sklearn" else jnp.asarray(cloud), outputs, config)
        predict(cloud, predictor, config, up=up), step()  # warm this cloud's paths
        for _ in range(repeats):
            estimate, seconds = timed(lambda: predict(cloud, predictor, config, up=up))
            total.append(seconds)
            network.append(timed(lambda: predictor(cloud, up=up))[1])
            clustering.append(timed(step)[1])
        parts.append(len(estimate.parts))
        estimates.append(estimate)
    return {"fps": fps, "clusterer": config.clusterer, "compile_and_first_call_s": compile_s,
            "cloud_to_model": percentiles(total), "network": percentiles(network),
            "clustering_and_voting": percentiles(clustering), "parts_found_mean": float(np.mean(parts))}, estimates


def throughput(checkpoint, fps: str, clouds, batch: int, repeats: int, config: InferConfig) -> dict:
    """Clouds per second at `batch` clouds a call: to host estimates, and (jax) left on the device."""
    predictor = load_predictor(checkpoint, fps=fps)
    picks = [clouds[i % len(clouds)] for i in range(batch)]
    points = np.stack([np.asarray(c, np.float32) for _, c, _ in picks])
    up = np.stack([np.asarray(u, np.float64) for _, _, u in picks])
    _, compile_s = timed(lambda: predict_batch(points, predictor, config, up=up))
    seconds = [timed(lambda: predict_batch(points, predictor, config, up=up))[1] for _ in range(repeats)]
    row = {"fps": fps, "clusterer": config.clusterer, "batch": batch, "compile_and_first_call_s": compile_s,
           "to_host_estimates": percentiles(seconds),
           "to_host_clouds_per_s": float(batch / np.median(seconds))}
    if config.clusterer == "jax":
        run = lambda: jax.block_until_ready(predictor.estimate(points, config, up=up))
        run()
        on_device = [timed(run)[1] for _ in range(repeats)]
        row["on_device"] = percentiles(on_device)
        row["on_device_clouds_per_s"] = float(batch / np.median(on_device))
    return row


def markdown(report: dict) -> str:
    lines = [f"# Cloud-to-model latency ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ", f"Commit `{report['commit']}`, checkpoint `{report['checkpoint']}`, "
             f"{report['clouds']} clouds of {report['num_points']} points ({', '.join(report['cloud_kinds'])}); "
             + ("infer config: the default `InferConfig` without the HDBSCAN split (the device path has none, so "
                "both rows cluster alike), `clusterer` set per row." if report.get("split", "none") == "none" else
                "infer config: the `gpu` preset's (`infer.cluster.gpu_config`: the split of chained clusters with "
                "DBSCAN-made children, which both clusterers run), `clusterer` set per row."), "",
             "| FPS mode | clusterer | cloud -> model median (ms) | p90 (ms) | network median (ms) "
             "| clustering + voting median (ms) | p90 (ms) |", "|---|---|---|---|---|---|---|"]
    for row in report["modes"]:
        lines.append(f"| {row['fps']} | {row['clusterer']} | {row['cloud_to_model']['median_ms']:.1f} "
                     f"| {row['cloud_to_model']['p90_ms']:.1f} | {row['network']['median_ms']:.1f} "
                     f"| {row['clustering_and_voting']['median_ms']:.1f} "
                     f"| {row['clustering_and_voting']['p90_ms']:.1f} |")
    if report["throughput"]:
        lines += ["", "| FPS mode | clusterer | batch | to host estimates (clouds/s) | left on the device (clouds/s) |",
                  "|---|---|---|---|---|"]
        for row in report["throughput"]:
            device_rate = f"{row['on_device_clouds_per_s']:.0f}" if "on_device_clouds_per_s" in row else "-"
            lines.append(f"| {row['fps']} | {row['clusterer']} | {row['batch']} | {row['to_host_clouds_per_s']:.0f} "
                         f"| {device_rate} |")
    for fps, rows in report["agreement"].items():
        same = sum(row["same_parts"] for row in rows)
        diff = max((row["max_axis_origin_diff"] for row in rows), default=0.0)
        lines.append(f"\nAgreement ({fps} FPS): jax = sklearn (same parts, types and point sets) on {same} of "
                     f"{len(rows)} clouds; largest axis / origin difference {diff:.2e}.")
    lines += ["", "Goals: <= 50 ms cloud to model on one H100 (issue 5); <= 15 ms with the jax clusterer (issue 14)."]
    return "\n".join(lines) + "\n"


def row_config(clusterer: str, split: str = "none") -> InferConfig:
    """A row's clustering, the same for both clusterers so that they compare: the default without the host-only
    HDBSCAN split ("none"), or the gpu preset's split with DBSCAN-made children ("dbscan")."""
    if split == "dbscan":
        return dataclasses.replace(gpu_config(), clusterer=clusterer)
    return InferConfig(clusterer=clusterer, split_fraction=0.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--checkpoint", default=None, help="default: the shipped weights")
    parser.add_argument("--shared", default=None, help="folder of PartNet-Mobility objects to time as well")
    parser.add_argument("--modes", nargs="+", default=["exact", "fused"])
    parser.add_argument("--clusterers", nargs="+", default=["sklearn", "jax"], choices=["sklearn", "jax"])
    parser.add_argument("--objects", type=int, default=8)
    parser.add_argument("--repeats", type=int, default=10)
    parser.add_argument("--batch", type=int, default=32, help="clouds a call for the throughput rows (0: skip)")
    parser.add_argument("--backend", default="polytope", help="renderer of the clouds")
    parser.add_argument("--split", choices=["none", "dbscan"], default="none",
                        help="none: DBSCAN alone; dbscan: the gpu preset's split of chained clusters (both clusterers)")
    parser.add_argument("--quick", action="store_true", help="2 clouds, 2 repeats, exact FPS, batch 4 (CPU smoke run)")
    args = parser.parse_args()
    if args.quick:
        args.objects, args.repeats, args.modes, args.backend, args.batch = 2, 2, ["exact"], "native", min(args.batch, 4)

    predictor = load_predictor(args.checkpoint)
    clouds = clouds_to_time(predictor.net_config.num_points, args.objects, None if args.quick else args.shared,
                            args.backend)
    modes, rates, agreements = [], [], {}
    report = {"device": device_description(), "date": datetime.date.today().isoformat(), "commit": git_commit(),
              "checkpoint": predictor.source, "net": predictor.net_config.name,
              "num_points": predictor.net_config.num_points, "clouds": len(clouds),
              "cloud_kinds": sorted({label.split("/")[0] for label, _, _ in clouds}), "repeats": args.repeats,
              "infer_config": dataclasses.asdict(row_config("sklearn", args.split)), "split": args.split,
              "command": "python experiments/bench_latency.py " + " ".join(
                  f"--{k.replace('_', '-')} {v}" for k, v in vars(args).items()
                  if v not in (None, False) and k not in ("quick", "modes", "clusterers"))
              + " --modes " + " ".join(args.modes) + " --clusterers " + " ".join(args.clusterers),
              "modes": modes, "throughput": rates, "agreement": agreements}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def write(row: dict) -> None:  # after every row: a run cut off by a time limit keeps what it measured
        print(json.dumps(row), flush=True)
        (out / "latency.json").write_text(json.dumps(report, indent=1) + "\n")
        (out / "latency.md").write_text(markdown(report))

    for fps in args.modes:
        estimates = {}
        for clusterer in args.clusterers:
            config = row_config(clusterer, args.split)
            row, estimates[clusterer] = time_mode(args.checkpoint, fps, clouds, args.repeats, config)
            modes.append(row)
            write(row)
            if len(estimates) == 2:
                agreements[fps] = [dict(agreement(host, ours), cloud=label) for (label, _, _), host, ours in
                                   zip(clouds, estimates["sklearn"], estimates["jax"])]
                write({"agreement": fps})
        for clusterer in args.clusterers if args.batch else ():
            rates.append(throughput(args.checkpoint, fps, clouds, args.batch, args.repeats,
                                    row_config(clusterer, args.split)))
            write(rates[-1])
    print(markdown(report), flush=True)
    print(f"jax backend {jax.default_backend()}", flush=True)


if __name__ == "__main__":
    main()
