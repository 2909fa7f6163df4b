"""The separation term of the loss: centroid votes kept nearer their own part's centroid than a neighbour's."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gamma_jax.model.losses import articulation_loss, separation_loss
from gamma_jax.model.network import NetOutput
from gamma_jax.sim.labels import PointLabels

MARGIN = 0.1


def two_drawers(gap: float):
    """One cloud: 40 static points, then two parts of 30 points each around centroids (0, 0, 0) and (0, 0, gap)."""
    rng = np.random.default_rng(0)
    centres = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, gap]])
    static = rng.normal(size=(40, 3))
    parts = [c + 0.05 * rng.normal(size=(30, 3)) for c in centres]
    points = np.concatenate([static, *parts])[None].astype(np.float32)
    instance = np.concatenate([np.zeros(40), np.ones(30), np.full(30, 2)])[None].astype(np.int32)
    target = np.zeros_like(points)
    for k in (1, 2):
        member = instance[0] == k
        target[0, member] = points[0, member].mean(0) - points[0, member]
    weights = (instance > 0).astype(np.float32)
    return jnp.asarray(points), jnp.asarray(target), jnp.asarray(instance), jnp.asarray(weights)


def test_votes_on_their_own_centroids_cost_nothing_and_drifting_ones_are_pushed_home():
    points, target, instance, weights = two_drawers(gap=0.3)
    assert float(separation_loss(points, target, target, instance, weights, MARGIN)) == pytest.approx(0.0, abs=1e-6)
    # part 1's votes drift 80 % of the way to part 2's centroid: inside the margin, so they cost
    drift = target + jnp.where((instance == 1)[..., None], jnp.array([0.0, 0.0, 0.24]), 0.0)
    loss = separation_loss(points, drift, target, instance, weights, MARGIN)
    assert float(loss) > 0.05
    grad = jax.grad(lambda o: separation_loss(points, o, target, instance, weights, MARGIN))(drift)
    assert np.all(np.isfinite(np.asarray(grad)))
    moved = drift - 0.5 * grad / jnp.maximum(jnp.abs(grad).max(), 1e-9) * 0.05
    assert float(separation_loss(points, moved, target, instance, weights, MARGIN)) < float(loss)
    # the gradient on part 1's votes points down, away from part 2, and static points get none
    assert float(jnp.sum(grad[0, 40:70, 2])) > 0  # descent moves them toward -z
    assert float(jnp.abs(grad[0, :40]).max()) == 0.0


def test_one_part_or_none_costs_nothing_and_masked_junk_never_reaches_it():
    points, target, instance, weights = two_drawers(gap=0.3)
    single = jnp.where(instance == 2, 1, instance)  # both parts labelled as one
    assert float(separation_loss(points, target + 0.2, target, single, weights, MARGIN)) == 0.0
    nothing = jnp.zeros_like(instance)
    value, grad = jax.value_and_grad(lambda o: separation_loss(points, o, target, nothing, nothing * 1.0, MARGIN))(
        target)
    assert float(value) == 0.0 and np.all(np.isfinite(np.asarray(grad)))
    junk = jnp.where((weights == 0)[..., None], jnp.nan, target)  # NaN on the static (weight 0) points
    value, grad = jax.value_and_grad(lambda o: separation_loss(points, o, target, instance, weights, MARGIN))(junk)
    assert np.isfinite(float(value)) and np.all(np.isfinite(np.asarray(grad)))


def test_the_loss_adds_it_only_when_asked():
    points, target, instance, weights = two_drawers(gap=0.3)
    cls = jnp.where(instance > 0, 2, 0)
    labels = PointLabels(cls=cls, instance=instance, offset=target, projection=target,
                         direction=jnp.zeros_like(target).at[..., 0].set(1.0))
    logits = jax.nn.one_hot(cls, 3) * 5.0
    drift = target + jnp.where((instance == 1)[..., None], jnp.array([0.0, 0.0, 0.24]), 0.0)
    output = NetOutput(logits, drift, target, labels.direction)
    plain, parts = articulation_loss(output, labels)
    assert "separation_loss" not in parts
    total, parts = articulation_loss(output, labels, points=points, separation_weight=2.0,
                                     separation_margin=MARGIN)
    assert float(parts["separation_loss"]) > 0.05
    np.testing.assert_allclose(float(total), float(plain) + 2.0 * float(parts["separation_loss"]), rtol=1e-5)
    with pytest.raises(ValueError, match="separation_weight"):
        articulation_loss(output, labels, separation_weight=1.0)


def test_train_config_checks_the_separation_settings():
    import dataclasses

    from gamma_jax.training.config import get_config

    config = get_config("smoke")
    assert config.separation_weight == 0.0
    with pytest.raises(ValueError, match="separation"):
        dataclasses.replace(config, separation_margin=0.0)


def test_the_vector_weights_scale_their_terms_and_default_to_the_authors_loss():
    points, target, instance, weights = two_drawers(gap=0.3)
    cls = jnp.where(instance > 0, 2, 0)
    direction = jnp.zeros_like(target).at[..., 0].set(1.0)
    labels = PointLabels(cls=cls, instance=instance, offset=target, projection=target, direction=direction)
    noise = jax.random.normal(jax.random.key(3), target.shape) * 0.05
    output = NetOutput(jax.nn.one_hot(cls, 3) * 2.0, target + noise, target - noise, direction + noise)
    plain, parts = articulation_loss(output, labels)
    seg, vectors = parts["seg_loss"], [parts[k] for k in ("offset_loss", "projection_loss", "direction_loss")]
    np.testing.assert_allclose(float(plain), float(seg + sum(vectors)), rtol=1e-6)
    total, weighted = articulation_loss(output, labels, offset_weight=3.0, projection_weight=0.5, direction_weight=0.0)
    np.testing.assert_allclose(float(total), float(seg + 3.0 * vectors[0] + 0.5 * vectors[1]), rtol=1e-6)
    assert float(weighted["offset_loss"]) == float(parts["offset_loss"])  # the metrics stay unscaled
    seg_only, _ = articulation_loss(output, labels, seg_only=True, offset_weight=3.0)
    np.testing.assert_allclose(float(seg_only), float(seg), rtol=1e-6)


def test_train_config_checks_the_vector_weights():
    import dataclasses

    from gamma_jax.training.config import get_config

    config = get_config("smoke")
    assert config.loss_weights()["offset_weight"] == 1.0 and config.loss_weights()["direction_weight"] == 1.0
    for name in ("offset_weight", "projection_weight", "direction_weight"):
        for bad in (-1.0, float("nan"), float("inf")):
            with pytest.raises(ValueError, match=name):
                dataclasses.replace(config, **{name: bad})
