"""The articulation network: sampling ops against numpy references, network shapes and gradients, losses, bad input."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from gamma_jax.model import sampling
from gamma_jax.configs import ConfigError, from_dict, to_dict
from gamma_jax.model.config import NetConfig, architecture_dict, cpu_config, default_config, get_config
from gamma_jax.model.losses import ArticulationTargets, articulation_loss
from gamma_jax.model.network import (ArticulationNet, NetOutput, apply_model, check_cloud, count_parameters, forward,
                                     init_model)

DEFAULT_PARAMS = 1_942_249  # documented in gamma_jax/model/config.py
CPU_PARAMS = 492_617


# ------------------------------------------------------------------------------------------ numpy references

def fps_reference(points, num_samples):
    min_dist = np.full(len(points), np.inf, np.float32)
    chosen = [0]
    for _ in range(num_samples - 1):
        min_dist = np.minimum(min_dist, ((points - points[chosen[-1]]) ** 2).sum(-1))
        chosen.append(int(np.argmax(min_dist)))
    return np.array(chosen)


def ball_query_reference(points, centres, radius, num_samples):
    out = np.zeros((len(centres), num_samples), np.int64)
    for i, centre in enumerate(centres):
        hits = np.nonzero(((points - centre) ** 2).sum(-1) < np.float32(radius * radius))[0][:num_samples]
        if len(hits):
            out[i] = hits[0]
            out[i, :len(hits)] = hits
    return out


def three_nn_reference(queries, known, features):
    d2 = ((queries[:, None] - known[None]) ** 2).sum(-1)
    index = np.argsort(d2, axis=1, kind="stable")[:, :3]
    if index.shape[1] < 3:
        index = np.concatenate([index, np.repeat(index[:, :1], 3 - index.shape[1], axis=1)], axis=1)
    dist = np.sqrt(np.take_along_axis(d2, index, axis=1))
    weights = 1.0 / (dist + 1e-8)
    weights /= weights.sum(1, keepdims=True)
    return dist, index, (features[index] * weights[..., None]).sum(1)


def clouds_with_edge_cases(rng, num_points):
    """Uniform cloud, cloud with exact duplicates, grid (exact distance ties), surface-like flat cloud."""
    uniform = rng.uniform(-0.5, 0.5, (num_points, 3))
    duplicated = uniform.copy()
    duplicated[num_points // 2:] = duplicated[rng.integers(0, num_points // 2, num_points - num_points // 2)]
    grid = np.stack(np.meshgrid(*[np.arange(8) * 0.125 - 0.5] * 3, indexing="ij"), -1).reshape(-1, 3)
    grid = grid[rng.permutation(len(grid))[:num_points]]
    flat = uniform.copy()
    flat[:, 2] = 0.0
    return np.stack([uniform, duplicated, grid, flat]).astype(np.float32)


# ----------------------------------------------------------------------------------------------- sampling ops

@pytest.mark.parametrize("unroll", [1, 8])
def test_fps_loop_matches_numpy_reference(unroll):
    clouds = clouds_with_edge_cases(np.random.default_rng(0), 300)
    got = np.asarray(jax.jit(lambda x: sampling.fps_loop(x, 96, unroll=unroll))(clouds))
    for cloud, indices in zip(clouds, got):
        np.testing.assert_array_equal(indices, fps_reference(cloud, 96))
    assert len(set(got[0])) == 96 and got[0, 0] == 0


@pytest.mark.parametrize("use_argmax", [True, False])
def test_fps_fused_kernel_matches_reference_in_interpret_mode(use_argmax):
    clouds = clouds_with_edge_cases(np.random.default_rng(1), 200)
    got = np.asarray(sampling.fps_fused(jnp.asarray(clouds), 40, interpret=True, use_argmax=use_argmax))
    for cloud, indices in zip(clouds, got):
        np.testing.assert_array_equal(indices, fps_reference(cloud, 40))


def test_fps_degenerate_clouds():
    same = np.zeros((1, 16, 3), np.float32)  # every distance ties at zero: the lowest index (0) keeps winning
    np.testing.assert_array_equal(np.asarray(sampling.fps_loop(same, 4)), [[0, 0, 0, 0]])
    two = np.array([[[0, 0, 0], [1e-3, 0, 0], [0.4, 0, 0], [0, 0, 0]]], np.float32)
    np.testing.assert_array_equal(np.asarray(sampling.fps_loop(two, 4)), [fps_reference(two[0], 4)])
    with pytest.raises(ValueError, match="cannot sample"):
        sampling.farthest_point_sample(same, 17)


def test_fps_modes():
    clouds = clouds_with_edge_cases(np.random.default_rng(2), 512)[:2]
    exact = np.asarray(sampling.farthest_point_sample(clouds, 64, mode="exact"))
    fused = np.asarray(sampling.farthest_point_sample(clouds, 64, mode="fused"))  # CPU: falls back to the loop
    np.testing.assert_array_equal(exact, fused)
    strided = np.asarray(sampling.farthest_point_sample(clouds, 64, mode="strided", strided_min_points=256))
    stride = 512 // (2 * 64)
    for cloud, indices in zip(clouds, strided):
        np.testing.assert_array_equal(indices, fps_reference(cloud[::stride], 64) * stride)
    below = np.asarray(sampling.farthest_point_sample(clouds, 64, mode="strided", strided_min_points=4096))
    np.testing.assert_array_equal(below, exact)  # small inputs stay exact
    with pytest.raises(ValueError, match="unknown fps mode"):
        sampling.farthest_point_sample(clouds, 8, mode="random")


def _assert_radius_margin(points, centres, radius, margin=2e-8):
    d2 = ((centres[:, None] - points[None]) ** 2).sum(-1)
    assert np.abs(d2 - radius * radius).min() > margin, "test cloud too close to the radius: pick another seed"


@pytest.mark.parametrize("method", sorted(sampling.BALL_QUERY_METHODS))
def test_ball_query_matches_numpy_reference(method):
    rng = np.random.default_rng(3)
    clouds = clouds_with_edge_cases(rng, 400)
    clouds[2] += 0.01  # shift the grid off the radii's exact distances
    centres = clouds[:, :64].copy()
    centres[:, 60:] = rng.uniform(2.0, 3.0, (4, 4, 3))  # far from everything: no hit, all zeros
    radii, counts = (0.05, 0.13, 0.3), (4, 16, 32)
    got = jax.jit(lambda p, c: sampling.ball_query(p, c, radii, counts, method=method))(clouds, centres)
    for radius, count, indices in zip(radii, counts, got):
        assert indices.shape == (4, 64, count) and indices.dtype == jnp.int32
        for b in range(4):
            if b != 1:  # duplicates sit at distance zero, never near a radius
                _assert_radius_margin(clouds[b], centres[b], radius)
            np.testing.assert_array_equal(np.asarray(indices[b]),
                                          ball_query_reference(clouds[b], centres[b], radius, count))
    assert np.all(np.asarray(got[2])[:, 60:] == 0)


def test_ball_query_more_samples_than_points_and_chunking():
    rng = np.random.default_rng(4)
    points = rng.uniform(-0.5, 0.5, (2, 12, 3)).astype(np.float32)
    query = jax.jit(sampling.ball_query, static_argnums=(2, 3), static_argnames="max_pairs")  # as the network runs it
    got = np.asarray(query(points, points[:, :5], 2.0, 20))  # every point is a hit, k > N
    np.testing.assert_array_equal(got[0, 0], list(range(12)) + [0] * 8)
    cloud = rng.uniform(-0.5, 0.5, (3, 500, 3)).astype(np.float32)
    centres = cloud[:, :77]
    whole = query(cloud, centres, (0.1, 0.2), (8, 16))
    chunked = query(cloud, centres, (0.1, 0.2), (8, 16), max_pairs=3 * 500 * 10)  # 8 chunks
    for a, b in zip(whole, chunked):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))


@pytest.mark.parametrize("method", ["top_k", "argmin"])
def test_gather_and_three_nn_interpolation_match_numpy(method):
    rng = np.random.default_rng(5)
    queries = rng.uniform(-0.5, 0.5, (2, 300, 3)).astype(np.float32)
    known = rng.uniform(-0.5, 0.5, (2, 40, 3)).astype(np.float32)
    known[:, 20:30] = known[:, 10:20]  # duplicated known points: equal distances, lower index first
    features = rng.normal(size=(2, 40, 7)).astype(np.float32)
    # jitted, as the network runs them (op by op this test paid for ~70 one-op compiles)
    nearest = jax.jit(sampling.three_nn, static_argnames=("max_pairs", "method"))
    interpolate = jax.jit(sampling.three_nn_interpolate)
    dist, index = nearest(queries, known, max_pairs=2 * 40 * 64, method=method)  # chunked
    out = interpolate(queries, known, features)
    for b in range(2):
        ref_dist, ref_index, ref_out = three_nn_reference(queries[b], known[b], features[b])
        np.testing.assert_array_equal(np.asarray(index[b]), ref_index)
        np.testing.assert_allclose(np.asarray(dist[b]), ref_dist, rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(np.asarray(out[b]), ref_out, rtol=1e-4, atol=1e-5)
    gathered = sampling.gather_points(features, index)
    np.testing.assert_array_equal(np.asarray(gathered[1]), features[1][np.asarray(index[1])])
    # fewer than three known points: the nearest repeats, and a single known point is copied everywhere
    two = interpolate(queries, known[:, :2], features[:, :2])
    np.testing.assert_allclose(np.asarray(two[0]), three_nn_reference(queries[0], known[0, :2], features[0, :2])[2],
                               rtol=1e-4, atol=1e-5)
    one = interpolate(queries, known[:, :1], features[:, :1])
    np.testing.assert_allclose(np.asarray(one), np.broadcast_to(features[:, :1], (2, 300, 7)), rtol=1e-5)


# ------------------------------------------------------------------------------------------------ configs

def test_configs_serialise_and_validate():
    for name in ("cpu", "gpu", "authors"):
        config = get_config(name)
        data = json.loads(json.dumps(to_dict(config)))
        assert from_dict(NetConfig, data) == config
    assert get_config("authors") == default_config() and default_config().num_points == 10000
    fused = dataclasses.replace(default_config(), fps="fused", ball_query="top_k")
    assert architecture_dict(fused) == architecture_dict(default_config()) and fused != default_config()
    assert architecture_dict(cpu_config()) != architecture_dict(default_config())
    assert default_config().fps == "exact" and cpu_config().num_points == 2048
    with pytest.raises(ValueError, match="unknown net config"):
        get_config("tpu")
    with pytest.raises(ValueError, match="fps must be one of"):
        dataclasses.replace(cpu_config(), fps="fastest")
    with pytest.raises(ValueError, match="one FP MLP per SA level"):
        dataclasses.replace(cpu_config(), fp_mlps=((8,),))
    with pytest.raises(ConfigError, match="surprise"):
        from_dict(NetConfig, {**to_dict(cpu_config()), "surprise": 1})


@pytest.mark.parametrize("config, expected", [(default_config(), DEFAULT_PARAMS), (cpu_config(), CPU_PARAMS)],
                         ids=["default", "cpu"])
def test_parameter_count_and_output_shapes(config, expected):
    points = jax.ShapeDtypeStruct((2, config.num_points, 3), jnp.float32)
    variables = jax.eval_shape(lambda k, x: ArticulationNet(config).init({"params": k}, x), jax.random.key(0), points)
    params = count_parameters(variables["params"])
    assert params == expected
    if config == default_config():
        assert 1.90e6 <= params <= 1.97e6  # "about 1.9 M" (authors' network with GAMMA's heads)
    out = jax.eval_shape(lambda v, x: ArticulationNet(config).apply(v, x), variables, points)
    n = config.num_points
    assert out.seg_logits.shape == (2, n, 3)
    assert out.offset.shape == out.projection.shape == out.direction.shape == (2, n, 3)
    assert out.point_features.shape == (2, n, config.head_width)
    assert out.global_feature.shape == (2, config.sa_levels[-1].out_features)
    assert set(variables) == {"params", "batch_stats"}


# ---------------------------------------------------------------------------------------- network on CPU

SMALL_N = 512  # cpu_config needs >= 256 points (its first SA level's centroids)


def random_targets(rng, batch, num_points, moving=True):
    cls = rng.integers(0, 3, (batch, num_points)) if moving else np.zeros((batch, num_points), np.int64)
    direction = rng.normal(size=(batch, num_points, 3))
    direction /= np.linalg.norm(direction, axis=-1, keepdims=True)
    return ArticulationTargets(cls=jnp.asarray(cls, jnp.int32),
                               offset=jnp.asarray(rng.normal(size=(batch, num_points, 3)) * 0.2, jnp.float32),
                               projection=jnp.asarray(rng.normal(size=(batch, num_points, 3)) * 0.2, jnp.float32),
                               direction=jnp.asarray(direction, jnp.float32))


@pytest.fixture(scope="module")
def cpu_network():
    config = cpu_config()
    variables = init_model(config, jax.random.key(0), SMALL_N)
    rng = np.random.default_rng(6)
    points = jnp.asarray(rng.uniform(-0.5, 0.5, (2, SMALL_N, 3)), jnp.float32)
    targets = random_targets(rng, 2, SMALL_N)

    @jax.jit
    def run(variables, points, key):
        def losses(params):  # (full loss, seg-only loss) from one forward pass
            out, stats = forward(config, {"params": params, "batch_stats": variables["batch_stats"]}, points,
                                 train=True, dropout_key=key)
            both = [articulation_loss(out, targets, seg_only=seg_only)[0] for seg_only in (False, True)]
            return jnp.stack(both), (jnp.stack(both), out, stats)
        # both gradients as one vmapped backward pass (jacrev): one program to compile, not two
        jacobian, (values, out, stats) = jax.jacrev(losses, has_aux=True)(variables["params"])
        grads, seg_grads = (jax.tree.map(lambda g, i=i: g[i], jacobian) for i in (0, 1))
        return values[0], out, stats, grads, seg_grads

    return config, variables, points, run(variables, points, jax.random.key(1))


@pytest.mark.slow
def test_cpu_network_forward_and_gradients_are_finite(cpu_network):
    config, variables, points, (loss, out, stats, grads, _) = cpu_network
    assert isinstance(out, NetOutput) and out.seg_logits.shape == (2, SMALL_N, 3)
    assert np.isfinite(float(loss)) and float(loss) > 0
    for leaf in jax.tree.leaves(out):
        assert np.all(np.isfinite(np.asarray(leaf)))
    for vector in (out.offset, out.projection, out.direction):
        assert np.abs(np.asarray(vector)).max() < 1.0  # tanh heads
    leaves = jax.tree.leaves(grads)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in leaves)
    assert sum(float(jnp.abs(g).sum()) for g in leaves) > 0
    first_layer = grads["backbone"]["sa_1"]["scale_0"]["dense_0"]["kernel"]
    assert float(jnp.abs(first_layer).sum()) > 0  # the gradient reaches the bottom of the backbone
    moved = jax.tree.map(lambda a, b: float(jnp.abs(a - b).max()), stats, variables["batch_stats"])
    assert max(jax.tree.leaves(moved)) > 0  # training updates the running statistics


@pytest.mark.slow
def test_seg_only_gives_vector_heads_no_gradient(cpu_network):
    *_, (_, _, _, grads, seg_grads) = cpu_network
    for head in ("offset_head", "projection_head", "direction_head", "offset_dense_0", "joint_dense_1"):
        assert all(float(jnp.abs(g).max()) == 0.0 for g in jax.tree.leaves(seg_grads[head]))
        assert any(float(jnp.abs(g).max()) > 0.0 for g in jax.tree.leaves(grads[head]))
    assert float(jnp.abs(seg_grads["seg_head"]["kernel"]).max()) > 0


@pytest.mark.slow
def test_apply_model_inference_is_deterministic_and_unbatched(cpu_network):
    config, variables, points, _ = cpu_network
    first = apply_model(config, variables, np.asarray(points))
    again = apply_model(config, variables, np.asarray(points))
    np.testing.assert_array_equal(np.asarray(first.seg_logits), np.asarray(again.seg_logits))
    single = apply_model(config, variables, np.asarray(points[1], np.float64))  # (N, 3), float64 accepted
    assert single.seg_logits.shape == (SMALL_N, 3) and single.global_feature.shape == (config.sa_levels[-1].out_features,)
    np.testing.assert_allclose(np.asarray(single.offset), np.asarray(first.offset[1]), rtol=1e-4, atol=1e-5)


# --------------------------------------------------------------------------------------------------- losses

def _output_from(targets, logits_scale=10.0, wrong=False):
    cls = np.asarray(targets.cls)
    labels = (cls + 1) % 3 if wrong else cls
    logits = jax.nn.one_hot(labels, 3) * logits_scale
    sign = -1.0 if wrong else 1.0
    zeros = jnp.zeros(cls.shape + (8,))
    return NetOutput(logits, sign * targets.offset, sign * targets.projection, sign * targets.direction, zeros,
                     zeros[:, 0])


# the loss as training runs it, jitted: op by op, each of these tests paid for ~50 one-op compiles
jitted_loss = jax.jit(articulation_loss, static_argnames="seg_only")


def test_loss_prefers_the_right_answer():
    targets = random_targets(np.random.default_rng(7), 2, 64)
    right, right_metrics = jitted_loss(_output_from(targets), targets)
    wrong, wrong_metrics = jitted_loss(_output_from(targets, wrong=True), targets)
    assert float(right) < float(wrong)
    assert float(right_metrics["accuracy"]) == 1.0 and float(wrong_metrics["accuracy"]) == 0.0
    for part in ("offset_loss", "projection_loss", "direction_loss"):
        assert float(right_metrics[part]) == pytest.approx(-1.0, abs=1e-5)  # L1 0, cosine 1
        assert float(wrong_metrics[part]) > 0.5
    assert float(right_metrics["focal_loss"]) < 1e-6 and float(right_metrics["dice_loss"]) < 1e-3


def test_loss_without_moving_points_is_finite_and_vector_free():
    targets = random_targets(np.random.default_rng(8), 2, 64, moving=False)
    targets = targets.replace(offset=jnp.full_like(targets.offset, jnp.nan))  # junk on static points is ignored
    output = _output_from(targets).replace(offset=jnp.zeros_like(targets.offset))
    loss, metrics = jitted_loss(output, targets)
    assert np.isfinite(float(loss))
    assert all(float(metrics[k]) == 0.0 for k in ("offset_loss", "projection_loss", "direction_loss"))
    grads = jax.jit(jax.grad(lambda o: articulation_loss(o, targets)[0]))(output)
    assert all(np.all(np.isfinite(np.asarray(g))) for g in jax.tree.leaves(grads))
    assert float(jnp.abs(grads.offset).max()) == 0.0


def test_seg_only_loss_ignores_vector_outputs_and_valid_mask_removes_points():
    rng = np.random.default_rng(9)
    targets = random_targets(rng, 2, 64)
    output = _output_from(targets, logits_scale=1.0).replace(offset=jnp.asarray(rng.normal(size=(2, 64, 3))))
    grads = jax.jit(jax.grad(lambda o: articulation_loss(o, targets, seg_only=True)[0]))(output)
    for g in (grads.offset, grads.projection, grads.direction):
        assert float(jnp.abs(g).max()) == 0.0
    assert float(jnp.abs(grads.seg_logits).max()) > 0
    seg_only, metrics = jitted_loss(output, targets, seg_only=True)
    assert float(seg_only) == pytest.approx(float(metrics["seg_loss"]))
    assert float(metrics["offset_loss"]) != 0.0  # still reported
    valid = np.ones((2, 64), bool)
    valid[:, 32:] = False
    scrambled = output.replace(seg_logits=output.seg_logits.at[:, 32:].set(jnp.asarray(rng.normal(size=(2, 32, 3)))),
                               offset=output.offset.at[:, 32:].set(jnp.nan))
    a = jitted_loss(output, targets, valid=valid)[0]
    b = jitted_loss(scrambled, targets, valid=valid)[0]
    assert float(a) == pytest.approx(float(b), rel=1e-6) and np.isfinite(float(b))


# ------------------------------------------------------------------------------------------------ bad input

@pytest.mark.parametrize("points, message", [
    (np.zeros((2, 300, 2), np.float32), "3 coordinates"),
    (np.zeros((2, 3, 300, 3), np.float32), "rank 4"),
    (np.zeros((300,), np.float32), "rank 1"),
    (np.zeros((0, 300, 3), np.float32), "empty batch"),
    (np.zeros((2, 100, 3), np.float32), "at least 256 points"),
    (np.zeros((2, 300, 3), np.int32), "floating point"),
    (np.zeros((2, 300, 3), bool), "floating point"),
    (np.full((2, 300, 3), np.nan, np.float32), "NaN or inf"),
    (np.where(np.arange(900).reshape(1, 300, 3) == 7, np.inf, 0.0), "NaN or inf"),
    (np.full((1, 300, 3), 50.0, np.float32), "normalised"),
    ([[0.0, 0.0], [0.0]], "array of shape"),
], ids=["xy", "rank4", "rank1", "empty", "few", "int", "bool", "nan", "inf", "scale", "ragged"])
def test_bad_clouds_raise_clear_errors(points, message):
    config = cpu_config()
    with pytest.raises(ValueError, match=message):
        check_cloud(points, config)
    with pytest.raises(ValueError, match=message):
        apply_model(config, {}, points)  # rejected before any variable is touched


def test_check_cloud_refuses_tracers_and_init_refuses_small_clouds():
    config = cpu_config()
    with pytest.raises(ValueError, match="outside jit"):
        jax.jit(lambda x: check_cloud(x, config))(jnp.zeros((1, 300, 3)))
    with pytest.raises(ValueError, match="at least 256"):
        init_model(config, jax.random.key(0), 100)
    ok = check_cloud(np.zeros((300, 3), np.float64), config)
    assert ok.dtype == np.float32 and ok.shape == (300, 3)
    assert isinstance(dataclasses.replace(config), NetConfig)
