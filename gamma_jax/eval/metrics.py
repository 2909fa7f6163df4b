"""Articulation-modeling metrics: instance-segmentation AP75 and the paper's joint errors, per sample then per
category.

Per sample (one view) `evaluate_sample` compares an ArticulationEstimate with the ground-truth parts:
- AP bookkeeping: predictions sorted by confidence are matched greedily, each to the unmatched true part of the
  same sample with the highest mask IoU >= `iou_threshold` (0.75): a true positive, else a false positive
  (COCO / ScanNet style).
- The authors' figure `matched_iou75`: Hungarian matching (max total IoU) between predicted and true parts; the
  fraction of true parts whose matched IoU is > 0.75.
- Joint errors over Hungarian pairs with IoU > 0: type accuracy; axis angle error folded to <= 90 deg (paper) and
  sign accuracy (oriented error < 90 deg); origin error = distance between the predicted and true axis lines, for
  true revolute joints only, in metres and in the paper's convention `distance / diagonal * 2 * 100` (the object
  rescaled to a bounding-box diagonal of 2, in hundredths: the paper's "cm").
Unmatched true parts count as misses in AP and matched_iou75 only. True parts with fewer than `min_true_points`
visible points (or padding rows of part_type 0) are not ground truth of that view: nothing could segment them.

`aggregate` pools the samples of each category: AP = area under the precision-recall curve of all the category's
predictions ranked by confidence, with all-point interpolation (precision made monotone from the right, summed over
every recall step, as PASCAL VOC 2010+). Percentages are 0-100; undefined figures (no true parts, no matched
revolute joint) are None, never NaN. "average" is the unweighted mean over categories (as the paper's tables).
"""

from __future__ import annotations

import dataclasses
from collections import defaultdict
from typing import Iterable, Mapping

import numpy as np
from gamma_jax import kinematics
from gamma_jax.assignment import solve_host
from gamma_jax.infer.types import ArticulationEstimate
from gamma_jax.types import JointType

IOU_THRESHOLD = 0.75
METRIC_KEYS = ("ap75", "matched_iou75", "type_acc", "axis_err_deg", "sign_acc", "origin_err_cm", "origin_err_norm")
COUNT_KEYS = ("n_samples", "n_parts", "n_matched")


@dataclasses.dataclass(frozen=True, eq=False)
class TrueParts:
    """Ground-truth movable parts visible in one view."""

    joint_type: np.ndarray  # (T,) JointType codes (REVOLUTE or PRISMATIC)
    axis: np.ndarray  # (T, 3)
    origin: np.ndarray  # (T, 3)
    masks: np.ndarray  # (T, N) bool


@dataclasses.dataclass(frozen=True, eq=False)
class SampleResult:
    """Everything `aggregate` needs from one view; per matched pair arrays are in Hungarian-pair order."""

    category: str
    num_true: int
    pred_confidence: np.ndarray  # (P,)
    pred_is_tp: np.ndarray  # (P,) bool: true positive at the AP threshold
    num_matched_iou75: int  # true parts whose Hungarian-matched IoU > 0.75
    pair_iou: np.ndarray  # (M,) Hungarian pairs with IoU > 0
    pair_type_correct: np.ndarray  # (M,) bool
    pair_axis_err_deg: np.ndarray  # (M,) folded to [0, 90]
    pair_axis_err_unfolded_deg: np.ndarray  # (M,) in [0, 180]
    origin_err_m: np.ndarray  # (R,) pairs whose true joint is revolute
    origin_err_norm: np.ndarray  # (R,) paper convention: distance / diagonal * 2 * 100


def true_parts(sample: Mapping, min_true_points: int = 1) -> TrueParts:
    """Ground-truth parts of a shard-format sample (instance ids 1..K index part rows 0..K-1)."""
    instance = np.asarray(sample["instance"]).astype(np.int64)
    part_type = np.asarray(sample["part_type"]).astype(np.int64).reshape(-1)
    ids = np.arange(1, len(part_type) + 1)
    masks = instance[None, :] == ids[:, None]
    keep = (part_type != JointType.STATIC) & (masks.sum(axis=1) >= min_true_points)
    return TrueParts(
        joint_type=part_type[keep],
        axis=np.asarray(sample["part_axis"], np.float64).reshape(-1, 3)[keep],
        origin=np.asarray(sample["part_origin"], np.float64).reshape(-1, 3)[keep],
        masks=masks[keep],
    )


def iou_matrix(pred_masks: np.ndarray, true_masks: np.ndarray) -> np.ndarray:
    """(P, T) mask IoU between boolean masks (P, N) and (T, N)."""
    pred, true = pred_masks.astype(np.float64), true_masks.astype(np.float64)
    inter = pred @ true.T
    union = pred.sum(1)[:, None] + true.sum(1)[None, :] - inter
    return np.where(union > 0, inter / np.maximum(union, 1.0), 0.0)


def greedy_true_positives(iou: np.ndarray, confidence: np.ndarray, threshold: float = IOU_THRESHOLD) -> np.ndarray:
    """(P,) bool: in decreasing confidence, each prediction takes the unmatched true part of highest IoU >=
    threshold (a true positive) or none (a false positive)."""
    taken = np.zeros(iou.shape[1], bool)
    is_tp = np.zeros(iou.shape[0], bool)
    for p in np.argsort(-confidence, kind="stable"):
        candidates = np.where(taken | (iou[p] < threshold), -1.0, iou[p])
        if candidates.size and candidates.max() >= 0:
            taken[int(np.argmax(candidates))] = True
            is_tp[p] = True
    return is_tp


