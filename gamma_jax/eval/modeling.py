"""Scoring articulation modeling: labelled views in memory -> batched network outputs -> clustering -> metrics.
(Rendering the views and writing the reports is `gamma_jax.eval.modeling_benchmark`.)

`predict_fn(points, up)` maps a batch of clouds (B, N, 3) in metres (camera frame) and their world-up directions in
the camera frame (B, 3) (None when the samples carry no camera rotation; level-frame networks need them) to their
batched `NetOutput`, lengths in metres, camera frame: a `gamma_jax.infer.predict.Predictor` is one. It runs once per
batch (one jitted call for many clouds); clustering and scoring run per cloud on the host.

`oracle_predict_fn` turns ground-truth labels into perfect outputs: the upper bound of the clustering stage (and a
test that an oracle scores AP 100 with ~0 joint errors).
"""

from __future__ import annotations

import hashlib
import os
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Callable, Iterable, Iterator, Mapping, Sequence

import jax
import numpy as np

from gamma_jax.data.frames import up_in_camera
from gamma_jax.eval.metrics import IOU_THRESHOLD, SampleResult, aggregate, evaluate_sample
from gamma_jax.infer.cluster import InferConfig
from gamma_jax.infer.estimate import cloud_outputs, estimate_articulation, estimate_batch
from gamma_jax.infer.types import ArticulationEstimate
from gamma_jax.model.network import NetOutput
from gamma_jax.types import NUM_CLASSES

PredictFn = Callable[[np.ndarray, "np.ndarray | None"], NetOutput]
EstimateCallback = Callable[[Mapping, ArticulationEstimate, SampleResult], None]


def samples_from_arrays(arrays: Mapping[str, np.ndarray]) -> Iterator[dict]:
    """Per-view sample dicts of one shard's arrays (read_shard output): per-sample keys sliced, scalar object
    metadata (object, category, diagonal, ...) copied into every view."""
    count = len(arrays["points"])
    for index in range(count):
        yield {key: (value[index] if np.ndim(value) > 0 and len(value) == count else value)
               for key, value in arrays.items()}


def iter_shard_samples(source: str | os.PathLike | Iterable[str | os.PathLike]) -> Iterator[dict]:
    """Per-view samples of every `shard_*.npz` in a directory (sorted), or of the given shard paths."""
    from gamma_jax.data.shards import read_shard  # imports the simulator stack: only when reading shards

    if isinstance(source, (str, os.PathLike)):
        paths = sorted(Path(source).glob("shard_*.npz")) if Path(source).is_dir() else [Path(source)]
    else:
        paths = [Path(p) for p in source]
    for path in paths:
        yield from samples_from_arrays(read_shard(path))


def cloud_key(points) -> str:
    """A cloud's identity: the SHA-1 of its float32 points (the oracle looks its labels up by it)."""
    return hashlib.sha1(np.ascontiguousarray(np.asarray(points, np.float32)).tobytes()).hexdigest()


def oracle_outputs(sample: Mapping, logit: float = 10.0) -> NetOutput:
    """Perfect per-point outputs of one sample from its labels: one-hot logits (x `logit`) and the true targets."""
    cls = np.asarray(sample["cls"]).astype(np.int64)
    vector = lambda key: np.asarray(sample[key], np.float32)  # noqa: E731
    return NetOutput(seg_logits=logit * np.eye(NUM_CLASSES, dtype=np.float32)[cls], offset=vector("offset"),
                     projection=vector("projection"), direction=vector("direction"))


def oracle_predict_fn(samples: Iterable[Mapping], logit: float = 10.0) -> PredictFn:
    """A predict_fn that returns the ground-truth outputs of any cloud among `samples` (looked up by the bytes of
    its float32 points, so batches may come in any order); an unknown cloud raises KeyError."""
    table = {cloud_key(sample["points"]): oracle_outputs(sample, logit) for sample in samples}

    def predict(points_batch, up=None):
        rows = []
        for points in np.asarray(points_batch):
            key = cloud_key(points)
            if key not in table:
                raise KeyError("oracle_predict_fn: a cloud that is not among its samples")
            rows.append(table[key])
        return jax.tree.map(lambda *clouds: np.stack(clouds), *rows)

    return predict


