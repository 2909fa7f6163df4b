"""Table II from `eval manipulation` records: the paper's rows beside ours, absent tasks, refit curves, dirty flag."""

import json

import numpy as np
import pytest

from gamma_jax.eval.table2 import PAPER, collect, refit_curve, write_table2


def _record(variant: str, success: dict, curves, commit: str = "abc1234") -> dict:
    per_task = {task: {"success_rate": rate, "moved_rate": rate, "normalised_distance": 0.5, "n_trials": 4}
                for task, rate in success.items()}
    trials = [{"task": "pull-door", "axis_err_per_refit": list(c)} for c in curves] + [{"task": "push-drawer"}]
    return {"variant": variant, "per_task": per_task, "per_category": {"cabinet": per_task},
            "refit": {"axis_err_deg_before": 10.0, "axis_err_deg_after": 2.0, "origin_err_norm_before": None,
                      "origin_err_norm_after": None, "n_trials": 4},
            "trials": trials, "n_trials": len(trials), "objects": 2, "trials_per_minute": 3.0, "physics_steps": 10,
            "seed": 0, "commit": commit, "device": "1 x cpu (cpu)", "command": "gamma-jax eval manipulation ..."}


def _write(folder, split: str, variant: str, record: dict) -> None:
    (folder / f"manip_{split.replace('-', '_')}_{variant}.json").write_text(json.dumps(record))


def test_table2_layout_absent_tasks_and_refit_curve(tmp_path):
    _write(tmp_path, "unseen-instances", "full",
           _record("full", {"pull-door": 75.0, "push-drawer": 50.0}, [(12.0, 4.0, 2.0), (8.0, 2.0, 1.0)]))
    _write(tmp_path, "unseen-categories", "no-adaptation", _record("no-adaptation", {"pull-door": 25.0}, []))
    records = collect(tmp_path)
    assert set(records) == {("unseen-instances", "full"), ("unseen-categories", "no-adaptation")}
    np.testing.assert_allclose(refit_curve(records[("unseen-instances", "full")]), [10.0, 3.0, 1.5])
    assert len(refit_curve(records[("unseen-categories", "no-adaptation")])) == 0

    md = write_table2(records, tmp_path / "out", "gamma-jax eval table2 ...").read_text()
    success_table = md.split("## Moved")[0]  # the first table: success %
    rows = {line.split(" | ")[0].lstrip("| "): line for line in success_table.splitlines() if line.startswith("| ")}
    assert rows["paper: GAMMA"].count("72.3") == 1 and "86.9" in rows["paper: GAMMA"]
    full = rows["ours: GAMMA (full)"].split(" | ")
    # columns: method, 4 instance tasks, 4 category tasks
    assert full[1] == "absent" and full[2] == "75.0 (4)" and full[4] == "absent"
    assert full[5] == "not run"  # no unseen-categories record of this variant
    ablation = rows["ours: w/o adaptation"].split(" | ")
    assert ablation[1] == "not run" and ablation[6] == "25.0 (4)"
    assert "dirty" not in md
    summary = json.loads((tmp_path / "out" / "table2.json").read_text())
    assert summary["table2"]["unseen-instances"]["full"]["axis_err_per_refit"] == [10.0, 3.0, 1.5]
    assert summary["paper"]["GAMMA"] == [list(v) for v in PAPER["GAMMA"]]
    for png in ("table2_refit.png", "table2_success.png"):
        assert (tmp_path / "out" / png).stat().st_size > 5000


def test_table2_flags_dirty_records_and_bad_folders(tmp_path):
    with pytest.raises(FileNotFoundError, match="no manip_"):
        collect(tmp_path)
    _write(tmp_path, "unseen-instances", "full", _record("oracle", {"pull-door": 75.0}, []))
    with pytest.raises(ValueError, match="records variant 'oracle'"):
        collect(tmp_path)
    _write(tmp_path, "unseen-instances", "full", _record("full", {"pull-door": 75.0}, [], commit="abc+dirty"))
    md = write_table2(collect(tmp_path), tmp_path / "out").read_text()
    assert "dirty working tree" in md


def test_common_objects_compare_like_with_like():
    from gamma_jax.eval.table2 import on_common_objects

    def trial(obj, ok):
        return {"task": "pull-door", "object": obj, "category": "cabinet", "success": ok, "moved": ok,
                "normalised_distance": 0.0 if ok else 1.0}

    full = {**_record("full", {"pull-door": 50.0}, []), "tasks": ["pull-door"],
            "trials": [trial("a", True), trial("b", False)]}
    ablation = {**_record("no-adaptation", {"pull-door": 0.0}, []), "tasks": ["pull-door"],
                "trials": [trial("a", False)]}
    same = on_common_objects({("unseen-instances", "full"): full, ("unseen-instances", "no-adaptation"): ablation})
    assert same[("unseen-instances", "full")]["per_task"]["pull-door"]["success_rate"] == 100.0  # only object a
    assert same[("unseen-instances", "full")]["per_task"]["pull-door"]["n_trials"] == 1
    assert same[("unseen-instances", "no-adaptation")]["per_task"]["pull-door"]["success_rate"] == 0.0