def average_precision(confidence: np.ndarray, is_tp: np.ndarray, num_true: int) -> float | None:
    """All-point interpolated AP in [0, 1] of predictions (confidence, is_tp) against `num_true` true parts;
    None when there is no true part (undefined). Equal confidences keep their given order."""
    if num_true == 0:
        return None
    order = np.argsort(-np.asarray(confidence, np.float64), kind="stable")
    hits = np.asarray(is_tp, bool)[order]
    tp, fp = np.cumsum(hits), np.cumsum(~hits)
    recall = np.concatenate([[0.0], tp / num_true])
    precision = np.concatenate([[1.0], tp / np.maximum(tp + fp, 1)])
    envelope = np.maximum.accumulate(precision[::-1])[::-1]
    return float(np.sum(np.diff(recall) * envelope[1:]))


def evaluate_sample(estimate: ArticulationEstimate, sample: Mapping, *, iou_threshold: float = IOU_THRESHOLD,
                    min_true_points: int = 1) -> SampleResult:
    """Compare one view's estimate with its ground truth (shard keys; 'category' and 'diagonal' too)."""
    truth = true_parts(sample, min_true_points)
    if estimate.num_points != truth.masks.shape[1]:
        raise ValueError(f"estimate covers {estimate.num_points} points, the sample {truth.masks.shape[1]}")
    confidence = np.array([part.confidence for part in estimate.parts], np.float64)
    iou = iou_matrix(estimate.part_masks(), truth.masks)
    rows, cols = solve_host(iou, maximize=True)
    pair_iou = iou[rows, cols]
    matched = pair_iou > 0.0
    rows, cols, pair_iou = rows[matched], cols[matched], pair_iou[matched]
    pred_axis = np.array([estimate.parts[r].axis for r in rows], np.float64).reshape(-1, 3)
    pred_origin = np.array([estimate.parts[r].origin for r in rows], np.float64).reshape(-1, 3)
    pred_type = np.array([estimate.parts[r].joint_type for r in rows], np.int64)
    true_type, true_axis, true_origin = truth.joint_type[cols], truth.axis[cols], truth.origin[cols]
    folded, unfolded, line = _joint_errors(pred_axis, true_axis, pred_origin, true_origin)
    revolute = true_type == JointType.REVOLUTE
    diagonal = float(np.asarray(sample["diagonal"]))
    return SampleResult(
        category=str(np.asarray(sample["category"])),
        num_true=int(len(truth.joint_type)),
        pred_confidence=confidence,
        pred_is_tp=greedy_true_positives(iou, confidence, iou_threshold),
        num_matched_iou75=int(np.sum(pair_iou > iou_threshold)),
        pair_iou=pair_iou,
        pair_type_correct=pred_type == true_type,
        pair_axis_err_deg=folded,
        pair_axis_err_unfolded_deg=unfolded,
        origin_err_m=line[revolute],
        origin_err_norm=line[revolute] / diagonal * 2.0 * 100.0,
    )


def _joint_errors(pred_axis, true_axis, pred_origin, true_origin):
    """Folded and oriented axis errors (deg) and line distances of matched pairs, via gamma_jax.kinematics."""
    if len(pred_axis) == 0:
        return np.zeros(0), np.zeros(0), np.zeros(0)
    folded = np.asarray(kinematics.axis_angle_error_deg(pred_axis, true_axis), np.float64)
    unfolded = np.asarray(kinematics.axis_angle_error_unfolded_deg(pred_axis, true_axis), np.float64)
    line = np.asarray(kinematics.line_distance(pred_origin, pred_axis, true_origin, true_axis), np.float64)
    return folded, unfolded, line


def _mean(values: np.ndarray, factor: float = 1.0) -> float | None:
    return float(np.mean(values) * factor) if len(values) else None


def category_metrics(results: Iterable[SampleResult]) -> dict:
    """The metrics dict of one pool of samples (one category)."""
    results = list(results)
    cat = lambda name: np.concatenate([getattr(r, name) for r in results]) if results else np.zeros(0)
    num_true = sum(r.num_true for r in results)
    ap = average_precision(cat("pred_confidence"), cat("pred_is_tp").astype(bool), num_true)
    unfolded = cat("pair_axis_err_unfolded_deg")
    return {
        "ap75": None if ap is None else 100.0 * ap,
        "matched_iou75": 100.0 * sum(r.num_matched_iou75 for r in results) / num_true if num_true else None,
        "type_acc": _mean(cat("pair_type_correct").astype(np.float64), 100.0),
        "axis_err_deg": _mean(cat("pair_axis_err_deg")),
        "sign_acc": _mean((unfolded < 90.0).astype(np.float64), 100.0),
        "origin_err_cm": _mean(cat("origin_err_m"), 100.0),
        "origin_err_norm": _mean(cat("origin_err_norm")),
        "n_samples": len(results),
        "n_parts": int(num_true),
        "n_matched": int(len(unfolded)),
    }


def average_metrics(per_category: Mapping[str, dict]) -> dict:
    """Unweighted mean over categories of each metric (categories where it is None left out); counts summed."""
    out = {}
    for key in METRIC_KEYS:
        values = [m[key] for m in per_category.values() if m.get(key) is not None]
        out[key] = float(np.mean(values)) if values else None
    for key in COUNT_KEYS:
        out[key] = int(sum(m.get(key, 0) for m in per_category.values()))
    return out


def aggregate(results: Iterable[SampleResult]) -> dict:
    """`{"per_category": {category: metrics}, "average": metrics}` over per-sample results."""
    pools: dict[str, list[SampleResult]] = defaultdict(list)
    for result in results:
        pools[result.category].append(result)
    per_category = {name: category_metrics(pool) for name, pool in sorted(pools.items())}
    return {"per_category": per_category, "average": average_metrics(per_category)}
