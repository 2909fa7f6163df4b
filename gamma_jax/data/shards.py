"""Shards: one object's labelled clouds as one compressed `.npz` (no pickles), written atomically, verified on read.

Keys (M samples, N points, K movable parts, nq joint values):
  points (M,N,3) f32 camera frame; cls, instance (M,N) i8; offset, projection, direction (M,N,3) f32;
  camera_position (M,3), camera_rotation (M,3,3) world-from-camera; qpos (M,nq); part_type (M,K) i8;
  part_axis, part_origin (M,K,3) camera frame; part_axis_world, part_origin_world (M,K,3); part_range (M,K,2);
  part_state (M,K); num_hits (M,); object metadata: object, category, split, source (str), seed (i8),
  diagonal (f8, the object's bounding-box diagonal at rest, for the paper's length convention).
"""

from __future__ import annotations

import os
import zipfile
from pathlib import Path

import numpy as np

from gamma_jax.sim.render import Cloud

CLOUD_KEYS = ("points", "cls", "instance", "offset", "projection", "direction", "camera_position",
              "camera_rotation", "qpos", "part_type", "part_axis", "part_origin", "part_axis_world",
              "part_origin_world", "part_range", "part_state", "num_hits")
META_KEYS = ("object", "category", "split", "source", "seed", "diagonal")


class ShardError(ValueError):
    """A shard file that is missing keys, truncated or corrupt; names the file."""


def cloud_arrays(cloud: Cloud) -> dict[str, np.ndarray]:
    """Numpy arrays of a (batched) Cloud under the shard keys."""
    labels = cloud.labels
    arrays = {
        "points": cloud.points, "cls": labels.cls, "instance": labels.instance, "offset": labels.offset,
        "projection": labels.projection, "direction": labels.direction,
        "camera_position": cloud.camera_position, "camera_rotation": cloud.camera_rotation, "qpos": cloud.qpos,
        "part_type": cloud.part_type, "part_axis": cloud.part_axis, "part_origin": cloud.part_origin,
        "part_axis_world": cloud.part_axis_world, "part_origin_world": cloud.part_origin_world,
        "part_range": cloud.part_range, "part_state": cloud.part_state, "num_hits": cloud.num_hits,
    }
    out = {k: np.asarray(v) for k, v in arrays.items()}
    for key in ("cls", "instance", "part_type"):
        out[key] = out[key].astype(np.int8)
    return out


def write_shard(path: str | os.PathLike, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Write arrays + metadata to `path` atomically (a temp file renamed into place)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    payload = dict(arrays)
    for key in META_KEYS:
        payload[key] = np.asarray(meta[key])
    with open(tmp, "wb") as handle:
        np.savez_compressed(handle, **payload)
        handle.flush()
        os.fsync(handle.fileno())
    os.replace(tmp, path)
    return path


def read_shard(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """Load and verify one shard; raises ShardError naming the file when it is truncated, corrupt or incomplete."""
    path = Path(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as error:
        raise ShardError(f"{path}: unreadable shard ({type(error).__name__}: {error})") from None
    missing = [k for k in CLOUD_KEYS + META_KEYS if k not in arrays]
    if missing:
        raise ShardError(f"{path}: shard lacks keys {missing}")
    m, n = arrays["points"].shape[:2]
    for key in ("cls", "instance", "offset", "projection", "direction"):
        if arrays[key].shape[:2] != (m, n):
            raise ShardError(f"{path}: {key} has shape {arrays[key].shape}, points {arrays['points'].shape}")
    if not np.isfinite(arrays["points"]).all():
        raise ShardError(f"{path}: points contain NaN or inf")
    return arrays
