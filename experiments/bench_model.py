"""Articulation network speed: train step, single-cloud inference, and the sampling ops, per FPS mode.

    python experiments/bench_model.py --out experiments/results          # full sizes (meant for one H100)
    python experiments/bench_model.py --quick --out /tmp/bench_model      # CPU smoke run, tiny sizes

(1) train step: B = 16, N = 10000, default config, forward + backward + optax Adam update, jitted, samples/s;
(2) single-cloud inference, N = 10000, ms; (3) FPS 10000 -> 1024 and the first level's ball query (1024 centres,
radii 0.05 / 0.1, 16 / 32 samples) alone for B = 1 and B = 16, per FPS mode and ball-query method, with index
agreement between the implementations. Every figure is the median of `--repeats` timed calls after warm-up
(compile time reported separately). Writes bench_model.json and bench_model.md (device, date, commit, configs).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import platform
import statistics
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import optax

from gamma_jax.model import sampling
from gamma_jax.configs import to_dict
from gamma_jax.model.config import FPS_MODES, cpu_config, default_config
from gamma_jax.model.losses import ArticulationTargets, articulation_loss
from gamma_jax.model.network import ArticulationNet, count_parameters, forward
from gamma_jax.provenance import git_commit

REPO = Path(__file__).resolve().parents[1]


def box_surface_clouds(key, batch: int, num_points: int):
    """Points on the faces of random boxes inside [-0.5, 0.5]^3: surface-like clouds for realistic neighbourhoods."""
    k_size, k_face, k_uv = jax.random.split(key, 3)
    half = jax.random.uniform(k_size, (batch, 1, 3), minval=0.2, maxval=0.5)
    face = jax.random.randint(k_face, (batch, num_points), 0, 6)
    uv = jax.random.uniform(k_uv, (batch, num_points, 3), minval=-1.0, maxval=1.0)
    axis = face // 2
    sign = jnp.where(face % 2 == 0, -1.0, 1.0)
    uv = jnp.where(jax.nn.one_hot(axis, 3, dtype=bool), sign[..., None], uv)
    return (uv * half).astype(jnp.float32)


def time_call(fn, *args, repeats: int, state_in_out: bool = False):
    """(median seconds, compile + first call seconds). With state_in_out, fn returns its next first argument."""
    start = time.perf_counter()
    out = jax.block_until_ready(fn(*args))
    first = time.perf_counter() - start
    if state_in_out:
        args = (out[0], *args[1:])
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        out = jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
        if state_in_out:
            args = (out[0], *args[1:])
    return statistics.median(times), first


def random_targets(key, batch: int, num_points: int):
    k_cls, k_vec = jax.random.split(key)
    vectors = jax.random.normal(k_vec, (3, batch, num_points, 3)) * 0.2
    direction = vectors[2] / jnp.linalg.norm(vectors[2], axis=-1, keepdims=True)
    return ArticulationTargets(cls=jax.random.randint(k_cls, (batch, num_points), 0, 3), offset=vectors[0],
                               projection=vectors[1], direction=direction)


def bench_train(config, batch: int, num_points: int, repeats: int) -> dict:
    net = ArticulationNet(config)
    clouds = box_surface_clouds(jax.random.key(1), batch, num_points)
    variables = jax.jit(lambda k: net.init({"params": k}, clouds[:1], train=False))(jax.random.key(0))
    targets = random_targets(jax.random.key(2), batch, num_points)
    optimizer = optax.adam(1e-3)

    def step(state, points, targets):
        params, batch_stats, opt_state, key = state
        key, dropout_key = jax.random.split(key)

        def loss_fn(p):
            out, new_stats = forward(config, {"params": p, "batch_stats": batch_stats}, points, train=True,
                                     dropout_key=dropout_key)
            loss, metrics = articulation_loss(out, targets)
            return loss, new_stats

        (loss, new_stats), grads = jax.value_and_grad(loss_fn, has_aux=True)(params)
        updates, opt_state = optimizer.update(grads, opt_state, params)
        return (optax.apply_updates(params, updates), new_stats, opt_state, key), loss

    state = (variables["params"], variables["batch_stats"], optimizer.init(variables["params"]), jax.random.key(3))
    step = jax.jit(step, donate_argnums=0)
    median, first = time_call(step, state, clouds, targets, repeats=repeats, state_in_out=True)
    return {"batch": batch, "num_points": num_points, "median_ms": 1e3 * median, "samples_per_s": batch / median,
            "compile_and_first_s": first, "params": count_parameters(variables["params"])}


def bench_inference(config, num_points: int, repeats: int) -> dict:
    net = ArticulationNet(config)
    cloud = box_surface_clouds(jax.random.key(4), 1, num_points)
    variables = jax.jit(lambda k: net.init({"params": k}, cloud, train=False))(jax.random.key(0))
    infer = jax.jit(lambda v, x: net.apply(v, x, train=False))
    median, first = time_call(infer, variables, cloud, repeats=repeats)
    return {"num_points": num_points, "median_ms": 1e3 * median, "compile_and_first_s": first}


def bench_sampling(num_points: int, level, batches, repeats: int, variants: bool) -> list[dict]:
    rows = []
    for batch in batches:
        clouds = box_surface_clouds(jax.random.key(5), batch, num_points)
        exact = None
        fps_cases = [(mode, {"mode": mode}) for mode in FPS_MODES]
        if variants:
            fps_cases += [(f"exact unroll={u}", {"mode": "exact", "unroll": u}) for u in (1, 32)]
        for label, kwargs in fps_cases:
            fn = jax.jit(lambda x, kw=kwargs: sampling.farthest_point_sample(x, level.num_centroids, **kw))
            try:
                median, first = time_call(fn, clouds, repeats=repeats)
            except Exception as err:  # noqa: BLE001 - a failing variant is a result, not the end of the run
                print(f"fps {label} B={batch} failed: {type(err).__name__}: {str(err)[:2000]}", flush=True)
                continue
            index = np.asarray(fn(clouds))
            exact = index if label == "exact" else exact
            rows.append({"op": "fps", "variant": label, "batch": batch, "num_points": num_points,
                         "samples": level.num_centroids, "median_ms": 1e3 * median, "compile_and_first_s": first,
                         "same_as_exact": float(np.mean(index == exact))})
        if variants and jax.default_backend() == "gpu":
            for warps, use_argmax in ((8, True), (16, True), (32, True), (16, False), (32, False)):
                fn = jax.jit(lambda x, w=warps, a=use_argmax: sampling.fps_fused(x, level.num_centroids,
                                                                                 num_warps=w, use_argmax=a))
                try:
                    median, first = time_call(fn, clouds, repeats=repeats)
                except Exception as err:  # noqa: BLE001
                    print(f"fused num_warps={warps} argmax={use_argmax} failed: {type(err).__name__}: "
                          f"{str(err)[:300]}", flush=True)
                    continue
                rows.append({"op": "fps", "variant": f"fused num_warps={warps} argmax={use_argmax}", "batch": batch,
                             "num_points": num_points, "samples": level.num_centroids, "median_ms": 1e3 * median,
                             "compile_and_first_s": first,
                             "same_as_exact": float(np.mean(np.asarray(fn(clouds)) == exact))})
        centres = sampling.gather_points(clouds, jnp.asarray(exact))
        reference = None
        for method in sampling.BALL_QUERY_METHODS:
            fn = jax.jit(lambda x, c, m=method: sampling.ball_query(x, c, tuple(level.radii),
                                                                    tuple(level.num_samples), method=m))
            median, first = time_call(fn, clouds, centres, repeats=repeats)
            groups = [np.asarray(g) for g in fn(clouds, centres)]
            reference = groups if reference is None else reference
            same = float(np.mean([np.mean(g == r) for g, r in zip(groups, reference)]))
            rows.append({"op": "ball_query", "variant": method, "batch": batch, "num_points": num_points,
                         "samples": f"{level.num_centroids} x {list(level.num_samples)}", "median_ms": 1e3 * median,
                         "compile_and_first_s": first, "same_as_exact": same})
        coarse = centres[:, : level.num_centroids]
        for method in ("top_k", "argmin"):
            fn = jax.jit(lambda q, c, m=method: sampling.three_nn(q, c, method=m))
            median, first = time_call(fn, clouds, coarse, repeats=repeats)
            rows.append({"op": "three_nn", "variant": method, "batch": batch, "num_points": num_points,
                         "samples": f"3 of {level.num_centroids}", "median_ms": 1e3 * median,
                         "compile_and_first_s": first, "same_as_exact": float(np.mean(
                             np.asarray(fn(clouds, coarse)[1]) == np.asarray(sampling.three_nn(
                                 clouds, coarse, method="top_k")[1])))})
    return rows


def markdown(report: dict) -> str:
    lines = [f"# Articulation network benchmark ({report['date']})", "",
             f"device: {report['device']} ({report['platform']}), jax {report['jax']}, commit {report['commit']}",
             "", f"Command: `{report.get('command', 'python experiments/bench_model.py')}`",
             "", "| fps mode | train samples/s (B={b}, N={n}) | train step ms | inference ms (N={n}) | compile s |"
             .format(b=report["train_batch"], n=report["num_points"]), "|---|---|---|---|---|"]
    for mode, row in report["network"].items():
        lines.append(f"| {mode} | {row['train']['samples_per_s']:.1f} | {row['train']['median_ms']:.1f} | "
                     f"{row['inference']['median_ms']:.2f} | "
                     f"{row['train']['compile_and_first_s']:.0f} + {row['inference']['compile_and_first_s']:.0f} |")
    lines += ["", "| op | variant | B | N | samples | ms (median) | same as reference |", "|---|---|---|---|---|---|---|"]
    for row in report["sampling"]:
        lines.append(f"| {row['op']} | {row['variant']} | {row['batch']} | {row['num_points']} | {row['samples']} | "
                     f"{row['median_ms']:.3f} | {row['same_as_exact']:.4f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", type=Path, default=REPO / "experiments" / "results")
    parser.add_argument("--quick", action="store_true", help="tiny sizes for a CPU smoke run")
    parser.add_argument("--modes", nargs="+", default=["fused", "exact"], choices=FPS_MODES,
                        help="fps modes for the network timings (each costs about a minute of compiling on a GPU; "
                             "the sampling section always times every mode)")
    parser.add_argument("--repeats", type=int, default=None)
    parser.add_argument("--no-variants", action="store_true", help="skip the extra FPS unroll / num_warps variants")
    args = parser.parse_args()

    if args.quick:
        base, batch, num_points, repeats, batches = cpu_config(), 2, 512, args.repeats or 2, (1, 2)
        base = dataclasses.replace(base, num_points=num_points)
        modes = args.modes if args.modes != ["fused", "exact"] else ["exact"]
    else:
        base, batch, num_points, repeats, batches = default_config(), 16, 10000, args.repeats or 10, (1, 16)
        modes = args.modes
    started = time.perf_counter()
    device = jax.devices()[0]
    report = {"date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
              "device": device.device_kind, "platform": device.platform, "jax": jax.__version__,
              "python": platform.python_version(), "commit": git_commit(), "quick": args.quick,
              "train_batch": batch, "num_points": num_points, "repeats": repeats,
              "matmul_precision": str(jax.config.jax_default_matmul_precision),
              "command": "python " + " ".join(["experiments/bench_model.py", *sys.argv[1:]]), "network": {}, "sampling": []}
    args.out.mkdir(parents=True, exist_ok=True)

    def save():
        report["total_s"] = time.perf_counter() - started
        (args.out / "bench_model.json").write_text(json.dumps(report, indent=2))
        (args.out / "bench_model.md").write_text(markdown(report))

    report["sampling"] = bench_sampling(num_points, base.sa_levels[0], batches, repeats, not args.no_variants)
    save()
    print(f"[{time.perf_counter() - started:6.1f}s] sampling done", flush=True)
    for mode in modes:
        config = dataclasses.replace(base, fps=mode)
        try:
            train = bench_train(config, batch, num_points, repeats)
            infer = bench_inference(config, num_points, repeats)
        except Exception as err:  # noqa: BLE001
            print(f"network fps={mode} failed: {type(err).__name__}: {str(err)[:2000]}", flush=True)
            continue
        report["network"][mode] = {"config": to_dict(config), "train": train, "inference": infer}
        save()
        print(f"[{time.perf_counter() - started:6.1f}s] fps={mode}: train {train['samples_per_s']:.1f} samples/s "
              f"({train['median_ms']:.1f} ms/step), inference {infer['median_ms']:.2f} ms", flush=True)
    save()
    print(markdown(report))
    print(f"total {report['total_s']:.0f} s; wrote {args.out / 'bench_model.json'} and bench_model.md")


if __name__ == "__main__":
    main()
