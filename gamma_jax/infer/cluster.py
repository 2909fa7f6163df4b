"""Per-point network outputs -> ArticulationEstimate: DBSCAN grouping of moving points, then per-cluster voting.

GAMMA's inference (authors' code): points predicted moving (argmax class != 0) are grouped, per predicted class, by
DBSCAN on the 6-D feature `[p + v, p + o]` (each point's foot on its joint axis and its part's centroid), computed in
the authors' normalised frame (bbox centre, largest extent; eps 0.1, min_samples 100 for 10000 points). Per cluster:
joint type by vote, axis = normalised median of the predicted directions d, origin = median of p + v.

Here `min_samples` scales with the cloud size (a fraction of N, with a floor), so 2048-point clouds cluster like
10000-point ones. Options beyond the authors', chosen by `InferConfig`:
- `axis_estimator="principal"`: the principal eigenvector of the mean outer product of the normalised d (blind to
  sign flips), refined on the points within `trim_deg` of it, oriented by the majority of the inliers' signs.
  Robust to sign-flipped and off-axis predictions, where the coordinate-wise median is pulled off the axis; on
  plain Gaussian noise without outliers it is a little less accurate than the median (the trim drops inliers).
- `origin_estimator="orthogonal_median"`: the median of p + v after removing its component along the axis, so the
  spread of the feet along the axis (a door's height) does not leak into the perpendicular coordinates.
- `origin_estimator="near_axis"`: the orthogonal median over only the `near_axis_fraction` of the part's points
  whose predicted v (perpendicular to the axis) is shortest. Why: the network's projection vectors are shrunk
  (median |v_pred| / |v_true| ~ 0.55 on validation revolute parts; it hedges between the two possible hinge sides of a
  closed door), so the error of a foot p + v grows with the point's distance from the hinge; the points nearest
  the hinge give the least biased feet. The default: on 96 validation objects it takes the origin error from 12.0
  (orthogonal median) to 4.0 in the paper's units (5 % / 10 % / 25 % of the points: 4.1 / 4.0 / 4.7;
  experiments/results/diagnose_modeling).
- `per_class=False`: cluster all moving points together and vote the type (a part split between the two moving
  classes stays one part).
- `max_cluster_points` (default 1000; 0 = all points, the authors): DBSCAN runs on a fixed subset of a class's
  moving points with `min_samples` scaled alike, and the rest take their nearest core point's label. On validation
  clouds of 10000 points it gave the same AP75 / axis / origin as full DBSCAN at a quarter of the time
  (experiments/results/diagnose_modeling).
- `eps` and `projection_weight` (the weight of p + v in the feature; authors 0.1 and 1): the default clusters on the
  predicted centroids p + o alone with eps 0.075. The network's feet p + v are smeared across each door (it hedges
  between the possible hinge sides), which joins neighbouring doors. In three validation sweeps (two checkpoints,
  24 and 96 objects) centroid-only clustering with eps 0.05 or 0.075 beat the authors' feature by 2.5-5.5 AP75;
  0.05 was up to 2 points better on average but splits large parts (validation microwaves 91.5 vs 100 AP75; the
  real microwave 7236 50 vs 100), so the default is 0.075 (experiments/results/diagnose_modeling). The axis and
  origin still come from d and p + v.
Whatever the estimator, the returned origin is the point of the estimated axis line nearest the part's predicted
centroid (the median of p + o): the line is unchanged, and the origin sits beside the part.

Confidence of a part = mean softmax probability of its voted class over its points x a size term
`min(1, M / (full_size_fraction * N))` (M points in the part, N in the cloud): a small fragment ranks below a
well-supported part in average precision.
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np
from scipy.spatial import cKDTree
from sklearn.cluster import DBSCAN

from gamma_jax.data.normalize import cloud_frame
from gamma_jax.infer.estimate import ArticulationEstimate, PartEstimate, empty_estimate
from gamma_jax.model.network import NetOutput
from gamma_jax.types import MOVING_TYPES, NUM_CLASSES, JointType

AXIS_ESTIMATORS = ("median", "principal")
ORIGIN_ESTIMATORS = ("median", "orthogonal_median", "near_axis")


@dataclasses.dataclass(frozen=True)
class InferConfig:
    """Knobs of the clustering and voting. min_samples is the authors' (100 of 10000 points); the other defaults were
    chosen on the validation split (module docstring): centroid-only DBSCAN feature with eps 0.075, the near-axis
    origin, DBSCAN on a subset. `authors_config()` gives the authors' settings."""

    eps: float = 0.075  # DBSCAN radius in normalised units (authors: 0.1)
    min_samples_fraction: float = 0.01  # min_samples = max(min_samples_floor, round(fraction * N))
    min_samples_floor: int = 5
    per_class: bool = True  # authors: DBSCAN separately within each predicted moving class
    axis_estimator: str = "median"  # "median" (authors) | "principal"
    trim_deg: float = 30.0  # principal estimator: inliers within this (folded) angle of the first estimate
    origin_estimator: str = "near_axis"  # "near_axis" | "orthogonal_median" | "median" (authors)
    near_axis_fraction: float = 0.1  # near_axis: the fraction of a part's points with the shortest predicted v
    near_axis_min_points: int = 10  # near_axis: but at least this many points (all when the part is smaller)
    full_size_fraction: float = 0.05  # a part of this fraction of the cloud's points gets the full size term
    projection_weight: float = 0.0  # weight of the axis-foot coordinates p + v in the DBSCAN feature (authors: 1)
    max_cluster_points: int = 1000  # DBSCAN on at most this many points of a class (0: all, as the authors)

    def __post_init__(self):
        if self.axis_estimator not in AXIS_ESTIMATORS:
            raise ValueError(f"axis_estimator {self.axis_estimator!r}: expected one of {AXIS_ESTIMATORS}")
        if self.origin_estimator not in ORIGIN_ESTIMATORS:
            raise ValueError(f"origin_estimator {self.origin_estimator!r}: expected one of {ORIGIN_ESTIMATORS}")
        if self.eps <= 0 or self.min_samples_floor < 1 or self.full_size_fraction <= 0 or self.projection_weight < 0 \
                or self.max_cluster_points < 0 or not 0 < self.near_axis_fraction <= 1 or self.near_axis_min_points < 1:
            raise ValueError(f"invalid InferConfig {self}")

    def min_samples(self, num_points: int) -> int:
        return max(int(self.min_samples_floor), int(round(self.min_samples_fraction * num_points)))


