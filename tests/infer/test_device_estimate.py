"""estimate_articulation with clusterer="jax" (gamma_jax.infer.device) against the host path (clusterer="sklearn")
on the same clouds and outputs: the same parts in the same order (joint types, point sets), axes and origins within
1e-4, confidences and type votes within 1e-5, the same messages on degenerate clouds; a vmapped batch equals the
clouds one by one; non-finite outputs are handled as on the host (those points are left out); and the fused
network + device clustering (`predict_batch` with the gpu preset) equals the host on real network outputs."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gamma_jax.infer import InferConfig, authors_config, estimate_articulation, estimate_batch, robust_config
from gamma_jax.infer.device import device_estimate_batch, device_tables
from gamma_jax.model.network import NetOutput
from gamma_jax.types import NUM_CLASSES, JointType
from tests.helpers.synthetic import noisy_outputs, synthetic_scene

N = 1024


def jax_config(config: InferConfig) -> InferConfig:
    return dataclasses.replace(config, clusterer="jax")  # no HDBSCAN split below: the device splits with DBSCAN only


def messy_outputs(sample: dict, seed: int = 2, features: int = 0) -> NetOutput:
    """Oracle outputs made hard: wide length and direction noise, 15 % of the directions sign-flipped, 5 % of the
    static points predicted moving and 3 % of the moving points given the other moving class."""
    rng = np.random.default_rng(seed)
    out = noisy_outputs(sample, seed=seed, length_noise=0.03, direction_noise=0.3, logit=2.0)
    n = len(sample["points"])
    cls = sample["cls"].astype(int).copy()
    static = np.flatnonzero(cls == 0)
    cls[rng.choice(static, len(static) // 20, replace=False)] = rng.integers(1, 3, len(static) // 20)
    moving = np.flatnonzero(sample["cls"] != 0)
    swap = rng.choice(moving, len(moving) // 33, replace=False)
    cls[swap] = 3 - cls[swap]
    logits = 3.0 * np.eye(NUM_CLASSES)[cls] + rng.normal(0.0, 0.5, (n, NUM_CLASSES))
    flip = np.where(rng.random(n) < 0.15, -1.0, 1.0)[:, None]
    point_features = rng.normal(size=(n, features)).astype(np.float32) if features else None
    return NetOutput(logits.astype(np.float32), np.asarray(out.offset, np.float32),
                     np.asarray(out.projection, np.float32), (np.asarray(out.direction) * flip).astype(np.float32),
                     point_features)


def assert_same_estimate(host, device, tolerance: float = 1e-4) -> None:
    assert device.message == host.message
    np.testing.assert_array_equal(device.point_class, host.point_class)
    assert len(device.parts) == len(host.parts)
    for ours, theirs in zip(device.parts, host.parts):
        assert ours.joint_type == theirs.joint_type
        np.testing.assert_array_equal(ours.point_indices, theirs.point_indices)
        np.testing.assert_allclose(ours.axis, theirs.axis, atol=tolerance)
        np.testing.assert_allclose(ours.origin, theirs.origin, atol=tolerance)
        assert abs(ours.confidence - theirs.confidence) < 1e-5 and abs(ours.type_vote - theirs.type_vote) < 1e-6
        if theirs.feature is None:
            assert ours.feature is None
        else:
            np.testing.assert_allclose(ours.feature, theirs.feature, atol=1e-5)


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene(N)


CONFIGS = {"default": InferConfig(split_fraction=0.0), "robust": dataclasses.replace(robust_config(), split_fraction=0.0),
           "authors": authors_config(), "joint-clustering": InferConfig(per_class=False, split_fraction=0.0),
           "subset": InferConfig(max_cluster_points=150, split_fraction=0.0),
           "moving-threshold": InferConfig(split_fraction=0.0, moving_threshold=0.3),
           "dbscan-split": InferConfig(split_method="dbscan", split_separation=0.1),
           "subset-dbscan-split": InferConfig(max_cluster_points=150, split_method="dbscan", split_separation=0.1)}


@pytest.mark.parametrize("name", list(CONFIGS))
def test_same_parts_as_the_host_on_noisy_and_messy_outputs(scene, name):
    config = CONFIGS[name]
    for outputs in (noisy_outputs(scene), messy_outputs(scene, features=4 if name == "default" else 0)):
        host = estimate_articulation(scene["points"], outputs, config=config)
        device = estimate_articulation(scene["points"], outputs, config=jax_config(config))
        assert host.parts, host.message
        assert_same_estimate(host, device)
    if name == "default":
        assert {part.joint_type for part in device.parts} >= {JointType.REVOLUTE, JointType.PRISMATIC}
        assert device.parts[0].feature.shape == (4,)


def test_batch_is_vmapped_and_equals_one_by_one():
    """Three clouds (different seeds, one with nothing moving) in one device call = the host, cloud by cloud."""
    scenes = [synthetic_scene(N, seed=s, door_angle_deg=20.0 + 15 * s) for s in range(3)]
    outputs = [messy_outputs(s, seed=10 + i) for i, s in enumerate(scenes)]
    outputs[2] = dataclasses.replace(outputs[2], seg_logits=np.tile(np.array([5.0, 0, 0], np.float32), (N, 1)))
    points = np.stack([s["points"] for s in scenes])
    stacked = NetOutput(*(np.stack([getattr(o, f) for o in outputs]) for f in
                          ("seg_logits", "offset", "projection", "direction")))
    config = jax_config(InferConfig(split_fraction=0.0))
    batch = estimate_batch(points, stacked, config=config)
    for b in range(3):
        assert_same_estimate(estimate_articulation(points[b], outputs[b]), batch[b])
        assert_same_estimate(estimate_articulation(points[b], outputs[b], config=config), batch[b], 0.0)
    assert batch[2].is_empty and batch[2].message.startswith("no moving points")
    raw = device_estimate_batch(points, stacked, device_tables(N, config), config)  # stays on the device, batched
    assert raw.axis.shape == (3, config.max_clusters, 3) and raw.part_label.shape == (3, N)


def test_non_finite_outputs_are_left_out_as_on_the_host(scene):
    outputs = noisy_outputs(scene)
    offset = np.array(outputs.offset, np.float32)
    direction = np.array(outputs.direction, np.float32)
    logits = np.array(outputs.seg_logits, np.float32)
    door = np.flatnonzero(scene["instance"] == 1)
    offset[door[:5]] = np.nan
    direction[door[5:8], 1] = np.inf
    logits[door[8:10]] = np.nan  # no finite logit: class 0 on both paths
    broken = dataclasses.replace(outputs, seg_logits=logits, offset=offset, direction=direction)
    host = estimate_articulation(scene["points"], broken)
    device = estimate_articulation(scene["points"], broken, config=jax_config(InferConfig(split_fraction=0.0)))
    assert_same_estimate(host, device)
    assert not np.isin(door[:10], np.concatenate([p.point_indices for p in device.parts])).any()
    assert all(np.all(np.isfinite(p.axis)) and np.all(np.isfinite(p.origin)) for p in device.parts)


def test_degenerate_clouds_give_the_host_messages(scene):
    config = jax_config(InferConfig(split_fraction=0.0))
    outputs = noisy_outputs(scene)
    static = dataclasses.replace(outputs, seg_logits=np.tile(np.array([5.0, 0, 0], np.float32), (N, 1)))
    rng = np.random.default_rng(0)
    scattered = dataclasses.replace(outputs, offset=rng.uniform(-2, 2, (N, 3)).astype(np.float32))
    nan_static = dataclasses.replace(static, offset=np.where(np.arange(N)[:, None] < 3, np.nan,
                                                            static.offset).astype(np.float32))
    for case in (static, scattered, nan_static):
        host = estimate_articulation(scene["points"], case)
        device = estimate_articulation(scene["points"], case, config=config)
        assert host.is_empty and host.message
        assert_same_estimate(host, device)
    assert estimate_articulation(np.zeros((0, 3)), NetOutput(*[np.zeros((0, 3))] * 4), config=config).message \
        == "empty cloud: no points"
    with pytest.raises(ValueError, match="offset has shape"):
        estimate_articulation(scene["points"], dataclasses.replace(outputs, offset=np.zeros((3, 3))), config=config)


def test_more_clusters_than_slots_warns_and_keeps_the_first(scene):
    config = InferConfig(max_clusters=1, split_fraction=0.0)
    outputs = noisy_outputs(scene)
    with pytest.warns(RuntimeWarning, match="2 clusters found, only the first 1 kept"):
        device = estimate_articulation(scene["points"], outputs, config=jax_config(config))
    host = estimate_articulation(scene["points"], outputs, config=config)
    first = min(host.parts, key=lambda part: part.joint_type)  # the host's first cluster: class 1 (revolute)
    assert len(device.parts) == 1
    np.testing.assert_array_equal(device.parts[0].point_indices, first.point_indices)


def test_config_validates_the_clusterer():
    with pytest.raises(ValueError, match="clusterer 'cuda'"):
        InferConfig(clusterer="cuda")
    with pytest.raises(ValueError):
        InferConfig(max_clusters=0)
    assert InferConfig(split_fraction=0.0).clusterer == "sklearn"


def test_fused_predict_with_the_shipped_cpu_weights_equals_the_host():
    """Real network outputs (the shipped 2048-point cpu weights on two synthetic cabinets, off their training
    distribution: 7-8 fragmented parts a cloud, with point features): `predict_batch` with the gpu preset (network,
    clustering and voting in one device call, its DBSCAN-made split included) = `predict` with the host clusterer
    and the same settings, cloud by cloud."""
    from gamma_jax.assets import checkpoint
    from gamma_jax.infer import gpu_config
    from gamma_jax.infer.predict import load_predictor, predict, predict_batch

    predictor = load_predictor(checkpoint("gamma_cpu"))
    if predictor.net_config.input_frame != "camera" or predictor.net_config.num_points != 2048:
        pytest.skip("expects the camera-frame 2048-point gamma_cpu weights")
    clouds = np.stack([synthetic_scene(2048, seed=seed)["points"] for seed in range(2)])
    fused = predict_batch(clouds, predictor, gpu_config())
    for cloud, ours in zip(clouds, fused):
        host = predict(cloud, predictor, dataclasses.replace(gpu_config(), clusterer="sklearn"))  # the same split
        assert len(host.parts) >= 3 and host.parts[0].feature is not None
        assert_same_estimate(host, ours)
