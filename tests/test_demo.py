"""`gamma-jax demo` end to end (object -> cloud -> estimate -> scored grasps -> adaptive pull in MuJoCo) with a
cheaper receding-horizon loop and fewer proposals than `make demo`: demo.json holds every section with finite
numbers, every picture is written, and the estimate found a part."""

import json
import math
from pathlib import Path

import pytest

from gamma_jax.demo import DemoConfig, run_demo
from gamma_jax.eval.manipulation import ManipBenchConfig
from gamma_jax.grasp.proposals import ProposalConfig
from gamma_jax.manip.execute import ExecuteConfig
from gamma_jax.manip.refit import RefitConfig

CHEAP = DemoConfig(manip=ManipBenchConfig(
    trials=1, proposal=ProposalConfig(num_grasps=64, grasp_candidates=512, grasp_screened=256, num_pushes=16,
                            push_candidates=64),
    execute=ExecuteConfig(segments=2, horizon=4, refit=RefitConfig(steps=100, num_plan_points=16))))


def numbers(value, where=""):
    """Every number in a JSON value, with where it sits."""
    if isinstance(value, dict):
        for key, item in value.items():
            yield from numbers(item, f"{where}.{key}")
    elif isinstance(value, list):
        for index, item in enumerate(value):
            yield from numbers(item, f"{where}[{index}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield where, value


@pytest.mark.slow
def test_demo_runs_the_whole_pipeline(tmp_path):
    stages = []
    summary = run_demo("cabinet", 0, tmp_path, config=CHEAP, progress_fn=lambda stage, elapsed: stages.append(stage))
    written = json.loads((tmp_path / "demo.json").read_text())
    assert written == summary
    for section in ("movable_parts", "picture", "object", "prediction", "trial", "grasp", "manipulation", "seconds",
                    "pictures", "config"):
        assert section in written, section
        assert "skipped" not in written[section], (section, written[section])
    bad = [(where, value) for where, value in numbers(written) if not math.isfinite(value)]
    assert not bad
    assert written["prediction"]["parts_found"] >= 1
    assert written["trial"]["task"] == "pull-door" and written["trial"]["joint_type"] == "revolute"
    assert written["trial"]["contact_part"] == written["trial"]["part"]  # the grasp is on the door to be opened
    grasp, manipulation = written["grasp"], written["manipulation"]
    assert grasp["num_valid_grasps"] >= 1 and 0.0 <= grasp["score"] <= 1.0 and grasp["score_rank"] == 1
    assert len(manipulation["refits"]) == CHEAP.manip.execute.segments + 1
    assert all(r["axis_err_deg"] >= 0 and r["origin_err_m"] >= 0 for r in manipulation["refits"])
    assert isinstance(manipulation["success"], bool) and manipulation["physics_steps"] > 0
    assert manipulation["goal"] == pytest.approx(written["trial"]["start"] + written["trial"]["delta"])
    assert set(stages) == {"object", "weights", "scene", "render", "estimate", "proposals", "scores", "execute",
                           "figures"}
    assert set(written["seconds"]) == set(stages) | {"total"}
    assert len(written["pictures"]) == 5
    for picture in written["pictures"]:
        assert Path(picture).stat().st_size > 10_000, picture
    assert written["config"]["manip"]["execute"]["segments"] == 2


def test_demo_without_weights_keeps_the_object_half(tmp_path):
    summary = run_demo("cabinet", 0, tmp_path, checkpoint=tmp_path / "missing")
    assert "skipped" in summary["prediction"] and Path(summary["picture"]).stat().st_size > 0
    assert json.loads((tmp_path / "demo.json").read_text())["pictures"] == [summary["picture"]]
