"""experiments/manip_throughput.py: records that ran side by side sum to the machine's trials/min."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.helpers import REPO, load_experiment


@pytest.fixture(scope="module")
def throughput():
    return load_experiment("manip_throughput")


def record(variant, trials, executed, steps, seconds, timing):
    rows = [{"final": 0.1} for _ in range(executed)] + [{"failure": "x"} for _ in range(trials - executed)]
    return {"variant": variant, "objects": len(timing), "n_trials": trials, "physics_steps": steps,
            "seconds": seconds, "trials_per_minute": 60.0 * trials / seconds, "trials": rows,
            "per_object_timing": timing, "commit": "abc", "device": "1 x cpu (cpu)", "command": "gamma-jax ..."}


def test_parallel_records_sum_over_the_wall_time(throughput):
    a = record("full", 20, 18, 9000, 100.0, [{"trials": 10, "seconds": 60.0}, {"trials": 10, "seconds": 40.0}])
    b = record("oracle", 30, 30, 12000, 90.0, [{"trials": 10, "seconds": 50.0}, {"trials": 20, "seconds": 40.0}])
    summary = throughput.summarise({"a": a, "b": b}, wall=120.0)
    assert summary["trials"] == 50 and summary["executed_trials"] == 48
    assert summary["trials_per_minute"] == pytest.approx(60.0 * 50 / 120.0)
    assert summary["steady_trials_per_minute"] == pytest.approx(60.0 * 30 / 40.0)
    assert summary["steps_per_executed_trial"] == pytest.approx(21000 / 48)
    assert throughput.summarise({"a": a}, wall=None)["wall_s"] == 100.0
    with pytest.raises(ValueError, match="--wall"):
        throughput.summarise({"a": a}, wall=0.0)


def test_a_missing_record_is_named(tmp_path):
    good = record("full", 2, 2, 100, 10.0, [{"trials": 2, "seconds": 10.0}])
    (tmp_path / "manip_x_full.json").write_text(json.dumps(good))
    script = str(REPO / "experiments" / "manip_throughput.py")
    done = subprocess.run([sys.executable, script, "--results", str(tmp_path), "--processes", "2"],
                          capture_output=True, text=True)
    assert done.returncode != 0 and "1 records, but --processes 2 ran" in done.stderr
    done = subprocess.run([sys.executable, script, "--results", str(tmp_path), "--wall", "20"],
                          capture_output=True, text=True, check=True)
    assert json.loads((tmp_path / "throughput.json").read_text())["trials_per_minute"] == pytest.approx(6.0)
    assert "6.0 whole-pipeline trials/min" in (tmp_path / "throughput.md").read_text()


def test_a_file_that_is_not_a_record_is_named(tmp_path):
    (tmp_path / "manip_x_full.json").write_text(json.dumps({"variant": "full", "n_trials": 3}))
    done = subprocess.run([sys.executable, str(REPO / "experiments" / "manip_throughput.py"), "--results",
                           str(tmp_path)], capture_output=True, text=True)
    assert done.returncode != 0 and "manip_x_full.json: not a record" in done.stderr and "physics_steps" in done.stderr
