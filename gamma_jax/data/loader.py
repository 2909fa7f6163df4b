"""Training data on the host: shards (or in-memory arrays) stacked into `ArticulationData`, deterministic batches.

`load_dataset` takes a directory of `shard_*.npz` files (`gamma_jax.data.generate`) or a dict of stacked arrays
with the shard keys (`gamma_jax.data.online` renders those straight into memory) and keeps what training needs:
the arrays of a `Sample` (points and their labels, `sample.ARRAY_KEYS`), plus per-sample category and object
indices. Batches are `Sample`s drawn from a permutation seeded by (seed, epoch) alone, so a run resumed mid-epoch
sees exactly the batches it would have seen. Normalisation (the authors' bbox frame) happens on the device, in
`normalize_batch`.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path
from typing import Iterator, Mapping

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.data.normalize import normalize_cloud, normalize_lengths
from gamma_jax.data.sample import ARRAY_KEYS, Sample
from gamma_jax.data.shards import ShardError, read_shard
from gamma_jax.objects.types import ALL_CATEGORIES

CAMERA_KEY = "camera_rotation"  # (S, 3, 3) world-from-camera, kept when the source has it (for the input frame)
DTYPES = {"points": np.float32, "cls": np.int8, "instance": np.int8, "offset": np.float32,
          "projection": np.float32, "direction": np.float32}


@dataclasses.dataclass(frozen=True, eq=False)
class ArticulationData:
    """S labelled clouds of N points as stacked host arrays under the shard keys: a Sample's (S, N, ...) plus
    `category`, `object` (S,) int32 indices into `categories` / `objects`."""

    arrays: dict[str, np.ndarray]
    categories: tuple[str, ...]
    objects: tuple[str, ...]
    source: str

    @property
    def num_samples(self) -> int:
        return int(self.arrays["points"].shape[0])

    @property
    def num_points(self) -> int:
        return int(self.arrays["points"].shape[1])


def load_dataset(source: str | os.PathLike | Mapping[str, np.ndarray]) -> ArticulationData:
    """A shard directory or an in-memory dict of stacked arrays (shard keys) -> ArticulationData."""
    if isinstance(source, Mapping):
        return from_arrays(source)
    return load_shard_dir(source)


def load_shard_dir(directory: str | os.PathLike) -> ArticulationData:
    """Stack every `shard_*.npz` of `directory`; ShardError names the file that is corrupt or has another N."""
    directory = Path(directory)
    paths = sorted(directory.glob("shard_*.npz"))
    if not paths:
        raise FileNotFoundError(f"{directory}: no shard_*.npz files (generate them with `gamma-jax data generate`)")
    parts, objects, categories = [], [], []
    for path in paths:
        shard = read_shard(path)
        if parts and shard["points"].shape[1:] != parts[0]["points"].shape[1:]:
            raise ShardError(f"{path}: clouds of {shard['points'].shape[1]} points, but {paths[0]} has "
                             f"{parts[0]['points'].shape[1]}; all shards of a dataset need the same N")
        parts.append({key: shard[key].astype(DTYPES[key]) for key in ARRAY_KEYS})
        if CAMERA_KEY in shard:
            parts[-1][CAMERA_KEY] = shard[CAMERA_KEY].astype(np.float32)
        samples = shard["points"].shape[0]
        objects += [str(shard["object"])] * samples
        categories += [str(shard["category"])] * samples
    keys = ARRAY_KEYS + ((CAMERA_KEY,) if all(CAMERA_KEY in p for p in parts) else ())
    arrays = {key: np.concatenate([p[key] for p in parts]) for key in keys}
    return _with_indices(arrays, categories, objects, str(directory))


def from_arrays(arrays: Mapping[str, np.ndarray], source: str = "memory") -> ArticulationData:
    """Stacked arrays (S, N, ...) under the shard keys; `category` / `object` may be per-sample (S,) strings, one
    string for all, or absent ('unknown')."""
    missing = [key for key in ARRAY_KEYS if key not in arrays]
    if missing:
        raise ValueError(f"{source}: arrays lack keys {missing}")
    stacked = {key: np.asarray(arrays[key]).astype(DTYPES[key], copy=False) for key in ARRAY_KEYS}
    samples, points = stacked["points"].shape[:2]
    for key in ARRAY_KEYS:
        if stacked[key].shape[:2] != (samples, points):
            raise ValueError(f"{source}: {key} has shape {stacked[key].shape}, points {stacked['points'].shape}")
    if not np.isfinite(stacked["points"]).all():
        raise ValueError(f"{source}: points contain NaN or inf")
    if CAMERA_KEY in arrays:
        stacked[CAMERA_KEY] = np.asarray(arrays[CAMERA_KEY], np.float32)
        if stacked[CAMERA_KEY].shape != (samples, 3, 3):
            raise ValueError(f"{source}: {CAMERA_KEY} has shape {stacked[CAMERA_KEY].shape}, expected ({samples}, 3, 3)")

    def names(key):
        value = np.asarray(arrays.get(key, "unknown"))
        return [str(v) for v in np.broadcast_to(value, (samples,))]

    return _with_indices(stacked, names("category"), names("object"), source)


def _with_indices(arrays, categories, objects, source) -> ArticulationData:
    # Known categories keep fixed indices, so train and validation sets agree; others follow, sorted.
    category_names = ALL_CATEGORIES + tuple(sorted(set(categories) - set(ALL_CATEGORIES)))
    object_names = tuple(dict.fromkeys(objects))
    lookup_c = {c: i for i, c in enumerate(category_names)}
    lookup_o = {o: i for i, o in enumerate(object_names)}
    arrays = dict(arrays)
    arrays["category"] = np.array([lookup_c[c] for c in categories], np.int32)
    arrays["object"] = np.array([lookup_o[o] for o in objects], np.int32)
    return ArticulationData(arrays, category_names, object_names, source)


def in_input_frame(data: ArticulationData, frame: str) -> ArticulationData:
    """The clouds and vector targets in the network's input frame ("camera" or "level", gamma_jax.data.frames);
    the camera rotations are used up here and dropped, so batches hold only per-point arrays."""
    from gamma_jax.data.frames import arrays_in_frame

    try:
        arrays = arrays_in_frame(data.arrays, frame)
    except ValueError as err:
        raise ValueError(f"{data.source}: {err}") from None
    arrays = {key: value for key, value in arrays.items() if key != CAMERA_KEY}
    return dataclasses.replace(data, arrays=arrays)


def steps_per_epoch(data: ArticulationData, batch_size: int) -> int:
    """Full batches per epoch (the last incomplete batch is dropped)."""
    steps = data.num_samples // batch_size
    if steps == 0:
        raise ValueError(f"{data.source}: {data.num_samples} samples is less than one batch of {batch_size}")
    return steps


def epoch_permutation(num_samples: int, seed: int, epoch: int) -> np.ndarray:
    return np.random.default_rng(np.random.SeedSequence([seed, epoch])).permutation(num_samples)


def epoch_batches(data: ArticulationData, batch_size: int, seed: int, epoch: int, start: int = 0) -> Iterator[Sample]:
    """Host batches (Samples of numpy arrays) of epoch `epoch` in the order fixed by (seed, epoch), from batch
    `start` on."""
    order = epoch_permutation(data.num_samples, seed, epoch)
    for step in range(start, steps_per_epoch(data, batch_size)):
        yield Sample.from_arrays(data.arrays, order[step * batch_size:(step + 1) * batch_size])


def eval_batches(data: ArticulationData, batch_size: int) -> Iterator[Sample]:
    """Every sample once, in order; the last batch is padded (repeating sample 0) and its `weight` (B,) marks the
    real samples with 1."""
    for begin in range(0, data.num_samples, batch_size):
        index = np.arange(begin, begin + batch_size)
        weight = (index < data.num_samples).astype(np.float32)
        yield Sample.from_arrays(data.arrays, np.where(index < data.num_samples, index, 0)).replace(weight=weight)


@jax.jit
def normalize_batch(batch: Sample) -> tuple[Sample, jax.Array, jax.Array]:
    """(clouds in the authors' frame, centre (B, 3), scale (B,)), on the device: points centred and scaled, offset
    and projection divided by the scale, direction unchanged, class and instance labels as int32."""
    points, centre, scale = normalize_cloud(batch.points.astype(jnp.float32))
    labels = batch.labels
    labels = labels.replace(cls=labels.cls.astype(jnp.int32), instance=labels.instance.astype(jnp.int32),
                            offset=normalize_lengths(labels.offset, scale),
                            projection=normalize_lengths(labels.projection, scale))
    return batch.replace(points=points, labels=labels), centre, scale
