"""Dataset generation: split objects -> MJCF -> scene -> labelled clouds -> one shard per object. Resumable.

Killed and restarted, `generate_split` verifies the shards already written (a truncated or corrupt one is reported,
removed and made again) and renders only what is missing; finished shards are never rewritten. Shards are written
atomically, so a kill mid-write leaves at most a `.tmp` file, which is discarded.
"""

from __future__ import annotations

import json
import os
import sys
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.configs import ConfigError, from_dict, to_dict
from gamma_jax.data.config import DataConfig
from gamma_jax.data.shards import ShardError, cloud_arrays, read_shard, write_shard
from gamma_jax.data.splits import ObjectSpec, split_objects, split_record
from gamma_jax.provenance import device_description, git_commit
from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.types import ArticulatedObject
from gamma_jax.sim.render import RenderConfig, RenderError, make_renderer
from gamma_jax.sim.scene import Scene, build_scene, check_states, sample_states


def object_key(seed: int) -> jax.Array:
    """A JAX key derived from an object's (64-bit) seed."""
    return jax.random.key(int(np.random.SeedSequence(int(seed)).generate_state(1, np.uint32)[0]))


def render_scene(scene: Scene, key: jax.Array, states: int, views: int, render: RenderConfig,
                 joint_states: np.ndarray | None = None, closed_fraction: float = 0.0,
                 closed_span: float = 0.1) -> dict[str, np.ndarray]:
    """`states` joint states (uniform in the limits with `sample_states`' share of nearly closed joints, or the
    given `joint_states`) x `views` cameras each."""
    if joint_states is None:
        k_states = jax.random.split(key)[0]
        joint_states = np.asarray(sample_states(k_states, scene, states, closed_fraction, closed_span))
    per_sample = np.repeat(np.asarray(joint_states), views, axis=0)
    return render_samples(scene, view_keys(key, per_sample.shape[0]), per_sample, render)


def view_keys(key: jax.Array, samples: int) -> jax.Array:
    """The per-sample camera keys `render_scene(scene, key, ...)` draws for `samples` samples, so that a batch of
    one-cloud renders (one key each) can run as one `render_samples` call and give the same clouds."""
    return jax.random.split(jax.random.split(key)[1], samples)


def render_samples(scene: Scene, keys: jax.Array, joint_states: np.ndarray,
                   render: RenderConfig) -> dict[str, np.ndarray]:
    """One labelled view per (camera key, joint state) pair, in one renderer call: keys (B,), joint_states (B, nq)."""
    check_states(scene, joint_states)
    joint_states = np.asarray(joint_states, np.float32)
    if len(keys) != len(joint_states):
        raise ValueError(f"render_samples: {len(keys)} keys for {len(joint_states)} joint states")
    clouds = make_renderer(scene, render)(keys, jnp.asarray(joint_states))
    arrays = cloud_arrays(clouds)
    empty = np.nonzero(arrays["num_hits"] == 0)[0]
    if empty.size:
        raise RenderError(f"{scene.source}: sample {int(empty[0])}: every ray missed the object")
    return arrays


def render_object(obj: ArticulatedObject, work_dir: Path, key: jax.Array, states: int, views: int,
                  render: RenderConfig, *, cache_dir=None) -> tuple[dict[str, np.ndarray], Scene]:
    """Convert `obj` into `work_dir` and render its labelled clouds."""
    result = convert(obj, work_dir, cache_dir=cache_dir)
    scene = build_scene(result.xml_path)
    return render_scene(scene, key, states, views, render), scene


def shard_path(out_dir: Path, spec: ObjectSpec) -> Path:
    return out_dir / f"shard_{spec.index:05d}.npz"


def generate_split(config: DataConfig, split: str, out_dir: str | os.PathLike, *, limit: int | None = None,
                   cache_dir=None, progress: bool = True, workers: int | None = None) -> dict:
    """Write the shards of `split` under `out_dir` (resuming), a `manifest.json`, and return a report dict;
    `workers` processes build the MJCF models ahead of the renderer (gamma_jax.data.prepare)."""
    from tqdm import tqdm

    from gamma_jax.data.prepare import converted_objects

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob("*.tmp"):
        stale.unlink()
    objects = split_objects(config, split)[:limit]
    _write_manifest(config, split, out_dir)
    todo, repaired = [], []
    for spec in objects:
        path = shard_path(out_dir, spec)
        if path.exists():
            try:
                read_shard(path)
                continue
            except ShardError as error:
                print(f"gamma-jax data: {error}; rendering it again", file=sys.stderr)
                path.unlink()
                repaired.append(path.name)
        todo.append(spec)
    clouds, start = 0, time.perf_counter()
    converted = converted_objects(todo, [out_dir / "mjcf" / spec.name for spec in todo], cache_dir=cache_dir,
                                  workers=workers)
    bar = tqdm(converted, total=len(todo), desc=f"{split}", unit="obj", disable=not progress, dynamic_ncols=True)
    for spec, xml_path in bar:
        scene = build_scene(xml_path)
        arrays = render_scene(scene, object_key(spec.seed), config.states, config.views, config.render,
                              closed_fraction=config.closed_fraction, closed_span=config.closed_span)
        meta = {"object": spec.name, "category": spec.category, "split": split, "source": "procedural",
                "seed": np.int64(spec.seed), "diagonal": np.float64(2 * scene.radius)}
        write_shard(shard_path(out_dir, spec), arrays, meta)
        clouds += arrays["points"].shape[0]
        bar.set_postfix(clouds_per_s=f"{clouds / (time.perf_counter() - start):.1f}")
    return {"split": split, "objects": len(objects), "rendered": len(todo), "skipped": len(objects) - len(todo),
            "repaired": repaired, "clouds": clouds, "seconds": time.perf_counter() - start}


def _filled(config: dict | None) -> dict | None:
    """A manifest's data config with the fields added since it was written at their defaults (a folder rendered
    before DataConfig.object_variety existed still matches its config); None when it is no DataConfig."""
    try:
        return to_dict(from_dict(DataConfig, config))
    except (ConfigError, TypeError, ValueError):
        return None


def _write_manifest(config: DataConfig, split: str, out_dir: Path) -> None:
    manifest = {
        "config": to_dict(config), "split": split, "seed": config.seed,
        "objects": split_record(config)[split], "commit": git_commit(), "device": device_description(),
    }
    path = out_dir / "manifest.json"
    if path.exists():
        old = json.loads(path.read_text())
        if _filled(old.get("config")) != manifest["config"] or old.get("split") != split:
            raise ValueError(f"{path}: this folder holds another config or split; use a fresh --out")
        return
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(manifest, indent=1))
    os.replace(tmp, path)
