"""The grasp benchmark: its metrics by hand, and one real run (model -> propose -> score -> simulate -> PNG)."""

from __future__ import annotations

import json

import jax
import numpy as np
import pytest

from gamma_jax.eval.grasp import figure_name, group_metrics, run_grasp_benchmark, write_grasp_report


def test_group_metrics_by_hand():
    # two parts: part 0's best score is a success, part 1's best a failure
    scores = np.array([0.9, 0.1, 0.2, 0.3, 0.8, 0.4])
    labels = np.array([1.0, 0.0, 1.0, 1.0, 0.0, 1.0])
    groups = np.array([0, 0, 0, 1, 1, 1])
    m = group_metrics(scores, labels, groups)
    assert m["top1_success"] == pytest.approx(50.0)
    assert m["random_success"] == pytest.approx(100.0 * (2 / 3 + 2 / 3) / 2)
    assert m["n_parts"] == 2 and m["n_trials"] == 6
    assert m["roc_auc"] == pytest.approx(5 / 8)  # 5 of the 8 (positive, negative) pairs ranked right


@pytest.mark.slow
def test_benchmark_runs_one_object_and_draws_it(tmp_path):
    from gamma_jax.assets import CHECKPOINTS
    from gamma_jax.data.config import cpu_render
    from gamma_jax.grasp.dataset import GraspDataConfig
    from gamma_jax.grasp.features import example_inputs
    from gamma_jax.grasp.scorer import ScorerConfig, init_scorer
    from gamma_jax.infer.predict import load_predictor
    from gamma_jax.objects.procedural import generate

    predictor = load_predictor(CHECKPOINTS / "gamma_cpu")
    net = predictor.net_config
    example = example_inputs(net.sa_levels[-1].out_features, net.head_width)
    scorer_config = ScorerConfig.cpu()
    scorer = (scorer_config, init_scorer(scorer_config, example, jax.random.key(0)))
    config = GraspDataConfig(states=1, views=1, proposals_per_part=4)
    objects = [("drawer_cabinet", "cabinet", generate("cabinet", 3))]
    results = run_grasp_benchmark(objects, predictor, scorer, cpu_render(), config, seed=1, progress=False,
                                  figures_dir=tmp_path / "figures", max_figures=1)
    assert results["objects"] == 1 and results["objects_with_trials"] == 1
    average = results["average"]
    assert 0 < average["n_trials"] <= 4 * average["n_parts"] and average["n_trials"] == results["trials"]
    assert 0.0 <= average["top1_success"] <= 100.0 and 0.0 <= average["random_success"] <= 100.0
    assert set(results["per_category"]) == {"cabinet"}
    assert results["figures"] == ["000_drawer_cabinet.png"]
    assert (tmp_path / "figures" / "000_drawer_cabinet.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    out = write_grasp_report(results, tmp_path / "grasp.json", "test")
    assert json.loads(out.read_text())["average"]["n_parts"] == average["n_parts"]
    assert "000_drawer_cabinet.png" in out.with_suffix(".md").read_text()


def test_figure_names_are_flat_file_names():
    assert figure_name(0, "cabinet_0000") == "000_cabinet_0000.png"
    assert figure_name(1, "../shared/partnet_mobility_samples/7236") == "001_7236.png"  # a folder: no subfolders
    assert figure_name(12, "/data/my obj.v2/") == "012_my_obj_v2.png"
