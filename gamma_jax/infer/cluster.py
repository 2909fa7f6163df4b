"""The parts of GAMMA's inference that group and vote: DBSCAN over the moving points, and the per-cluster axis and
origin estimators, with `InferConfig` (the knobs) and its presets. `gamma_jax.infer.estimate` runs them on a cloud.

GAMMA's inference (authors' code): points predicted moving (argmax class != 0) are grouped, per predicted class, by
DBSCAN on the 6-D feature `[p + v, p + o]` (each point's foot on its joint axis and its part's centroid), computed in
the authors' normalised frame (bbox centre, largest extent; eps 0.1, min_samples 100 for 10000 points). Per cluster:
joint type by vote, axis = normalised median of the predicted directions d, origin = median of p + v.

Here `min_samples` scales with the cloud size (a fraction of N, with a floor), so 2048-point clouds cluster like
10000-point ones. Options beyond the authors', chosen by `InferConfig` (the defaults were chosen on the validation
split; the measured effect of every option is in experiments/results/diagnose_modeling/diagnose.md):
- `axis_estimator="principal"`: the principal eigenvector of the mean outer product of the normalised d (blind to
  sign flips), refined on the points within `trim_deg` of it, oriented by the majority of the inliers' signs.
  Robust to sign-flipped and off-axis predictions, where the coordinate-wise median is pulled off the axis; on
  plain Gaussian noise without outliers it is a little less accurate than the median (the trim drops inliers).
- `origin_estimator="orthogonal_median"`: the median of p + v after removing its component along the axis, so the
  spread of the feet along the axis (a door's height) does not leak into the perpendicular coordinates.
- `origin_estimator="near_axis"` (the default): the orthogonal median over only the `near_axis_fraction` of the
  part's points whose predicted v (perpendicular to the axis) is shortest. Why: the network's projection vectors
  are shrunk (it hedges between the two possible hinge sides of a closed door), so the error of a foot p + v grows
  with the point's distance from the hinge; the points nearest the hinge give the least biased feet.
- `per_class=False`: cluster all moving points together and vote the type (a part split between the two moving
  classes stays one part).
- `max_cluster_points` (0 = all points, the authors): DBSCAN runs on a fixed subset of a class's moving points with
  `min_samples` scaled alike, and the rest take their nearest core point's label: the same parts at a fraction of
  the time on large clouds.
- `eps` and `projection_weight` (the weight of p + v in the feature; authors 0.1 and 1): the default clusters on the
  predicted centroids p + o alone. The network's feet p + v are smeared across each door (it hedges between the
  possible hinge sides), which joins neighbouring doors; a smaller eps splits large parts. The axis and origin
  still come from d and p + v.
- `split_fraction` (default 0.2; 0 = off, the authors): after DBSCAN, each cluster is re-clustered by HDBSCAN
  (scikit-learn; it follows density valleys where DBSCAN chains two neighbouring parts' smeared votes into one) and
  split when at least two of HDBSCAN's children each hold `split_fraction` of it and their median votes lie
  `split_separation` (default 0.2) apart. Chosen on validation (experiments/results/ablate_clusterers*: AP75 +10.7
  on 64 objects, mostly double-door refrigerators). HDBSCAN is host-only; `split_method="dbscan"` takes the
  children from DBSCAN at `split_eps_fraction` x eps instead, which the `jax` clusterer also runs
  (`gamma_jax.infer.split`; the `gpu` preset), and scores alike on validation (ablate_split_methods).
Whatever the estimator, the returned origin is the point of the estimated axis line nearest the part's predicted
centroid (the median of p + o): the line is unchanged, and the origin sits beside the part.

`clusterer="jax"` (the `gpu` preset) runs all of this jitted on the accelerator instead of in numpy and
scikit-learn: the same labels, parts and estimates to float32 rounding (`gamma_jax.infer.dbscan`, `.vote`, `.device`).

Confidence of a part = mean softmax probability of its voted class over its points x a size term
`min(1, M / (full_size_fraction * N))` (M points in the part, N in the cloud): a small fragment ranks below a
well-supported part in average precision.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist
from sklearn.cluster import DBSCAN, HDBSCAN

AXIS_ESTIMATORS = ("median", "principal")
CLUSTERERS = ("sklearn", "jax")
ORIGIN_ESTIMATORS = ("median", "orthogonal_median", "near_axis")
SPLIT_METHODS = ("hdbscan", "dbscan")


@dataclasses.dataclass(frozen=True)
class InferConfig:
    """Knobs of the clustering and voting. min_samples is the authors' (100 of 10000 points); the other defaults were
    chosen on the validation split (module docstring): centroid-only DBSCAN feature, the near-axis origin, DBSCAN on
    a subset, the HDBSCAN split of chained clusters. `authors_config()` gives the authors' settings."""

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
    clusterer: str = "sklearn"  # "sklearn": host numpy + scikit-learn | "jax": the same on the device (infer.device)
    max_clusters: int = 32  # "jax": fixed number of cluster slots a cloud (more found: the first kept, a warning)
    split_fraction: float = 0.2  # split a DBSCAN cluster whose HDBSCAN children each hold this much of it (0: off)
    split_separation: float = 0.2  # ... when their median votes lie at least this far apart (normalised units)
    split_method: str = "hdbscan"  # ... children from "hdbscan" (scikit-learn) | "dbscan" (DBSCAN at a smaller eps)
    split_eps_fraction: float = 0.6  # "dbscan": the children's DBSCAN radius, a fraction of eps (validation-chosen)
    moving_threshold: float = 0.0  # > 0: a point moves when its two moving classes' probabilities sum to >= this
    # (its class the likelier of the two); 0: the argmax class, as the authors

    def __post_init__(self):
        if self.axis_estimator not in AXIS_ESTIMATORS:
            raise ValueError(f"axis_estimator {self.axis_estimator!r}: expected one of {AXIS_ESTIMATORS}")
        if self.origin_estimator not in ORIGIN_ESTIMATORS:
            raise ValueError(f"origin_estimator {self.origin_estimator!r}: expected one of {ORIGIN_ESTIMATORS}")
        if self.clusterer not in CLUSTERERS:
            raise ValueError(f"clusterer {self.clusterer!r}: expected one of {CLUSTERERS}")
        if not 0.0 <= self.moving_threshold < 1.0:
            raise ValueError(f"moving_threshold must lie in [0, 1), got {self.moving_threshold}")
        if self.split_method not in SPLIT_METHODS:
            raise ValueError(f"split_method {self.split_method!r}: expected one of {SPLIT_METHODS}")
        if not 0.0 < self.split_eps_fraction < 1.0:
            raise ValueError(f"split_eps_fraction must lie in (0, 1), got {self.split_eps_fraction}")
        if not 0.0 <= self.split_fraction < 0.5 or not 0.0 <= self.split_separation < np.inf:
            raise ValueError(f"split_fraction must lie in [0, 0.5) and split_separation be >= 0, got "
                             f"{self.split_fraction} and {self.split_separation}")
        if self.split_fraction > 0 and self.clusterer == "jax" and self.split_method != "dbscan":
            raise ValueError("the HDBSCAN split (split_method='hdbscan') runs on the host only: with clusterer='jax' "
                             "use split_method='dbscan' (the gpu preset) or split_fraction=0")
        if self.eps <= 0 or self.min_samples_floor < 1 or self.full_size_fraction <= 0 or self.projection_weight < 0 \
                or self.max_cluster_points < 0 or not 0 < self.near_axis_fraction <= 1 or self.near_axis_min_points < 1 \
                or self.max_clusters < 1:
            raise ValueError(f"invalid InferConfig {self}")

    def min_samples(self, num_points: int) -> int:
        return max(int(self.min_samples_floor), int(round(self.min_samples_fraction * num_points)))


