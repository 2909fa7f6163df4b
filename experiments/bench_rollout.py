"""Grasp-and-pull trials per second on a generated cabinet with the hand: native mujoco.rollout vs MJX.

    python experiments/bench_rollout.py --native-batches 64 256 --mjx-batches 256 1024 4096 --out experiments/results

One trial = grasp the first drawer's handle (the part geom furthest along its opening direction) and pull it 15 cm
along the true slide axis: `primitives.grasp_follow_release(..., release=False)` at the hand's control rate. Every
trial of a batch runs the same controls (the throughput does not depend on them). Native: `mujoco.rollout` with
`--nthread` threads (default: all cores). MJX: jit(vmap(scan(mjx.step))) on the default JAX device. Each figure is
the median of `--repeats` timed calls after a warm-up call (MJX compile time reported separately). Physics steps/s =
batch x control steps x substeps / time. `opened` = fraction of trials whose drawer opened >= 60 % of the pull.
Writes JSON (config, commit, device, date) and a markdown table; `--tag` names the files.

Every MJX batch size is its own compile (tens of seconds on a GPU, minutes on the 2-core CPU): within a 10-minute
command run one seed at a time (`--seeds 8`, then `--seeds 18 --tag ...`).
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import jax
import mujoco
import numpy as np

from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.procedural import generate
from gamma_jax.provenance import device_description, git_commit
from gamma_jax.sim import primitives
from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
from gamma_jax.sim.rollout import initial_state, make_rollout

REPO = Path(__file__).resolve().parents[1]
PULL, SPEED = 0.15, 0.2


def handle_trial(gscene, part: int, timing: primitives.Timing):
    """(hand qpos (8,), controls (T, 7)) grasping part `part`'s outermost geom and pulling along its axis."""
    model, data = gscene.model, mujoco.MjData(gscene.model)
    mujoco.mj_forward(model, data)
    joint = gscene.scene.part_joints[part]
    outward = data.xaxis[joint].copy()
    geoms = np.nonzero(gscene.scene.geom_part == part + 1)[0]
    centres = np.array([data.geom_xpos[g] + data.geom_xmat[g].reshape(3, 3) @ model.geom_aabb[g, :3] for g in geoms])
    best = int(np.argmax(centres @ outward))
    g, centre = geoms[best], centres[best]
    frame, half = data.geom_xmat[g].reshape(3, 3), model.geom_aabb[g, 3:]
    approach = -outward
    across = [k for k in range(3) if abs(frame[:, k] @ approach) < 0.5]
    k = min(across, key=lambda i: half[i])
    closing = frame[:, k]
    rotation = np.stack([closing, np.cross(approach, closing), approach], axis=1)
    width = float(min(2 * half[k], gscene.config.max_opening - 0.01))
    path = np.asarray(primitives.linear_path(centre, outward, PULL, 8))
    steps = timing.steps(PULL / SPEED, gscene.config)
    ctrl = primitives.grasp_follow_release(centre, rotation, width, path, np.broadcast_to(rotation, (8, 3, 3)),
                                           gscene.config, steps, timing, release=False)
    hand = primitives.start_qpos(centre, rotation, width, gscene.config, timing)
    return np.asarray(hand), np.asarray(ctrl)


def first_drawer(gscene) -> int:
    for k, kind in enumerate(gscene.scene.part_type):
        if int(kind) == 2:
            return k
    raise ValueError(f"{gscene.scene.source}: no drawer")


