"""Inference: DBSCAN grouping + voting on synthetic oracle outputs of a door-and-drawer scene, degenerate clouds,
and the robust axis estimator against the authors' median on noisy directions with outliers."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

from gamma_jax import kinematics
from gamma_jax.infer import (ArticulationEstimate, InferConfig, PartEstimate, authors_config, estimate_articulation,
                             estimate_batch, robust_config)
from gamma_jax.infer.cluster import median_axis, principal_axis
from gamma_jax.model.network import NetOutput
from gamma_jax.types import NUM_CLASSES, JointType
from tests.helpers.synthetic import noisy_outputs, panel, synthetic_scene


@pytest.fixture(scope="module")
def scene():
    return synthetic_scene()


@pytest.mark.parametrize("config", [InferConfig(), robust_config(), authors_config(), InferConfig(per_class=False)],
                         ids=["default", "robust", "authors", "joint-clustering"])
def test_noisy_oracle_finds_door_and_drawer(scene, config):
    estimate = estimate_articulation(scene["points"], noisy_outputs(scene), config=config)
    assert estimate.message == ""
    assert len(estimate.parts) == 2
    by_type = {part.joint_type: part for part in estimate.parts}
    assert set(by_type) == {JointType.REVOLUTE, JointType.PRISMATIC}
    for k, joint_type in ((0, JointType.REVOLUTE), (1, JointType.PRISMATIC)):
        part = by_type[joint_type]
        true_indices = np.flatnonzero(scene["instance"] == k + 1)
        assert np.array_equal(np.sort(part.point_indices), true_indices)
        assert abs(np.linalg.norm(part.axis) - 1.0) < 1e-9
        assert float(kinematics.axis_angle_error_unfolded_deg(part.axis, scene["part_axis"][k])) < 3.0
        assert part.type_vote == 1.0 and 0.9 < part.confidence <= 1.0
    door = by_type[JointType.REVOLUTE]
    assert float(kinematics.line_distance(door.origin, door.axis, scene["part_origin"][0],
                                          scene["part_axis"][0])) < 0.01
    # the origin is returned as the axis line's point beside the part (nearest its centroid)
    door_centre = scene["points"][scene["instance"] == 1].mean(axis=0)
    assert abs(door.origin[1] - door_centre[1]) < 0.02
    assert np.array_equal(estimate.point_class, scene["cls"])


def test_clusters_two_doors_of_the_same_class_apart():
    """A second door mirrored across x = 0 (a double-door cabinet): same class, its own cluster."""
    left = synthetic_scene(seed=3)
    mirror = np.array([-1.0, 1.0, 1.0], np.float32)
    door = left["instance"] == 1
    sample = {
        "points": np.concatenate([left["points"], left["points"][door] * mirror]),
        "cls": np.concatenate([left["cls"], left["cls"][door]]),
        "offset": np.concatenate([left["offset"], left["offset"][door] * mirror]),
        "projection": np.concatenate([left["projection"], left["projection"][door] * mirror]),
        "direction": np.concatenate([left["direction"], left["direction"][door] * mirror]),
    }
    logits = 5.0 * np.eye(NUM_CLASSES)[sample["cls"].astype(int)]
    estimate = estimate_articulation(sample["points"], NetOutput(logits, sample["offset"], sample["projection"],
                                                                 sample["direction"]))
    assert sorted(part.joint_type for part in estimate.parts) == [1, 1, 2]


def test_point_features_are_averaged_per_part(scene):
    features = np.stack([scene["instance"].astype(float), np.ones(len(scene["points"]))], axis=1)
    estimate = estimate_articulation(scene["points"], noisy_outputs(scene).replace(point_features=features))
    for part in estimate.parts:
        expected = 1.0 if part.joint_type == JointType.REVOLUTE else 2.0
        np.testing.assert_allclose(part.feature, [expected, 1.0])


def test_no_moving_points_gives_empty_estimate_with_message(scene):
    outputs = noisy_outputs(scene)
    static_logits = np.tile([5.0, 0.0, 0.0], (len(outputs.seg_logits), 1))
    estimate = estimate_articulation(scene["points"], outputs.replace(seg_logits=static_logits))
    assert estimate.is_empty and "no moving points" in estimate.message
    assert estimate.point_class.shape == (len(static_logits),) and not estimate.point_class.any()


def test_empty_cloud_gives_empty_estimate():
    empty = np.zeros((0, 3))
    estimate = estimate_articulation(empty, NetOutput(empty, empty, empty, empty))
    assert estimate.is_empty and "empty cloud" in estimate.message and estimate.num_points == 0
    assert estimate_articulation([], NetOutput([], [], [], [])).is_empty


def test_scattered_moving_points_give_no_cluster():
    rng = np.random.default_rng(5)
    n = 2048
    points = rng.uniform(-1.0, 1.0, (n, 3))
    logits = np.tile([0.0, 5.0, 0.0], (n, 1))
    # features p + v, p + o spread uniformly over a 6-D box of side ~4 in normalised units: no dense core
    offset, projection = rng.uniform(-1, 1, (n, 3)), rng.uniform(-1, 1, (n, 3))
    estimate = estimate_articulation(points, NetOutput(logits, offset, projection, rng.normal(size=(n, 3))))
    assert estimate.is_empty and "DBSCAN" in estimate.message


def test_too_few_moving_points_and_bad_shapes(scene):
    outputs = noisy_outputs(scene)
    few = np.tile([5.0, 0.0, 0.0], (len(outputs.seg_logits), 1))
    few[:3] = [0.0, 5.0, 0.0]
    assert estimate_articulation(scene["points"], outputs.replace(seg_logits=few)).is_empty
    with pytest.raises(ValueError, match="offset"):
        estimate_articulation(scene["points"], outputs.replace(offset=outputs.offset[:10]))
    with pytest.raises(TypeError, match="NetOutput"):
        estimate_articulation(scene["points"], (outputs.seg_logits, outputs.offset, outputs.projection))


def test_min_samples_scales_with_cloud_size():
    config = InferConfig()
    assert config.min_samples(10000) == 100
    assert config.min_samples(2048) == 20
    assert config.min_samples(100) == config.min_samples_floor
    with pytest.raises(ValueError):
        InferConfig(axis_estimator="mean")


def test_estimate_batch_and_json_round_trip(scene):
    outputs = jax.tree.map(lambda value: np.stack([value, value]), noisy_outputs(scene))
    estimates = estimate_batch(np.stack([scene["points"]] * 2), outputs)
    assert len(estimates) == 2 and all(len(e.parts) == 2 for e in estimates)
    restored = ArticulationEstimate.from_json(estimates[0].to_json())
    assert json.loads(restored.to_json()) == json.loads(estimates[0].to_json())
    assert isinstance(restored.parts[0], PartEstimate)
    np.testing.assert_allclose(restored.parts[0].axis, estimates[0].parts[0].axis)
    np.testing.assert_array_equal(restored.instance_labels(), estimates[0].instance_labels())
    nothing = NetOutput(*[np.zeros((0, 3))] * 4)
    empty = ArticulationEstimate.from_json(estimate_articulation(np.zeros((0, 3)), nothing).to_json())
    assert empty.is_empty and empty.message


def _noisy_directions(rng, axis, count=400):
    """Inliers: axis + N(0, 0.25) per component, a quarter sign-flipped; 25% outliers along a wrong direction."""
    inliers = axis + rng.normal(0.0, 0.25, (count, 3))
    inliers[: count // 4] *= -1.0
    wrong = np.array([1.0, 0.0, 0.0])
    outliers = wrong + rng.normal(0.0, 0.1, (count // 3, 3))
    return np.concatenate([inliers, outliers])


def test_principal_axis_beats_median_on_noisy_directions_with_outliers():
    rng = np.random.default_rng(11)
    errors = {"median": [], "principal": []}
    signs_right = 0
    for _ in range(20):
        axis = np.array([0.0, np.cos(0.3), np.sin(0.3)])
        directions = _noisy_directions(rng, axis)
        errors["median"].append(float(kinematics.axis_angle_error_deg(median_axis(directions), axis)))
        estimate = principal_axis(directions)
        errors["principal"].append(float(kinematics.axis_angle_error_deg(estimate, axis)))
        signs_right += float(kinematics.axis_angle_error_unfolded_deg(estimate, axis)) < 90.0
    assert np.mean(errors["principal"]) < 3.0
    assert np.mean(errors["principal"]) < 0.3 * np.mean(errors["median"])
    assert signs_right == 20


def test_subsampled_dbscan_matches_full_dbscan_on_separated_parts():
    """DBSCAN on a fixed 1000-point subset, then nearest-core assignment, gives the same partition as DBSCAN on all
    points for well-separated parts, keeps far outliers as noise, and is plain DBSCAN below the limit."""
    from sklearn.cluster import DBSCAN
    from sklearn.metrics import adjusted_rand_score

    from gamma_jax.infer.cluster import dbscan_labels

    rng = np.random.default_rng(0)
    centres = np.array([[0, 0, 0, 0, 0, 0], [1, 0, 0, 1, 0, 0], [0, 1, 0, 0, 0, 1]], float)
    blobs = np.concatenate([c + 0.03 * rng.normal(size=(2500, 6)) for c in centres])
    outliers = rng.uniform(3, 5, size=(20, 6))
    features = np.concatenate([blobs, outliers])
    full = DBSCAN(eps=0.1, min_samples=100).fit_predict(features)
    sub = dbscan_labels(features, 0.1, 100, 1000)
    assert len(np.unique(sub[sub >= 0])) == 3
    assert adjusted_rand_score(full, sub) > 0.99
    assert np.all(sub[-20:] == -1)
    small = features[::10]
    np.testing.assert_array_equal(dbscan_labels(small, 0.1, 10, 1000), DBSCAN(eps=0.1, min_samples=10).fit_predict(small))
    np.testing.assert_array_equal(dbscan_labels(features, 0.1, 100, 0), full)  # 0: all points, the authors'
    with pytest.raises(ValueError, match="InferConfig"):
        InferConfig(max_cluster_points=-1)


def test_near_axis_origin_undoes_shrunk_projections():
    """A door whose predicted v are half the true ones (the network's hedge between hinge sides): the authors'
    median of p + v lands mid-door, the near-axis estimator near the hinge; exact v give the hinge for both."""
    from gamma_jax.infer.cluster import estimate_origin

    rng = np.random.default_rng(3)
    door = panel(rng, 2000, (0.0, 0.6), (-0.4, 0.4), (1.0, 1.0))  # hinge line x = 0, z = 1, axis +y
    axis = np.array([0.0, 1.0, 0.0])
    true_v = np.stack([-door[:, 0], np.zeros(len(door)), np.zeros(len(door))], axis=1)
    centroid = door.mean(axis=0)

    def line_error(origin):
        return float(np.hypot(origin[0], origin[2] - 1.0))

    for name in ("median", "orthogonal_median", "near_axis"):
        config = InferConfig(origin_estimator=name)
        assert line_error(estimate_origin(door + true_v, axis, centroid, config, true_v)) < 1e-9
    shrunk = 0.5 * true_v
    median_error = line_error(estimate_origin(door + shrunk, axis, centroid, authors_config(), shrunk))
    near_error = line_error(estimate_origin(door + shrunk, axis, centroid, InferConfig(origin_estimator="near_axis"),
                                            shrunk))
    assert median_error == pytest.approx(0.15, abs=0.02)  # half of the median distance 0.3 from the hinge
    assert near_error < 0.02 and near_error < median_error / 8
    with pytest.raises(ValueError, match="projection vectors"):
        estimate_origin(door + shrunk, axis, centroid, InferConfig(origin_estimator="near_axis"))
    with pytest.raises(ValueError, match="InferConfig"):
        InferConfig(origin_estimator="near_axis", near_axis_fraction=0.0)


def _chained_blobs(rng, gap=0.3, bridge=60):
    """Two dense vote blobs `gap` apart joined by a sparse bridge of votes (two parts DBSCAN chains into one)."""
    blobs = [np.array([x, 0.0, 0.0]) + 0.02 * rng.normal(size=(400, 3)) for x in (0.0, gap)]
    line = np.linspace(0.0, gap, bridge)[:, None] * np.array([1.0, 0.0, 0.0]) + 0.004 * rng.normal(size=(bridge, 3))
    return np.concatenate([*blobs, line]), np.repeat([0, 1, -1], [400, 400, bridge])


def test_split_chained_separates_two_parts_that_dbscan_chains_and_keeps_one_part_whole():
    from sklearn.metrics import adjusted_rand_score

    from gamma_jax.infer.cluster import dbscan_labels

    rng = np.random.default_rng(0)
    features, truth = _chained_blobs(rng)
    plain = dbscan_labels(features, 0.075, 10, 0)
    assert len(np.unique(plain[plain >= 0])) == 1  # DBSCAN: one chained cluster
    split = dbscan_labels(features, 0.075, 10, 0, split_fraction=0.2, split_separation=0.1)
    assert len(np.unique(split[split >= 0])) == 2
    assert adjusted_rand_score(truth[truth >= 0], split[truth >= 0]) > 0.98
    subset = dbscan_labels(features, 0.075, 10, 500, split_fraction=0.2, split_separation=0.1)  # the subset path
    assert adjusted_rand_score(truth[truth >= 0], subset[truth >= 0]) > 0.95
    # the same blobs closer than split_separation stay one part; so does one smeared part
    assert len(np.unique(dbscan_labels(features, 0.075, 10, 0, 0.2, 0.5)[split >= 0])) == 1
    smear = np.linspace(0.0, 0.3, 860)[:, None] * np.array([1.0, 0.0, 0.0]) + 0.02 * rng.normal(size=(860, 3))
    whole = dbscan_labels(smear, 0.075, 10, 0, split_fraction=0.2, split_separation=0.1)
    assert len(np.unique(whole[whole >= 0])) == 1
    from gamma_jax import configs

    preset = configs.get("infer", "split")  # `--infer split` on the command line: the default, spelled out
    assert (preset.split_fraction, preset.split_separation, preset.clusterer) == (0.2, 0.2, "sklearn")
    assert preset == InferConfig() and configs.get("infer", "dbscan").split_fraction == 0.0
    gpu = configs.get("infer", "gpu")  # the device clusterer splits with DBSCAN-made children (no HDBSCAN there)
    assert (gpu.clusterer, gpu.split_method, gpu.split_fraction, gpu.split_eps_fraction) == ("jax", "dbscan", 0.2, 0.6)
    for bad in ({"split_fraction": 0.5}, {"split_fraction": -0.1}, {"split_separation": -1.0},
                {"split_fraction": float("nan")}, {"split_separation": float("nan")},
                {"split_fraction": 0.2, "clusterer": "jax"}, {"clusterer": "jax"}):
        with pytest.raises(ValueError, match="split"):
            InferConfig(**bad)


def test_moving_threshold_marks_points_by_their_summed_moving_probability():
    """A point whose static class wins the argmax but whose two moving classes together pass the threshold moves,
    with the likelier moving class; the default (0) is the argmax."""
    rng = np.random.default_rng(0)
    n = 400
    points = rng.uniform(-0.5, 0.5, (n, 3)).astype(np.float32)
    logits = np.tile(np.log(np.float32([0.4, 0.35, 0.25])), (n, 1))  # static argmax, moving sum 0.6
    zeros = np.zeros((n, 3), np.float32)
    outputs = NetOutput(logits, zeros, zeros, np.tile(np.float32([0, 0, 1]), (n, 1)), None)
    plain = estimate_articulation(points, outputs, config=InferConfig())
    assert plain.is_empty and np.all(plain.point_class == 0)
    marked = estimate_articulation(points, outputs, config=InferConfig(moving_threshold=0.55))
    assert np.all(marked.point_class == 1) and len(marked.parts) == 1  # all votes at one centroid: one part
    assert np.all(estimate_articulation(points, outputs, config=InferConfig(moving_threshold=0.65)).point_class == 0)
    with pytest.raises(ValueError, match="moving_threshold"):
        InferConfig(moving_threshold=1.0)