def authors_config() -> InferConfig:
    """The authors' inference exactly: full DBSCAN on [p + v, p + o] with eps 0.1, median axis, median origin."""
    return InferConfig(eps=0.1, projection_weight=1.0, origin_estimator="median", max_cluster_points=0,
                       split_fraction=0.0)


def robust_config() -> InferConfig:
    """The default with the sign-blind principal axis and the orthogonal median origin (the session-2 robust
    estimators; experiments/results/modeling_robust_estimator)."""
    return InferConfig(axis_estimator="principal", origin_estimator="orthogonal_median")


def gpu_config() -> InferConfig:
    """The default with clustering and voting on the accelerator (`gamma_jax.infer.device`), the split's children
    made by DBSCAN at 0.6 eps instead of HDBSCAN (which has no fixed-shape form): the same parts as the scikit-learn
    path with the same settings (tests/infer/test_device_split.py), without the trip to the host. On validation the
    two splits score alike (experiments/results/ablate_split_methods/)."""
    return InferConfig(clusterer="jax", split_method="dbscan")


def split_config() -> InferConfig:
    """The HDBSCAN split at its validation-chosen setting, spelled out (the default since 2026-12-17; records made
    before it name `--infer split`)."""
    return InferConfig(split_fraction=0.2, split_separation=0.2)


def dbscan_config() -> InferConfig:
    """The default without the HDBSCAN split: DBSCAN alone (the shipped default before 2026-12-17; the host twin of
    the gpu preset)."""
    return InferConfig(split_fraction=0.0)