def time_engine(gscene, engine_name: str, batch: int, hand, ctrl, repeats: int, nthread: int | None) -> dict:
    qpos, qvel = initial_state(gscene, np.tile(hand, (batch, 1)), part_values=np.zeros(gscene.scene.num_parts))
    options = {"nthread": nthread} if engine_name == "native" else {}
    engine = make_rollout(gscene, engine_name, **options)
    part = first_drawer(gscene)
    try:
        start = time.perf_counter()
        jax.block_until_ready(engine(qpos, qvel, ctrl))
        first = time.perf_counter() - start
        times = []
        for _ in range(repeats):
            start = time.perf_counter()
            traj = jax.block_until_ready(engine(qpos, qvel, ctrl))
            times.append(time.perf_counter() - start)
    finally:
        engine.close()
    median = statistics.median(times)
    physics = batch * len(ctrl) * gscene.config.control_substeps
    opened = np.asarray(traj.part_values)[:, -1, part] >= 0.6 * PULL
    return {"engine": engine_name, "batch": batch, "nthread": nthread if engine_name == "native" else None,
            "median_s": median, "trials_per_s": batch / median, "physics_steps_per_s": physics / median,
            "first_call_s": first, "opened": float(opened.mean())}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seeds", nargs="+", type=int, default=[8, 18],
                        help="procedural cabinet seeds (8: boxes only; 18: with convex hull meshes)")
    parser.add_argument("--engines", nargs="+", default=["native", "mjx"], choices=["native", "mjx"])
    parser.add_argument("--native-batches", nargs="+", type=int, default=[64, 256])
    parser.add_argument("--mjx-batches", nargs="+", type=int, default=[256, 1024, 4096])
    parser.add_argument("--nthread", type=int, default=os.cpu_count())
    parser.add_argument("--config", choices=["cpu", "gpu"], default=None,
                        help="GripperConfig preset (default: cpu for native, gpu for mjx)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", default=str(REPO / "experiments" / "results"))
    parser.add_argument("--tag", default="")
    args = parser.parse_args()

    timing = primitives.Timing()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for seed in args.seeds:
            obj = generate("cabinet", seed)
            xml = convert(obj, Path(tmp) / obj.name).xml_path
            for engine_name in args.engines:
                preset = args.config or ("cpu" if engine_name == "native" else "gpu")
                config = getattr(GripperConfig, preset)()
                gscene = build_gripper_scene(xml, config)
                hand, ctrl = handle_trial(gscene, first_drawer(gscene), timing)
                model = gscene.model
                hand_geoms = sum(mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g).startswith("gripper_")
                                 for g in range(model.ngeom))
                stats = {"object": obj.name, "object_geoms": int(gscene.scene.object_geom.sum()),
                         "mesh_geoms": int(sum(model.geom_type[g] == int(mujoco.mjtGeom.mjGEOM_MESH)
                                               for g in np.nonzero(gscene.scene.object_geom)[0])),
                         "hand_geoms": int(hand_geoms), "preset": preset, "control_steps": len(ctrl),
                         "substeps": config.control_substeps, "timestep": config.timestep,
                         "iterations": config.iterations}
                batches = args.native_batches if engine_name == "native" else args.mjx_batches
                for batch in batches:
                    result = time_engine(gscene, engine_name, batch, hand, ctrl, args.repeats, args.nthread)
                    rows.append({**stats, **result})
                    print(json.dumps(rows[-1]), flush=True)
    write(args, rows, timing)


def write(args, rows: list[dict], timing: primitives.Timing) -> None:
    device = device_description()
    record = {"benchmark": "grasp-and-pull trials per second", "pull_m": PULL, "speed_m_s": SPEED,
              "timing": dataclasses.asdict(timing), "repeats": args.repeats, "device": device,
              "cpu_count": os.cpu_count(), "host": platform.processor() or platform.machine(), "commit": git_commit(),
              "date": datetime.date.today().isoformat(), "jax": jax.__version__, "mujoco": mujoco.__version__,
              "command": " ".join(["python", "experiments/bench_rollout.py", *sys.argv[1:]]), "rows": rows}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = "bench_rollout" + (f"_{args.tag}" if args.tag else "")
    (out / f"{stem}.json").write_text(json.dumps(record, indent=1))
    lines = ["# Grasp-and-pull trials per second (hand + generated cabinet)", "",
             f"Device: {device}, {os.cpu_count()} CPU cores; date {record['date']}; commit {record['commit']}; "
             f"median of {args.repeats} calls after a warm-up call.", "", f"Command: `{record['command']}`", "",
             "| object | object geoms (meshes) | engine | preset | batch | threads | control steps x substeps | "
             "trials/s | physics steps/s | first call s | opened |",
             "|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r['object']} | {r['object_geoms']} ({r['mesh_geoms']}) | {r['engine']} | {r['preset']} | "
                     f"{r['batch']} | {r['nthread'] or '-'} | {r['control_steps']} x {r['substeps']} | "
                     f"{r['trials_per_s']:.1f} | {r['physics_steps_per_s']:.0f} | {r['first_call_s']:.1f} | "
                     f"{100 * r['opened']:.0f} % |")
    (out / f"{stem}.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
