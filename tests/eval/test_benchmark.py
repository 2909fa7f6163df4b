"""The modeling benchmark glue: object folders -> labelled views -> predictor/oracle -> JSON, markdown, PNGs; the
checkpoint-backed predictor and the `predict` / `eval modeling` commands."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import jax
import numpy as np
import pytest

from gamma_jax.cli import main
from gamma_jax.data.augment import SensorConfig
from gamma_jax.data.config import cpu_config
from gamma_jax.eval.modeling_benchmark import evaluate_and_report, folder_samples, with_sensor
from gamma_jax.eval.modeling import evaluate_modeling, oracle_predict_fn
from gamma_jax.infer.types import ArticulationEstimate
from gamma_jax.infer.predict import load_predictor, predict
from gamma_jax.model.config import get_config as get_net_config
from gamma_jax.model.network import init_model
from gamma_jax.objects.procedural import generate_folders
from gamma_jax.sim.camera import Intrinsics
from gamma_jax.training.checkpoint import load_checkpoint, save_inference_checkpoint
from gamma_jax.training.config import ConfigMismatchError
from gamma_jax.model.network import NetOutput

RENDER = dataclasses.replace(cpu_config().render, intrinsics=Intrinsics(96, 96))  # 2048 points, native


@pytest.fixture(scope="module")
def folders(tmp_path_factory):
    root = tmp_path_factory.mktemp("objects")
    return generate_folders("microwave", 1, 3, root) + generate_folders("table", 1, 4, root)


@pytest.fixture(scope="module")
def samples(folders):
    return folder_samples(folders, states=2, views=1, seed=0, render=RENDER)


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """An untrained cpu network exported like a trained one (the predictor path, not its accuracy, is tested)."""
    config = get_net_config("cpu")
    folder = tmp_path_factory.mktemp("ckpt") / "untrained"
    save_inference_checkpoint(folder, config, init_model(config, jax.random.key(0)), {"note": "untrained"})
    return folder


def test_folder_samples_carry_labels_and_metadata(samples):
    assert len(samples) == 4
    assert {s["category"] for s in samples} == {"microwave", "table"}
    for sample in samples:
        assert sample["points"].shape == (2048, 3) and sample["diagonal"] > 0.3
        assert (sample["cls"] > 0).any()


def test_oracle_report_is_perfect_and_parallel_clustering_agrees(samples, tmp_path):
    results = evaluate_and_report(samples, oracle_predict_fn(samples), tmp_path / "oracle.json", config={"t": 1},
                                  seed=0, workers=2)
    serial = evaluate_modeling(samples, oracle_predict_fn(samples), workers=1)
    assert results["per_category"] == serial["per_category"]
    for category, metrics in results["per_category"].items():
        assert metrics["type_acc"] == 100.0 and metrics["axis_err_deg"] < 1e-3, category
    record = json.loads((tmp_path / "oracle.json").read_text())
    assert record["seed"] == 0 and record["commit"] and "infer" in record["config"]
    assert "microwave" in (tmp_path / "oracle.md").read_text()
    assert sorted(p.name for p in (tmp_path / "oracle").glob("*.png")) == ["microwave_0.png", "microwave_1.png",
                                                                           "table_0.png", "table_1.png"]


def test_sensor_switch(samples):
    assert with_sensor(samples, SensorConfig.off(), 0) is samples
    noisy = with_sensor(samples, SensorConfig.realistic(), 0)
    for clean, dirty in zip(samples, noisy):
        assert dirty["points"].shape == clean["points"].shape
        assert not np.array_equal(dirty["points"], clean["points"])
        assert 0.0 < np.median(np.linalg.norm(dirty["points"] - clean["points"], axis=-1)) < 0.05


@pytest.mark.slow
def test_predictor_from_checkpoint(samples, checkpoint):
    predictor = load_predictor(checkpoint)
    outputs = predictor(np.stack([samples[0]["points"], samples[1]["points"]]))
    assert isinstance(outputs, NetOutput) and isinstance(outputs.offset, np.ndarray)
    assert outputs.seg_logits.shape == (2, 2048, 3) and outputs.offset.shape == (2, 2048, 3)
    assert outputs.global_feature.shape[0] == 2 and outputs.point_features.shape[:2] == (2, 2048)
    single = predictor(samples[0]["points"])
    np.testing.assert_allclose(single.offset, outputs.offset[0], atol=1e-5)
    # lengths come back in metres: scaling the cloud scales the predicted offsets (the network sees the same input)
    scaled = predictor(samples[0]["points"] * 2.0)
    np.testing.assert_allclose(scaled.offset, 2.0 * single.offset, rtol=1e-3, atol=1e-5)
    assert isinstance(predict(samples[0]["points"], predictor), ArticulationEstimate)
    bad = samples[0]["points"].copy()
    bad[5, 1] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        predictor(bad)
    with pytest.raises(ValueError, match="at least"):
        predictor(samples[0]["points"][:10])
    with pytest.raises(FileNotFoundError, match="no checkpoint"):
        load_predictor(checkpoint.parent / "missing")
    # the sampling mode is a runtime choice: the same weights load under another fps mode and still agree
    fused = load_predictor(checkpoint, fps="fused")  # one Triton kernel on a GPU; the exact loop elsewhere
    assert fused.net_config.fps == "fused"
    np.testing.assert_allclose(fused(samples[0]["points"]).offset, single.offset, atol=1e-5)
    net_config, _ = load_checkpoint(checkpoint, expected=dataclasses.replace(get_net_config("cpu"), fps="strided"))
    assert net_config.fps == "strided"
    with pytest.raises(ConfigMismatchError, match="head_width"):
        load_checkpoint(checkpoint, expected=dataclasses.replace(get_net_config("cpu"), head_width=48))


def test_predict_and_eval_commands(folders, checkpoint, tmp_path, capsys):
    cloud = tmp_path / "cloud.npz"
    assert main(["render", str(folders[0]), "--states", "1", "--views", "1", "--config", "cpu", "--out",
                 str(cloud)]) == 0
    assert main(["predict", str(cloud), "--checkpoint", str(checkpoint), "--out", str(tmp_path / "p.json")]) == 0
    pred = json.loads((tmp_path / "p.json").read_text())
    assert pred["samples"] == [0] and len(pred["estimates"]) == 1
    assert main(["predict", str(cloud), "--sample", "3", "--checkpoint", str(checkpoint), "--out",
                 str(tmp_path / "q.json")]) == 2
    assert "out of range" in capsys.readouterr().err
    out = tmp_path / "eval" / "modeling.json"
    assert main(["eval", "modeling", "--objects", str(folders[0]), "--states", "1", "--views", "1", "--config",
                 "cpu", "--checkpoint", str(checkpoint), "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert set(record["per_category"]) == {"microwave"} and record["n_clouds"] == 1
    assert record["config"]["command"].startswith("gamma-jax eval modeling --objects ")  # the line that reruns it


def test_demo_runs_the_pipeline(checkpoint, tmp_path, capsys):
    assert main(["demo", "--out", str(tmp_path), "--checkpoint", str(checkpoint)]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["movable_parts"] and Path(summary["picture"]).stat().st_size > 10_000
    prediction = summary["prediction"]  # an untrained network: the estimate is drawn even when the trial fails
    assert Path(prediction["picture"]).stat().st_size > 10_000 and prediction["parts_visible"] >= 1
    grasp = summary["grasp"]
    if "skipped" in grasp:  # the trial failed before a grasp (modeling): the reason is the trial's
        assert grasp["skipped"] == summary["trial"]["failure"] != ""
    else:  # the shipped scorer is never applied to another network's features
        assert grasp["scorer"].startswith("none: the shipped scorer")
        assert -1 <= summary["trial"]["contact_part"] < len(summary["movable_parts"])
    assert ArticulationEstimate.from_json((tmp_path / "cabinet_0000_prediction.json").read_text()).num_points == 2048
