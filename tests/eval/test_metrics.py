"""Modeling metrics on hand-built cases with known answers, the benchmark runner with an oracle, and reports."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gamma_jax.eval.metrics import aggregate, average_precision, evaluate_sample, true_parts
from gamma_jax.eval.modeling import evaluate_modeling, iter_shard_samples, oracle_predict_fn, samples_from_arrays
from gamma_jax.eval.report import (PAPER_GAMMA, plot_prediction, results_markdown, table_one_markdown,
                                   write_results_json)
from gamma_jax.infer import ArticulationEstimate, InferConfig, PartEstimate, empty_estimate
from tests.helpers.synthetic import synthetic_scene

N = 100
DOOR = np.arange(0, 30)  # part 1: revolute about +z through (1, 0, 0)
DRAWER = np.arange(30, 60)  # part 2: prismatic along +x
DOOR_AXIS, DOOR_ORIGIN = np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
DRAWER_AXIS, DRAWER_ORIGIN = np.array([1.0, 0.0, 0.0]), np.array([0.0, 2.0, 0.0])


def hand_sample(category: str = "cabinet", diagonal: float = 1.25, with_drawer: bool = True) -> dict:
    instance = np.zeros(N, np.int64)
    instance[DOOR] = 1
    if with_drawer:
        instance[DRAWER] = 2
    return {"instance": instance, "part_type": np.array([1, 2] if with_drawer else [1, 0]),
            "part_axis": np.stack([DOOR_AXIS, DRAWER_AXIS]), "part_origin": np.stack([DOOR_ORIGIN, DRAWER_ORIGIN]),
            "diagonal": np.float64(diagonal), "category": np.array(category)}


def part(indices, joint_type=1, axis=DOOR_AXIS, origin=DOOR_ORIGIN, confidence=0.9) -> PartEstimate:
    return PartEstimate(joint_type=joint_type, axis=np.asarray(axis, float), origin=np.asarray(origin, float),
                        point_indices=np.asarray(indices), confidence=confidence, type_vote=1.0)


def door(**kw):
    return part(DOOR, **kw)


def drawer(**kw):
    return part(DRAWER, **{"joint_type": 2, "axis": DRAWER_AXIS, "origin": DRAWER_ORIGIN, **kw})


def estimate(*parts) -> ArticulationEstimate:
    return ArticulationEstimate(parts=tuple(parts), point_class=np.zeros(N, np.int64))


def metrics_of(pairs) -> dict:
    """Category 'cabinet' metrics of [(estimate, sample), ...]."""
    return aggregate([evaluate_sample(e, s) for e, s in pairs])["per_category"]["cabinet"]


def test_perfect_prediction():
    m = metrics_of([(estimate(door(), drawer(confidence=0.8)), hand_sample())])
    assert m["ap75"] == pytest.approx(100.0) and m["matched_iou75"] == pytest.approx(100.0)
    assert m["type_acc"] == 100.0 and m["sign_acc"] == 100.0
    assert m["axis_err_deg"] == pytest.approx(0.0, abs=1e-3)
    assert m["origin_err_cm"] == pytest.approx(0.0, abs=1e-4) and m["origin_err_norm"] == pytest.approx(0.0, abs=1e-4)
    assert (m["n_samples"], m["n_parts"], m["n_matched"]) == (1, 2, 2)


def test_swapped_prediction_order_still_matches_each_part():
    # the drawer comes first: predicted part ids are swapped relative to the true ids
    m = metrics_of([(estimate(drawer(confidence=0.95), door(confidence=0.5)), hand_sample())])
    assert m["ap75"] == pytest.approx(100.0) and m["matched_iou75"] == pytest.approx(100.0)
    assert m["type_acc"] == 100.0 and m["axis_err_deg"] == pytest.approx(0.0, abs=1e-3)


def test_missed_part_lowers_ap_and_recall():
    # 4 true parts over two views; 3 found with precision 1: recall 3/4, AP = 0.75 (all-point)
    m = metrics_of([(estimate(door(), drawer(confidence=0.8)), hand_sample()),
                    (estimate(door(confidence=0.7)), hand_sample())])
    assert m["ap75"] == pytest.approx(75.0) and m["matched_iou75"] == pytest.approx(75.0)
    assert (m["n_parts"], m["n_matched"]) == (4, 3)
    assert m["type_acc"] == 100.0  # joint metrics only over matched parts


def test_false_positive_ranked_first_lowers_ap_by_hand_computed_amount():
    static_blob = part(np.arange(60, 90), confidence=0.95)
    # ranked FP, TP, TP: precision 0, 1/2, 2/3 at recall 0, 1/2, 1 -> envelope 2/3 everywhere -> AP 2/3
    m = metrics_of([(estimate(static_blob, door(), drawer(confidence=0.8)), hand_sample())])
    assert m["ap75"] == pytest.approx(200.0 / 3.0)
    assert m["matched_iou75"] == pytest.approx(100.0)  # Hungarian ignores the extra prediction
    # ranked TP, FP, TP: precision 1, 1/2, 2/3 -> AP = 0.5 * 1 + 0.5 * 2/3
    middle_blob = part(np.arange(60, 90), confidence=0.85)
    m = metrics_of([(estimate(middle_blob, door(), drawer(confidence=0.8)), hand_sample())])
    assert m["ap75"] == pytest.approx(100.0 * (0.5 + 0.5 * 2.0 / 3.0))


def test_ap_primitive_and_iou_threshold():
    assert average_precision(np.array([]), np.array([], bool), 0) is None
    assert average_precision(np.array([]), np.array([], bool), 3) == 0.0
    # IoU 24/30 = 0.8 is a true positive; IoU 22/30 = 0.733 is not, yet it is matched for the joint errors
    m = metrics_of([(estimate(part(DOOR[:24]), part(DRAWER[:22], joint_type=2, axis=DRAWER_AXIS,
                                                       origin=DRAWER_ORIGIN)), hand_sample())])
    assert m["matched_iou75"] == pytest.approx(50.0) and m["ap75"] == pytest.approx(50.0)
    assert m["n_matched"] == 2 and m["type_acc"] == 100.0


def test_tilted_axis_flipped_axis_and_wrong_type():
    tilt = np.radians(10.0)
    tilted = np.array([np.sin(tilt), 0.0, np.cos(tilt)])  # 10 deg from +z, through the true origin
    m = metrics_of([(estimate(door(axis=tilted)), hand_sample(with_drawer=False))])
    assert m["axis_err_deg"] == pytest.approx(10.0, abs=1e-3) and m["sign_acc"] == 100.0
    assert m["origin_err_cm"] == pytest.approx(0.0, abs=1e-4)  # the lines cross at the origin
    m = metrics_of([(estimate(door(axis=-DOOR_AXIS, joint_type=2)), hand_sample(with_drawer=False))])
    assert m["axis_err_deg"] == pytest.approx(0.0, abs=1e-3)
    assert m["sign_acc"] == 0.0 and m["type_acc"] == 0.0


def test_origin_offset_in_metres_and_paper_convention():
    # shifted 0.05 m perpendicular to the axis (and 0.3 m along it, which does not count); diagonal 1.25 m
    shifted = DOOR_ORIGIN + np.array([0.0, 0.05, 0.3])
    m = metrics_of([(estimate(door(origin=shifted)), hand_sample(diagonal=1.25, with_drawer=False))])
    assert m["origin_err_cm"] == pytest.approx(5.0, abs=1e-4)
    assert m["origin_err_norm"] == pytest.approx(0.05 / 1.25 * 2.0 * 100.0, abs=1e-4)  # 8.0


def test_true_parts_skip_padding_and_invisible_parts():
    sample = hand_sample(with_drawer=False)  # part 2 has type 0 (padding)
    assert list(true_parts(sample).joint_type) == [1]
    sample = hand_sample()
    sample["instance"] = np.where(sample["instance"] == 2, 0, sample["instance"])  # drawer out of view
    assert list(true_parts(sample).joint_type) == [1]


def test_categories_average_and_no_nan_json(tmp_path):
    prismatic_only = {**hand_sample("drawer_unit"), "part_type": np.array([0, 2])}
    prismatic_only["instance"] = np.where(prismatic_only["instance"] == 1, 0, prismatic_only["instance"])
    results = [evaluate_sample(estimate(door(), drawer()), hand_sample("cabinet")),
               evaluate_sample(estimate(drawer(axis=-DRAWER_AXIS)), prismatic_only),
               evaluate_sample(empty_estimate(np.zeros(N), "no moving points"), hand_sample("door"))]
    summary = aggregate(results)
    drawers = summary["per_category"]["drawer_unit"]
    assert drawers["origin_err_cm"] is None and drawers["origin_err_norm"] is None and drawers["sign_acc"] == 0.0
    doors = summary["per_category"]["door"]
    assert doors["ap75"] == 0.0 and doors["matched_iou75"] == 0.0 and doors["type_acc"] is None
    average = summary["average"]
    assert average["ap75"] == pytest.approx((100.0 + 100.0 + 0.0) / 3)
    assert average["sign_acc"] == pytest.approx(50.0)  # door category has no matched part: left out
    assert average["origin_err_cm"] == pytest.approx(0.0, abs=1e-4)
    assert (average["n_samples"], average["n_parts"]) == (3, 5)
    path = write_results_json({**summary, "n_clouds": 3}, tmp_path / "r.json", config=InferConfig(eps=0.07), seed=7,
                              commit="abc", device="cpu")
    record = json.loads(path.read_text())
    assert record["per_category"]["drawer_unit"]["origin_err_norm"] is None
    assert record["config"]["eps"] == 0.07 and record["seed"] == 7 and record["commit"] == "abc"


@pytest.fixture(scope="module")
def scenes():
    return [synthetic_scene(seed=s, category=c, door_angle_deg=20 + 10 * s)
            for s, c in enumerate(["cabinet", "cabinet", "door", "safe", "safe"])]


def test_oracle_benchmark_is_perfect_and_reports(scenes, tmp_path):
    kept = []
    results = evaluate_modeling(reversed(scenes), oracle_predict_fn(scenes), infer_config=InferConfig(),
                                batch_size=2, on_estimate=lambda s, e, r: kept.append((s, e)))
    assert results["n_clouds"] == 5 and set(results["per_category"]) == {"cabinet", "door", "safe"}
    for metrics in list(results["per_category"].values()) + [results["average"]]:
        assert metrics["ap75"] == pytest.approx(100.0) and metrics["matched_iou75"] == pytest.approx(100.0)
        assert metrics["type_acc"] == 100.0 and metrics["sign_acc"] == 100.0
        assert metrics["axis_err_deg"] < 0.05 and metrics["origin_err_norm"] < 0.05
    assert results["average"]["n_parts"] == 10
    timing = results["timing"]
    assert timing["num_batches"] == 3 and timing["clustering_s_per_cloud"] > 0
    path = write_results_json(results, tmp_path / "modeling.json", config=InferConfig(), seed=0)
    record = json.loads(path.read_text())
    assert record["commit"] and record["device"] and record["n_clouds"] == 5
    markdown = results_markdown(results)
    assert "| cabinet |" in markdown and "**average**" in markdown
    table = table_one_markdown(results, "unseen-categories")
    assert "| safe | 100.0 | 100.0 | 100.0 |" in table and "| table | — |" in table and "50.5" in table
    assert str(PAPER_GAMMA["unseen-instances"]["cabinet"][0]) in table_one_markdown(results, "unseen-instances")
    png = plot_prediction(*kept[0], tmp_path / "prediction.png", title="oracle")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_samples_from_shards_and_predict_fn_errors(scenes, tmp_path):
    from gamma_jax.data.shards import CLOUD_KEYS, write_shard

    shard = {key: np.stack([scenes[0][key], scenes[1][key]]) if key in scenes[0] else np.zeros((2, 3), np.float32)
             for key in CLOUD_KEYS}
    meta = {"object": "cab_0", "category": "cabinet", "split": "unseen-instances", "source": "test", "seed": 0,
            "diagonal": 1.0}
    write_shard(tmp_path / "shard_00000.npz", shard, meta)
    views = list(iter_shard_samples(tmp_path))
    assert len(views) == 2 and views[1]["points"].shape == (2048, 3) and str(views[1]["category"]) == "cabinet"
    np.testing.assert_array_equal(views[1]["instance"], scenes[1]["instance"])
    assert list(samples_from_arrays({**shard, **{k: np.asarray(v) for k, v in meta.items()}}))[0]["diagonal"] == 1.0
    results = evaluate_modeling(views, oracle_predict_fn(views))
    assert results["per_category"]["cabinet"]["ap75"] == pytest.approx(100.0)
    with pytest.raises(TypeError, match="NetOutput"):
        evaluate_modeling(views, lambda points, up: (points,))
    with pytest.raises(KeyError):
        evaluate_modeling([scenes[2]], oracle_predict_fn(views))