INFER_PRESETS = {"default": InferConfig, "authors": authors_config, "robust": robust_config, "gpu": gpu_config,
                 "split": split_config, "dbscan": dbscan_config}


def _unit(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    norm = np.linalg.norm(v, axis=-1, keepdims=True)
    return np.where(norm > eps, v / np.maximum(norm, eps), 0.0)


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


def split_children(x: np.ndarray, min_samples: int, method: str = "hdbscan", eps: float = 0.0) -> np.ndarray:
    """Candidate children (labels, -1 unassigned) of one DBSCAN cluster's rows `x`: HDBSCAN's flat clusters, or
    DBSCAN's at the smaller radius `eps` ("dbscan": a density valley that the cluster's eps bridged, found with the
    fixed-shape operations that `gamma_jax.infer.dbscan` has on the device)."""
    if method == "dbscan":
        return DBSCAN(eps=eps, min_samples=max(2, min_samples)).fit_predict(x)
    return HDBSCAN(min_cluster_size=max(2, min_samples), min_samples=max(2, min_samples),
                   copy=True).fit_predict(x)  # the root is never a child: HDBSCAN's best split, judged below


def split_chained(features: np.ndarray, labels: np.ndarray, min_samples: int, fraction: float,
                  separation: float, method: str = "hdbscan", eps: float = 0.0) -> np.ndarray:
    """`labels` with each DBSCAN cluster split where `split_children` finds >= 2 children of >= `fraction` of its
    rows each, their medians >= `separation` apart; the cluster's other rows join their nearest child's rows. DBSCAN
    joins two parts whose votes touch anywhere; HDBSCAN's hierarchy (or DBSCAN at a smaller radius) keeps them apart
    where the density between them dips."""
    out, next_label = labels.copy(), int(labels.max(initial=-1)) + 1
    for label in np.unique(labels[labels >= 0]):
        rows = np.flatnonzero(labels == label)
        if len(rows) < 4 * max(2, min_samples) or len(rows) * fraction < 2:
            continue
        x = np.ascontiguousarray(features[rows], np.float64)
        sub = split_children(x, min_samples, method, eps)
        children = [c for c in np.unique(sub[sub >= 0]) if np.sum(sub == c) >= fraction * len(rows)]
        if len(children) < 2:
            continue
        medians = np.stack([np.median(x[sub == c], axis=0) for c in children])
        if pdist(medians).min() < separation:
            continue
        kept = np.isin(sub, children)
        nearest = sub[kept][cKDTree(x[kept]).query(x, k=1)[1]]
        for i, child in enumerate(children[1:]):
            out[rows[nearest == child]] = next_label + i
        next_label += len(children) - 1
    return out


def dbscan_labels(features: np.ndarray, eps: float, min_samples: int, max_points: int,
                  split_fraction: float = 0.0, split_separation: float = 0.1, split_method: str = "hdbscan",
                  split_eps_fraction: float = 0.5) -> np.ndarray:
    """DBSCAN labels (-1 noise) of `features` (M, F). Above `max_points` rows (0: never), DBSCAN runs on a fixed
    subset of `max_points` rows with `min_samples` scaled by the same fraction (the density threshold is kept), and
    every row takes the label of its nearest core point of the subset when that lies within `eps`, else noise.
    DBSCAN's neighbour lists grow with the square of a part's size, so this bounds a 10000-point cloud's cost.
    `split_fraction` > 0 splits chained clusters of the (subset's) DBSCAN result first (`split_chained`, its
    children by `split_method`, "dbscan" at `split_eps_fraction` x eps)."""
    count = len(features)
    split = dict(fraction=split_fraction, separation=split_separation, method=split_method,
                 eps=split_eps_fraction * eps)
    if not max_points or count <= max_points:
        labels = DBSCAN(eps=eps, min_samples=min_samples).fit_predict(features)
        return split_chained(features, labels, min_samples, **split) if split_fraction else labels
    subset = np.sort(np.random.default_rng(0).choice(count, max_points, replace=False))
    scaled = max(2, int(round(min_samples * max_points / count)))
    model = DBSCAN(eps=eps, min_samples=scaled).fit(features[subset])
    core, labels = model.core_sample_indices_, model.labels_
    if split_fraction:
        labels = split_chained(features[subset], labels, scaled, **split)
    if len(core) == 0:
        return np.full(count, -1, np.int64)
    distance, nearest = cKDTree(features[subset][core]).query(features, k=1)  # faster than sklearn's here
    return np.where(distance <= eps, labels[core][nearest], -1)
