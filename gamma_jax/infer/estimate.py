"""Cloud + network outputs -> ArticulationEstimate: GAMMA's inference on one cloud (or each of a batch).

Moving points (argmax class != 0) are grouped per predicted class by DBSCAN in the authors' normalised frame, each
cluster votes its joint type, and the axis and origin come from the cluster's predicted directions and axis feet
(`gamma_jax.infer.cluster` holds those pieces and `InferConfig`). With `InferConfig.clusterer="sklearn"` (the
default) this is host-side numpy after one device-to-host copy of a batch's outputs; with "jax" the same computation
runs jitted on the device (`gamma_jax.infer.device`) and only the fixed-shape part arrays come back.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
from scipy.special import softmax

from gamma_jax.data.normalize import cloud_frame
from gamma_jax.infer.cluster import InferConfig, dbscan_labels, estimate_axis, estimate_origin
from gamma_jax.infer.types import ArticulationEstimate, PartEstimate, empty_estimate
from gamma_jax.model.network import NetOutput
from gamma_jax.types import MOVING_TYPES, NUM_CLASSES, JointType


def _as_rows(name: str, value, n: int | None, width: int | None = 3) -> np.ndarray:
    """`value` as a float (n, width) array (an empty input of any shape counts as (0, width)); else ValueError."""
    value = np.asarray(value, np.float64)
    if value.size == 0 and n in (None, 0):
        value = value.reshape(0, width or 0)
    if value.ndim != 2 or (n is not None and value.shape[0] != n) or (width is not None and value.shape[1] != width):
        raise ValueError(f"{name} has shape {value.shape}; expected ({'N' if n is None else n}, {width or 'F'})")
    return value


def _make_part(indices, joint_type, points, probs, point_class, offset, projection, direction, features, config):
    n = len(points)
    centroid = np.median(points[indices] + offset[indices], axis=0)
    axis = estimate_axis(direction[indices], config)
    origin = estimate_origin(points[indices] + projection[indices], axis, centroid, config, projection[indices])
    size_term = min(1.0, len(indices) / (config.full_size_fraction * n))
    return PartEstimate(
        joint_type=JointType(joint_type),
        axis=axis,
        origin=origin,
        point_indices=np.asarray(indices, np.int64),
        confidence=float(np.clip(np.mean(probs[indices, joint_type]) * size_term, 0.0, 1.0)),
        type_vote=float(np.mean(point_class[indices] == joint_type)),
        feature=None if features is None else np.mean(features[indices], axis=0),
    )


def _check_outputs(outputs) -> NetOutput:
    if not isinstance(outputs, NetOutput):
        raise TypeError(f"network outputs must be a NetOutput (gamma_jax.model.network), got {type(outputs).__name__}")
    return outputs


def estimate_articulation(points, outputs: NetOutput, *, config: InferConfig = InferConfig()) -> ArticulationEstimate:
    """Parts of one cloud (N, 3) from its per-point network outputs (a NetOutput of one cloud: lengths in metres,
    the cloud's frame; `seg_logits` unnormalised, softmax taken here; `point_features` (N, F), when given, are
    averaged per part). Parts come ordered by confidence. Never raises on degenerate clouds: empty cloud, nothing
    moving or no DBSCAN cluster give an empty estimate whose `message` says why. Raises ValueError on mismatched
    shapes."""
    outputs = _check_outputs(outputs)
    points = _as_rows("points", points, None)
    n = len(points)
    seg_logits, offset, projection, direction = (_as_rows(name, getattr(outputs, name), n) for name in (
        "seg_logits", "offset", "projection", "direction"))
    features = None if outputs.point_features is None else _as_rows("point_features", outputs.point_features, n, None)
    if n == 0:
        return empty_estimate(np.zeros(0, np.int64), "empty cloud: no points")
    if config.clusterer == "jax":
        from gamma_jax.infer import device

        checked = NetOutput(seg_logits, offset, projection, direction, features)
        result = device.device_estimate(points, checked, device.device_tables(n, config), config)
        return device.to_estimate(result, config)
    finite = np.all(np.isfinite(np.concatenate([points, seg_logits, offset, projection, direction], axis=1)), axis=1)
    point_class = np.argmax(np.where(np.isfinite(seg_logits), seg_logits, -np.inf), axis=1)
    point_class = np.where(np.isfinite(seg_logits).any(axis=1), point_class, 0)
    probs = softmax(np.where(finite[:, None], seg_logits, 0.0), axis=1)
    if config.moving_threshold > 0:  # moving by the summed moving probability, not the argmax
        moves = finite & (probs[:, 1] + probs[:, 2] >= config.moving_threshold)
        point_class = np.where(moves, np.where(probs[:, 2] > probs[:, 1], 2, 1), 0)
    moving = finite & (point_class != 0)
    if not moving.any():
        return empty_estimate(point_class, f"no moving points: all {n} points were predicted static"
                              + ("" if finite.all() else f" or had non-finite outputs ({np.sum(~finite)})"))
    centre, scale = (np.asarray(x, np.float64) for x in cloud_frame(points[finite]))
    feature6 = np.concatenate([config.projection_weight * (points + projection - centre), points + offset - centre],
                              axis=1) / scale
    min_samples = config.min_samples(n)
    groups = [np.flatnonzero(moving & (point_class == c)) for c in MOVING_TYPES] if config.per_class \
        else [np.flatnonzero(moving)]
    parts = []
    for group in groups:
        if len(group) < min_samples:
            continue
        labels = dbscan_labels(feature6[group], config.eps, min_samples, config.max_cluster_points,
                               config.split_fraction, config.split_separation, config.split_method,
                               config.split_eps_fraction)
        for label in np.unique(labels[labels >= 0]):
            indices = group[labels == label]
            votes = np.bincount(point_class[indices], minlength=NUM_CLASSES)
            joint_type = max(MOVING_TYPES, key=lambda t: votes[t])  # ties: the first, revolute
            parts.append(_make_part(indices, joint_type, points, probs, point_class, offset, projection, direction,
                                    features, config))
    if not parts:
        return empty_estimate(point_class, f"no cluster: DBSCAN (eps={config.eps}, min_samples={min_samples}) found "
                              f"none among the {int(moving.sum())} moving points of {n}")
    parts.sort(key=lambda part: -part.confidence)
    return ArticulationEstimate(parts=tuple(parts), point_class=point_class, message="")


def cloud_outputs(outputs: NetOutput, index: int) -> NetOutput:
    """The outputs of cloud `index` of a batched NetOutput."""
    return jax.tree.map(lambda value: value[index], outputs)


def estimate_batch(points, outputs: NetOutput, *, config: InferConfig = InferConfig()) -> list[ArticulationEstimate]:
    """`estimate_articulation` for each cloud of a batch (B, N, 3) and its batched NetOutput (e.g. one jitted
    network call); clustering loops on the host, or (clusterer "jax") runs as one vmapped device call for the
    batch. Arrays may be jax or numpy, the clouds of equal size."""
    if config.clusterer == "jax":
        return _estimate_batch_device(points, _check_outputs(outputs), config)
    points = np.asarray(points)  # one device-to-host copy of the whole batch, not one per cloud
    outputs = jax.tree.map(np.asarray, _check_outputs(outputs))
    for field in dataclasses.fields(outputs):
        value = getattr(outputs, field.name)
        if value is not None and len(value) != len(points):
            raise ValueError(f"{field.name} holds {len(value)} clouds, points {len(points)}")
    return [estimate_articulation(points[b], cloud_outputs(outputs, b), config=config) for b in range(len(points))]


def _estimate_batch_device(points, outputs: NetOutput, config: InferConfig) -> list[ArticulationEstimate]:
    from gamma_jax.infer import device

    if np.ndim(points) != 3 or np.shape(points)[-1] != 3:
        raise ValueError(f"points have shape {np.shape(points)}; expected (B, N, 3)")
    for field in dataclasses.fields(outputs):
        value = getattr(outputs, field.name)
        if value is not None and len(value) != len(points):
            raise ValueError(f"{field.name} holds {len(value)} clouds, points {len(points)}")
    batch, n = np.shape(points)[:2]
    for name in ("seg_logits", "offset", "projection", "direction"):
        if np.shape(getattr(outputs, name)) != (batch, n, 3):
            raise ValueError(f"{name} has shape {np.shape(getattr(outputs, name))}; expected ({batch}, {n}, 3)")
    if outputs.point_features is not None and np.shape(outputs.point_features)[:2] != (batch, n):
        raise ValueError(f"point_features has shape {np.shape(outputs.point_features)}; expected ({batch}, {n}, F)")
    if n == 0:
        return [empty_estimate(np.zeros(0, np.int64), "empty cloud: no points") for _ in range(batch)]
    outputs = outputs.replace(global_feature=None)
    result = device.device_estimate_batch(points, outputs, device.device_tables(n, config), config)
    return device.to_estimates(result, config)
