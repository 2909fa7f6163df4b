"""Clouds rendered on the accelerator straight into memory: a split's dataset without the disk round trip.

`render_pool` makes the same samples as `generate_split` (same objects, seeds, joint states, cameras and points, so
the same arrays as the shards hold) but stacks them in host memory for training to draw batches from. The polytope
renderer compiles once for all objects of similar padded size, so a GPU renders a whole split in a few minutes; on
a CPU this is the same as writing and reading shards, minus the files.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from gamma_jax.data.config import DataConfig
from gamma_jax.data.generate import object_key, render_scene
from gamma_jax.data.prepare import converted_objects
from gamma_jax.data.shards import CLOUD_KEYS
from gamma_jax.data.splits import split_objects
from gamma_jax.sim.scene import build_scene

PART_KEYS = ("part_type", "part_axis", "part_origin", "part_axis_world", "part_origin_world", "part_range",
             "part_state")


def render_pool(config: DataConfig, split: str, *, limit: int | None = None, work_dir: str | Path | None = None,
                cache_dir=None, progress: bool = True, workers: int | None = None) -> dict[str, np.ndarray]:
    """Every sample of `split` (the first `limit` objects) as stacked arrays under the shard keys, plus per-sample
    `category`, `object`, `split` (str) and `diagonal` (f8). Per-part arrays are padded to the split's largest part
    count with part_type 0 (and NaN ranges); `qpos` to the largest joint count with zeros. `workers` processes
    build the MJCF models ahead of the renderer (gamma_jax.data.prepare; None: by the machine's CPUs)."""
    from tqdm import tqdm

    specs = split_objects(config, split)[:limit]
    if not specs:
        raise ValueError(f"split {split!r} of config {config.name!r} has no objects (limit={limit})")
    per_object, start = [], time.perf_counter()
    with tempfile.TemporaryDirectory() as scratch:
        root = Path(work_dir) if work_dir is not None else Path(scratch)
        converted = converted_objects(specs, [root / spec.name for spec in specs], cache_dir=cache_dir,
                                      workers=workers)
        bar = tqdm(converted, total=len(specs), desc=f"render {split}", unit="obj", disable=not progress,
                   dynamic_ncols=True)
        for spec, xml_path in bar:
            scene = build_scene(xml_path)
            arrays = render_scene(scene, object_key(spec.seed), config.states, config.views, config.render,
                                  closed_fraction=config.closed_fraction, closed_span=config.closed_span)
            samples = arrays["points"].shape[0]
            arrays.update(category=np.full(samples, spec.category), object=np.full(samples, spec.name),
                          split=np.full(samples, split), diagonal=np.full(samples, 2 * scene.radius))
            per_object.append(arrays)
            done = sum(a["points"].shape[0] for a in per_object)
            bar.set_postfix(clouds_per_s=f"{done / (time.perf_counter() - start):.1f}")
    return stack_samples(per_object)


def stack_samples(per_object: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    """Concatenate per-object sample arrays, padding the part and joint axes to the largest object's."""
    parts = max(a["part_type"].shape[1] for a in per_object)
    joints = max(a["qpos"].shape[1] for a in per_object)
    fills = {"part_range": np.nan}
    out = {}
    for key in per_object[0]:
        chunks = []
        for arrays in per_object:
            value = arrays[key]
            width = parts if key in PART_KEYS else joints if key == "qpos" else None
            if width is not None and value.shape[1] < width:
                pad = np.full((value.shape[0], width - value.shape[1]) + value.shape[2:], fills.get(key, 0),
                              value.dtype)
                value = np.concatenate([value, pad], axis=1)
            chunks.append(value)
        out[key] = np.concatenate(chunks)
    missing = [key for key in CLOUD_KEYS if key not in out]
    if missing:
        raise KeyError(f"rendered samples lack keys {missing}")
    return out