def predict_articulations(points_batch, predict_fn: PredictFn, *, infer_config: InferConfig = InferConfig(),
                          workers: int = 1, up=None) -> tuple[list[ArticulationEstimate], float, float]:
    """(estimates, network seconds, clustering seconds) for a batch of clouds (B, N, 3) in metres (`up`: their
    world-up directions in the camera frame, or None); `workers` > 1 clusters the clouds in that many threads
    (DBSCAN's neighbour search and inner loop run without the GIL)."""
    points_batch = np.asarray(points_batch, np.float32)
    start = time.perf_counter()
    outputs = predict_fn(points_batch, up)
    if not isinstance(outputs, NetOutput):
        raise TypeError(f"predict_fn must return a NetOutput (gamma_jax.model.network), got {type(outputs).__name__}")
    outputs = jax.tree.map(np.asarray, outputs)  # waits for the device
    network_s = time.perf_counter() - start
    start = time.perf_counter()
    if workers > 1:
        one = lambda i: estimate_articulation(points_batch[i], cloud_outputs(outputs, i), config=infer_config)
        with ThreadPoolExecutor(workers) as pool:
            estimates = list(pool.map(one, range(len(points_batch))))
    else:
        estimates = estimate_batch(points_batch, outputs, config=infer_config)
    return estimates, network_s, time.perf_counter() - start


def batch_up(batch: Sequence[Mapping]) -> np.ndarray | None:
    """The world-up direction in each sample's camera frame (B, 3), or None unless every sample has its
    `camera_rotation` (world-from-camera, 3 x 3)."""
    if not all(np.shape(sample.get("camera_rotation")) == (3, 3) for sample in batch):
        return None
    return up_in_camera(np.stack([sample["camera_rotation"] for sample in batch]))


def _batches(samples: Iterable[Mapping], batch_size: int) -> Iterator[list[Mapping]]:
    """Consecutive samples in batches of at most `batch_size` clouds of one point count."""
    batch: list[Mapping] = []
    for sample in samples:
        if batch and (len(batch) == batch_size or np.shape(sample["points"]) != np.shape(batch[0]["points"])):
            yield batch
            batch = []
        batch.append(sample)
    if batch:
        yield batch


def evaluate_modeling(samples: Iterable[Mapping], predict_fn: PredictFn, *, infer_config: InferConfig = InferConfig(),
                      batch_size: int = 16, iou_threshold: float = IOU_THRESHOLD,
                      on_estimate: EstimateCallback | None = None, workers: int = 1) -> dict:
    """Score `predict_fn` + clustering on labelled views (shard keys plus 'category', 'diagonal', 'object').

    Returns `{"per_category": {category: metrics}, "average": metrics, "n_clouds", "timing"}` (metrics as
    gamma_jax.eval.metrics.aggregate). Timing is per cloud; the network figure leaves out the first batch (jit
    compilation), reported apart, whenever there is more than one batch. `on_estimate(sample, estimate, result)`
    is called for every view (to keep a prediction for a figure, or write predictions out).
    """
    if batch_size < 1:
        raise ValueError(f"batch_size must be >= 1, got {batch_size}")
    results: list[SampleResult] = []
    network_times: list[tuple[int, float]] = []
    clustering_s = 0.0
    for batch in _batches(samples, batch_size):
        estimates, network_s, cluster_s = predict_articulations(np.stack([s["points"] for s in batch]), predict_fn,
                                                                infer_config=infer_config, workers=workers,
                                                                up=batch_up(batch))
        network_times.append((len(batch), network_s))
        clustering_s += cluster_s
        for sample, estimate in zip(batch, estimates):
            result = evaluate_sample(estimate, sample, iou_threshold=iou_threshold)
            results.append(result)
            if on_estimate is not None:
                on_estimate(sample, estimate, result)
    summary = aggregate(results)
    return {**summary, "n_clouds": len(results), "timing": _timing(network_times, clustering_s, len(results))}


def _timing(network_times: Sequence[tuple[int, float]], clustering_s: float, num_clouds: int) -> dict:
    warm = network_times[1:] if len(network_times) > 1 else network_times
    warm_clouds = sum(count for count, _ in warm)
    return {
        "network_s_per_cloud": sum(t for _, t in warm) / warm_clouds if warm_clouds else None,
        "network_first_batch_s": network_times[0][1] if network_times else None,
        "network_s_total": float(sum(t for _, t in network_times)),
        "clustering_s_per_cloud": clustering_s / num_clouds if num_clouds else None,
        "clustering_s_total": float(clustering_s),
        "num_batches": len(network_times),
    }
