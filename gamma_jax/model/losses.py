"""GAMMA's training loss: focal + dice segmentation, and `L1 - cosine` on the three per-point vector heads.

Targets are in the normalised cloud frame (offsets and projections divided by the cloud scale, directions unit).
The vector losses average over moving points only (class != 0); a batch without moving points contributes exactly
zero there (no NaN). An optional `valid` mask (B, N) removes points (padding, dropped points) from every term;
whatever masked points hold, predictions or targets, even NaN, reaches neither the loss nor its gradient.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

FOCAL_GAMMA = 2.0
DICE_SMOOTH = 1.0
NORM_EPS = 1e-8


@flax.struct.dataclass
class ArticulationTargets:
    """Per-point labels: cls (B, N) int in {0, 1, 2}; offset, projection (B, N, 3) normalised; direction unit.
    The training batches' `gamma_jax.sim.labels.PointLabels` have these fields too (and the loss takes them)."""

    cls: jax.Array
    offset: jax.Array
    projection: jax.Array
    direction: jax.Array


def _weighted_mean(values, weights):
    """sum(w * v) / max(sum(w), 1): zero (not NaN) when no weight is set."""
    return jnp.sum(values * weights) / jnp.maximum(jnp.sum(weights), 1.0)


def focal_loss(logits, labels, weights, gamma: float = FOCAL_GAMMA):
    """Multi-class focal loss `-(1 - p_t)^gamma log p_t`, averaged over weighted points."""
    log_p = jax.nn.log_softmax(logits, axis=-1)
    log_p_t = jnp.take_along_axis(log_p, labels[..., None], axis=-1)[..., 0]
    return _weighted_mean(-((1.0 - jnp.exp(log_p_t)) ** gamma) * log_p_t, weights)


def dice_loss(logits, labels, weights, smooth: float = DICE_SMOOTH):
    """Soft dice over each cloud's points per class, on softmax probabilities: mean over clouds and classes of
    `1 - (2 sum p y + s) / (sum p + sum y + s)`; a class absent from a cloud costs only its predicted mass."""
    probs = jax.nn.softmax(logits, axis=-1) * weights[..., None]
    onehot = jax.nn.one_hot(labels, logits.shape[-1], dtype=probs.dtype) * weights[..., None]
    intersection = jnp.sum(probs * onehot, axis=1)
    cardinality = jnp.sum(probs, axis=1) + jnp.sum(onehot, axis=1)
    return jnp.mean(1.0 - (2.0 * intersection + smooth) / (cardinality + smooth))


def _safe_norm(v):
    return jnp.sqrt(jnp.sum(v * v, axis=-1) + NORM_EPS * NORM_EPS)


def vector_loss(pred, target, weights):
    """`|pred - target|_1 - cos(pred, target)` averaged over weighted points (the authors' offset_loss)."""
    keep = weights[..., None] > 0  # junk (even NaN) on masked points never reaches the loss or a gradient
    pred = jnp.where(keep, pred, 0.0)
    target = jnp.where(keep, target, 0.0)
    l1 = jnp.sum(jnp.abs(pred - target), axis=-1)
    cosine = jnp.sum(pred * target, axis=-1) / (_safe_norm(pred) * _safe_norm(target))
    return _weighted_mean(l1, weights) - _weighted_mean(cosine, weights)


def articulation_loss(output, targets, *, seg_only: bool = False, valid=None):
    """(total loss, metrics) of a NetOutput against ArticulationTargets (or PointLabels: the same fields).

    Total = focal + dice (+ offset + projection + direction unless `seg_only`, the authors' first epochs). The
    metrics always hold every part, the segmentation accuracy over valid points, the accuracy over moving points
    and the fraction of moving points.
    """
    labels = jnp.asarray(targets.cls).astype(jnp.int32)
    weights = jnp.ones(labels.shape, jnp.float32) if valid is None else jnp.asarray(valid).astype(jnp.float32)
    logits = jnp.where(weights[..., None] > 0, output.seg_logits.astype(jnp.float32), 0.0)
    focal = focal_loss(logits, labels, weights)
    dice = dice_loss(logits, labels, weights)
    seg = focal + dice

    moving = weights * (labels != 0)
    offset = vector_loss(output.offset, targets.offset, moving)
    projection = vector_loss(output.projection, targets.projection, moving)
    direction = vector_loss(output.direction, targets.direction, moving)
    total = seg if seg_only else seg + offset + projection + direction

    correct = (jnp.argmax(logits, axis=-1) == labels).astype(jnp.float32)
    metrics = {
        "loss": total, "seg_loss": seg, "focal_loss": focal, "dice_loss": dice, "offset_loss": offset,
        "projection_loss": projection, "direction_loss": direction,
        "accuracy": _weighted_mean(correct, weights), "moving_accuracy": _weighted_mean(correct, moving),
        "moving_fraction": _weighted_mean(labels != 0, weights),
    }
    return total, metrics