def authors_config() -> InferConfig:
    """The authors' inference exactly: full DBSCAN on [p + v, p + o] with eps 0.1, median axis, median origin."""
    return InferConfig(eps=0.1, projection_weight=1.0, origin_estimator="median", max_cluster_points=0)


def robust_config() -> InferConfig:
    """The default with the sign-blind principal axis and the orthogonal median origin (the session-2 robust
    estimators; experiments/results/modeling_robust_estimator)."""
    return InferConfig(axis_estimator="principal", origin_estimator="orthogonal_median")


INFER_PRESETS = {"default": InferConfig, "authors": authors_config, "robust": robust_config}


def _unit(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(norm > eps, v / np.maximum(norm, eps), 0.0)


def softmax(logits: np.ndarray) -> np.ndarray:
    shifted = logits - np.max(logits, axis=-1, keepdims=True)
    weights = np.exp(shifted)
    return weights / np.sum(weights, axis=-1, keepdims=True)


def median_axis(directions: np.ndarray) -> np.ndarray:
    """Authors' axis: the coordinate-wise median of d, normalised (falls back to `principal_axis` if it is ~0)."""
    axis = _unit(np.median(directions, axis=0))
    return axis if np.any(axis) else principal_axis(directions)


def _top_eigenvector(unit: np.ndarray) -> np.ndarray:
    return np.linalg.eigh(unit.T @ unit)[1][:, -1]


def principal_axis(directions: np.ndarray, trim_deg: float = 30.0) -> np.ndarray:
    """Sign-blind robust axis: top eigenvector of mean(d d^T) over unit d, refined once on the points within
    `trim_deg` (folded) of it, oriented by the majority sign of the inliers' d . axis."""
    unit = _unit(directions)
    unit = unit[np.any(unit != 0.0, axis=-1)]
    if len(unit) == 0:
        return np.zeros(3)
    axis = _top_eigenvector(unit)
    inliers = unit
    for _ in range(2):
        keep = np.abs(unit @ axis) >= np.cos(np.radians(trim_deg))
        if keep.sum() < 3:
            break
        inliers = unit[keep]
        axis = _top_eigenvector(inliers)
    dots = inliers @ axis
    votes = np.sum(dots > 0) - np.sum(dots < 0)
    sign = np.sign(votes) if votes != 0 else (np.sign(dots.sum()) or 1.0)
    return sign * axis


def estimate_axis(directions: np.ndarray, config: InferConfig) -> np.ndarray:
    if config.axis_estimator == "principal":
        return principal_axis(directions, config.trim_deg)
    return median_axis(directions)


def _near_axis(feet: np.ndarray, projections: np.ndarray, axis: np.ndarray, config: InferConfig) -> np.ndarray:
    """The feet of the points whose predicted v, perpendicular to `axis`, is among the shortest."""
    count = min(len(feet), max(config.near_axis_min_points, int(np.ceil(config.near_axis_fraction * len(feet)))))
    perpendicular = projections - np.outer(projections @ axis, axis)
    return feet[np.argsort(np.linalg.norm(perpendicular, axis=1), kind="stable")[:count]]


def estimate_origin(feet: np.ndarray, axis: np.ndarray, centroid: np.ndarray, config: InferConfig,
                    projections: np.ndarray | None = None) -> np.ndarray:
    """A point on the axis line from the predicted feet p + v (M, 3); returned as the line's point nearest
    `centroid` (the part's centre), which does not change the line but makes the origin sit beside the part.
    `near_axis` needs the predicted v themselves (`projections`, M x 3)."""
    if config.origin_estimator == "near_axis":
        if projections is None or len(projections) != len(feet):
            raise ValueError("origin_estimator 'near_axis' needs the part's projection vectors, one per foot")
        feet = _near_axis(feet, projections, axis, config)
    if config.origin_estimator in ("orthogonal_median", "near_axis"):
        along = (feet - centroid) @ axis
        point = np.median(feet - along[:, None] * axis, axis=0)
    else:
        point = np.median(feet, axis=0)
    return point + np.dot(centroid - point, axis) * axis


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


def dbscan_labels(features: np.ndarray, eps: float, min_samples: int, max_points: int) -> np.ndarray:
    """DBSCAN labels (-1 noise) of `features` (M, F). Above `max_points` rows (0: never), DBSCAN runs on a fixed
    subset of `max_points` rows with `min_samples` scaled by the same fraction (the density threshold is kept), and
    every row takes the label of its nearest core point of the subset when that lies within `eps`, else noise.
    DBSCAN's neighbour lists grow with the square of a part's size, so this bounds a 10000-point cloud's cost."""
    count = len(features)
    if not max_points or count <= max_points:
        return DBSCAN(eps=eps, min_samples=min_samples).fit_predict(features)
    subset = np.sort(np.random.default_rng(0).choice(count, max_points, replace=False))
    scaled = max(2, int(round(min_samples * max_points / count)))
    model = DBSCAN(eps=eps, min_samples=scaled).fit(features[subset])
    core = model.core_sample_indices_
    if len(core) == 0:
        return np.full(count, -1, np.int64)
    distance, nearest = cKDTree(features[subset][core]).query(features, k=1)  # 3x faster than sklearn's here
    return np.where(distance <= eps, model.labels_[core][nearest], -1)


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
    finite = np.all(np.isfinite(np.concatenate([points, seg_logits, offset, projection, direction], axis=1)), axis=1)
    point_class = np.argmax(np.where(np.isfinite(seg_logits), seg_logits, -np.inf), axis=1)
    point_class = np.where(np.isfinite(seg_logits).any(axis=1), point_class, 0)
    probs = softmax(np.where(finite[:, None], seg_logits, 0.0))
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
        labels = dbscan_labels(feature6[group], config.eps, min_samples, config.max_cluster_points)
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
    network call); clustering loops on the host. Arrays may be jax or numpy, the clouds of equal size."""
    points = np.asarray(points)  # one device-to-host copy of the whole batch, not one per cloud
    outputs = jax.tree.map(np.asarray, _check_outputs(outputs))
    for field in dataclasses.fields(outputs):
        value = getattr(outputs, field.name)
        if value is not None and len(value) != len(points):
            raise ValueError(f"{field.name} holds {len(value)} clouds, points {len(points)}")
    return [estimate_articulation(points[b], cloud_outputs(outputs, b), config=config) for b in range(len(points))]
