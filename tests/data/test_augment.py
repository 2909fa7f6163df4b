"""Sensor noise and training augmentation: identity when off, noise statistics, label-aligned dropout, and targets
recomputed so that p + o stays on the part centroid and p + v on the joint axis."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gamma_jax.data.augment import (AugmentConfig, SensorConfig, apply_sensor, augment, dropout_index,
                                    random_dropout)
from gamma_jax.data.sample import Sample
from gamma_jax.sim.labels import label_points

B, N = 6, 2000
# part 1: revolute door hinge (vertical axis through (0.3, 0, 2)); part 2: prismatic drawer sliding along -z
PART_TYPE = np.array([1, 2])
PART_AXIS = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0]])
PART_ORIGIN = np.array([[0.3, 0.0, 2.0], [0.0, 0.0, 0.0]])


def labelled_batch(seed: int = 0, batch: int = B) -> Sample:
    """Camera-frame clouds 1.5-3 m in front of the camera with real labels from `label_points` (three geoms:
    static body, door, drawer); a per-cloud weight that must pass through untouched."""
    rng = np.random.default_rng(seed)
    clouds = []
    for _ in range(batch):
        points = rng.uniform([-0.5, -0.5, 1.5], [0.5, 0.5, 3.0], (N, 3)).astype(np.float32)
        geom = rng.integers(0, 3, N)
        labels = label_points(jnp.asarray(points), jnp.ones(N, bool), jnp.asarray(geom), jnp.array([0, 1, 2]),
                              jnp.asarray(PART_TYPE), jnp.asarray(PART_AXIS, jnp.float32),
                              jnp.asarray(PART_ORIGIN, jnp.float32))
        clouds.append({"points": points, "cls": labels.cls, "instance": labels.instance, "offset": labels.offset,
                       "projection": labels.projection, "direction": labels.direction})
    stacked = {key: jnp.stack([c[key] for c in clouds]) for key in clouds[0]}
    return Sample.from_arrays(stacked).replace(weight=jnp.arange(batch, dtype=jnp.float32))


def arrays(sample: Sample) -> dict:
    """Points and labels by name, and the weight."""
    return {**sample.as_arrays(), "weight": sample.weight}


@pytest.fixture(scope="module")
def batch():
    return labelled_batch()


def test_off_is_identity(batch):
    key = jax.random.key(0)
    assert apply_sensor(batch, key, SensorConfig.off()) is batch
    assert augment(batch, key, AugmentConfig.off()) is batch
    assert not SensorConfig().enabled and not AugmentConfig().enabled
    assert SensorConfig.realistic().enabled and AugmentConfig.paper().enabled
    jitted = jax.jit(augment, static_argnums=2)(batch, key, AugmentConfig.off())
    for name, value in arrays(batch).items():
        np.testing.assert_array_equal(arrays(jitted)[name], value)


def test_depth_noise_follows_the_sensor_model_along_rays(batch):
    config = SensorConfig(depth_noise_base=0.004, depth_noise_quadratic=0.003, dropout=0.0)
    noisy = jax.jit(apply_sensor, static_argnums=2)(batch, jax.random.key(1), config)
    p, q = np.asarray(batch.points, np.float64), np.asarray(noisy.points, np.float64)
    z = p[..., 2]
    standardised = (q[..., 2] - z) / (config.depth_noise_base + config.depth_noise_quadratic * z**2)
    assert abs(standardised.mean()) < 0.03
    assert standardised.std() == pytest.approx(1.0, rel=0.03)
    # the noise grows with depth like a + b z^2: far points move more than near ones
    near, far = z < 1.8, z > 2.7
    assert np.abs(q[..., 2] - z)[far].mean() > 1.8 * np.abs(q[..., 2] - z)[near].mean()
    # every point stays on its own camera ray (the pixel does not move)
    cross = np.linalg.norm(np.cross(p, q), axis=-1) / np.linalg.norm(p, axis=-1) ** 2
    assert cross.max() < 1e-5
    np.testing.assert_array_equal(noisy.labels.cls, batch.labels.cls)
    np.testing.assert_array_equal(noisy.weight, batch.weight)


def test_partial_noise_statistics_match_the_paper_config():
    batch = labelled_batch(seed=1, batch=64)
    config = AugmentConfig(noise_std=0.03, noise_fraction=(0.05, 0.3), drop_fraction=0.0)
    out = jax.jit(augment, static_argnums=2)(batch, jax.random.key(2), config)
    delta = np.asarray(out.points - batch.points)
    moved = np.any(delta != 0, axis=-1)
    share = moved.mean(axis=1)
    assert share.min() > 0.05 - 0.02 and share.max() < 0.3 + 0.02
    assert share.mean() == pytest.approx(0.175, abs=0.03)
    assert share.std() > 0.04  # the fraction really varies from cloud to cloud
    assert delta[moved].std() == pytest.approx(0.03, rel=0.03)
    np.testing.assert_array_equal(out.labels.instance, batch.labels.instance)


def test_dropout_keeps_shapes_and_label_alignment(batch):
    out = jax.jit(random_dropout, static_argnums=2)(batch, jax.random.key(3), 0.1)
    before, after = arrays(batch), arrays(out)
    for name in before:
        assert after[name].shape == before[name].shape and after[name].dtype == before[name].dtype
    np.testing.assert_array_equal(out.weight, batch.weight)
    for b in range(B):
        rows_in = np.concatenate([np.asarray(value[b]).reshape(N, -1).astype(np.float64)
                                  for value in batch.as_arrays().values()], 1)
        rows_out = np.concatenate([np.asarray(value[b]).reshape(N, -1).astype(np.float64)
                                   for value in out.as_arrays().values()], 1)
        # each output point (with all its labels) is an input point; 10% were replaced by duplicates of kept ones
        match = (rows_out[:, None, :] == rows_in[None, :, :]).all(-1)
        assert match.any(1).all()
        source = match.argmax(1)
        kept = source == np.arange(N)
        assert kept.sum() == N - 200
        assert len(np.unique(source)) == N - 200
        assert np.isin(source[~kept], source[kept]).all()
    index = dropout_index(jax.random.key(4), 10, 0.0)
    np.testing.assert_array_equal(index, np.arange(10))


@pytest.mark.parametrize("which", ["sensor", "augment"])
def test_recomputed_targets_keep_centroid_and_axis(batch, which):
    key = jax.random.key(5)
    if which == "sensor":
        out = apply_sensor(batch, key, SensorConfig(depth_noise_base=0.02, depth_noise_quadratic=0.01, dropout=0.1))
    else:
        out = augment(batch, key, AugmentConfig(noise_std=0.05, noise_fraction=(0.5, 0.9), drop_fraction=0.1))
    p0, o0, v0 = (np.asarray(x, np.float64) for x in (batch.points, batch.labels.offset, batch.labels.projection))
    p, o, v, d = (np.asarray(x, np.float64) for x in (out.points, out.labels.offset, out.labels.projection,
                                                        out.labels.direction))
    inst, inst0 = np.asarray(out.labels.instance), np.asarray(batch.labels.instance)
    moved = np.linalg.norm(p - p0, axis=-1) > 1e-4
    assert moved.mean() > 0.3  # most points really moved (those not refilled)
    for b in range(B):
        for part in (1, 2):
            mask, mask0 = inst[b] == part, inst0[b] == part
            centroid = (p0[b] + o0[b])[mask0][0]
            np.testing.assert_allclose(p[b][mask] + o[b][mask], np.broadcast_to(centroid, (mask.sum(), 3)),
                                       atol=2e-5)
            foot = p[b][mask] + v[b][mask]
            axis = PART_AXIS[part - 1]
            through = PART_ORIGIN[0] if part == 1 else centroid  # prismatic axes go through the visible centroid
            distance_to_line = np.linalg.norm(np.cross(foot - through, axis), axis=-1)
            assert distance_to_line.max() < 2e-5, (part, distance_to_line.max())
            np.testing.assert_allclose(np.abs(v[b][mask] @ axis), 0.0, atol=2e-5)  # still perpendicular
        static = inst[b] == 0
        assert np.all(o[b][static] == 0) and np.all(v[b][static] == 0) and np.all(d[b][static] == 0)
