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


def separation_loss(points, pred_offset, target_offset, instance, weights, margin: float, max_parts: int = 32):
    """Mean over moving points of a triplet hinge on their centroid votes: each vote `p + offset` should lie nearer
    its own part's true centroid than any other part's of the cloud, by `margin` (normalised units).

    The clustering runs DBSCAN on these votes, so a vote that drifts toward a neighbour's centroid chains two parts
    into one (stacked drawers, French doors). The offset loss pulls each vote to its centroid but is blind to where
    the neighbours are; this term pushes away from them only where a vote comes within `margin`. Points (B, N, 3),
    offsets (B, N, 3) normalised, instance (B, N) int (0 static, k part), weights (B, N) (0: ignored, as the
    static points). Centroids come from the targets (no gradient); parts numbered above `max_parts` are left out.
    Zero for a cloud with fewer than two parts."""
    keep = weights[..., None] > 0
    votes = jnp.where(keep, points + pred_offset, 0.0)
    centres_at = jax.lax.stop_gradient(jnp.where(keep, points + target_offset, 0.0))
    member = jax.nn.one_hot(instance, max_parts + 1, dtype=votes.dtype)[..., 1:] * weights[..., None]  # (B, N, K)
    count = jnp.sum(member, axis=1)  # (B, K)
    centres = jnp.einsum("bnk,bnd->bkd", member, centres_at) / jnp.maximum(count, 1.0)[..., None]
    distance = _safe_norm(votes[:, :, None, :] - centres[:, None, :, :])  # (B, N, K)
    own = jnp.sum(distance * member, axis=-1)
    others = (count[:, None, :] > 0) & (member == 0)
    hinge = jnp.where(others, jax.nn.relu(margin + own[..., None] - distance), 0.0)
    per_point = jnp.sum(hinge, axis=-1) / jnp.maximum(jnp.sum(others, axis=-1), 1)
    counted = weights * (jnp.sum(member, axis=-1) > 0) * jnp.any(others, axis=-1)
    return _weighted_mean(per_point, counted)


def articulation_loss(output, targets, *, seg_only: bool = False, valid=None, points=None,
                      separation_weight: float = 0.0, separation_margin: float = 0.1, offset_weight: float = 1.0,
                      projection_weight: float = 1.0, direction_weight: float = 1.0):
    """(total loss, metrics) of a NetOutput against ArticulationTargets (or PointLabels: the same fields).

    Total = focal + dice (+ offset + projection + direction unless `seg_only`, the authors' first epochs), the three
    vector terms scaled by their weights (1: the authors' loss; the metrics report them unscaled). The
    metrics always hold every part, the segmentation accuracy over valid points, the accuracy over moving points
    and the fraction of moving points. With `separation_weight` > 0 (off: the authors' loss) the total adds that
    times `separation_loss` of the centroid votes, which needs the normalised `points` and `targets.instance`.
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
    vectors = offset_weight * offset + projection_weight * projection + direction_weight * direction
    total = seg if seg_only else seg + vectors
    extra = {}
    if separation_weight > 0:
        if points is None or not hasattr(targets, "instance"):
            raise ValueError("articulation_loss: separation_weight > 0 needs the points and targets with an instance "
                             "field (PointLabels)")
        separation = separation_loss(points, output.offset, targets.offset, targets.instance, moving,
                                     separation_margin)
        extra["separation_loss"] = separation
        total = total if seg_only else total + separation_weight * separation

    correct = (jnp.argmax(logits, axis=-1) == labels).astype(jnp.float32)
    metrics = {
        "loss": total, "seg_loss": seg, "focal_loss": focal, "dice_loss": dice, "offset_loss": offset,
        "projection_loss": projection, "direction_loss": direction,
        "accuracy": _weighted_mean(correct, weights), "moving_accuracy": _weighted_mean(correct, moving),
        "moving_fraction": _weighted_mean(labels != 0, weights), **extra,
    }
    return total, metrics
