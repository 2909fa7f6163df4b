"""Grasp-label shards: written atomically without pickles, read back exactly, loaded in object order (all of them
or the first N), malformed shards named in the error, and `gamma-jax train-grasp` trains on them; the contact vote
ratio flags the minority half of a merged segment."""

from __future__ import annotations

import json

import numpy as np
import pytest

from gamma_jax.cli import main
from gamma_jax.grasp.dataset import (FIELDS, contact_vote_ratio, inputs_from_arrays, load_labels, part_groups,
                                     read_labels, write_labels)
from gamma_jax.grasp.features import example_inputs
from gamma_jax.grasp.scorer import load_scorer

GLOBAL_WIDTH, PART_WIDTH = 16, 8


def _shard(rng, trials: int, object_seed: int) -> dict[str, np.ndarray]:
    """One object's trials, shaped like `label_object`'s output; success follows the sign of one global feature."""
    row = example_inputs(GLOBAL_WIDTH, PART_WIDTH)
    arrays = {f"x_{name}": np.repeat(np.asarray(getattr(row, name)), trials, axis=0) for name in FIELDS}
    arrays["x_global_feature"] = rng.normal(size=(trials, GLOBAL_WIDTH)).astype(np.float32)
    arrays["x_rotation"] = np.repeat(np.eye(3, dtype=np.float32)[None], trials, axis=0)
    arrays["x_width"] = np.full(trials, 0.03, np.float32)
    success = arrays["x_global_feature"][:, 0] > 0
    arrays.update(success=success, held=success, moved=success,
                  displacement=np.where(success, 0.1, 0.0).astype(np.float32),
                  palm_occlusion=np.zeros(trials, np.float32), part=np.zeros(trials, np.int32),
                  cloud=np.arange(trials, dtype=np.int32) // 8, true_type=np.ones(trials, np.int32),
                  seed_marker=np.full(trials, object_seed, np.int32))
    return arrays


def _write(folder, rng, counts):
    for index, trials in enumerate(counts):
        meta = {"object": f"cabinet_{index}", "category": "cabinet", "split": "train", "seed": np.int64(index),
                "empty": np.bool_(trials == 0)}
        write_labels(folder / f"labels_{index:05d}.npz", _shard(rng, trials, index) if trials else {}, meta)


def test_shards_round_trip_and_load_in_object_order(tmp_path):
    rng = np.random.default_rng(0)
    _write(tmp_path, rng, [16, 0, 24, 8])
    assert not list(tmp_path.glob("*.tmp"))
    one = read_labels(tmp_path / "labels_00002.npz")
    assert one["success"].shape == (24,) and str(one["meta_object"]) == "cabinet_2"
    with np.load(tmp_path / "labels_00002.npz", allow_pickle=False) as data:  # no object arrays anywhere
        assert all(data[key].dtype != object for key in data.files)

    everything = load_labels(tmp_path)
    assert len(everything["success"]) == 16 + 24 + 8  # the empty shard adds nothing
    np.testing.assert_array_equal(everything["seed_marker"], np.repeat([0, 2, 3], [16, 24, 8]))
    assert len(np.unique(everything["object"])) == 3
    first_three = load_labels(tmp_path, limit=3)  # shards 0-2 (one of them empty)
    np.testing.assert_array_equal(first_three["seed_marker"], np.repeat([0, 2], [16, 24]))
    inputs = inputs_from_arrays(first_three)
    assert np.shape(inputs.global_feature) == (40, GLOBAL_WIDTH)
    with pytest.raises(ValueError, match="limit"):
        load_labels(tmp_path, limit=0)


def test_malformed_shards_are_named(tmp_path):
    (tmp_path / "labels_00000.npz").write_bytes(b"not a zip")
    with pytest.raises(ValueError, match="labels_00000.npz: unreadable"):
        load_labels(tmp_path)
    np.savez(tmp_path / "labels_00000.npz", success=np.ones(3, bool))
    with pytest.raises(ValueError, match="labels_00000.npz: grasp-label shard lacks"):
        load_labels(tmp_path)
    with pytest.raises(ValueError, match="no grasp-label shards"):
        load_labels(tmp_path / "missing")


def test_train_grasp_cli_learns_from_shards(tmp_path, capsys):
    rng = np.random.default_rng(1)
    train, val, out = tmp_path / "train", tmp_path / "val", tmp_path / "scorer"
    _write(train, rng, [256, 256, 256])
    _write(val, rng, [256])
    code = main(["train-grasp", "--config", "cpu", "--labels", str(train), "--limit", "2", "--val-labels", str(val),
                 "--out", str(out), "--set", "scorer.epochs=30", "--set", "scorer.batch_size=64"])
    assert code == 0
    record = json.loads((out / "record.json").read_text())
    assert record["train_objects"] == 2 and record["train_trials"] == 512 and record["label_limit"] == 2
    history = record["history"]
    assert history[-1]["loss"] < 0.6 * history[0]["loss"]
    assert history[-1]["val_roc_auc"] > 0.9  # the rule (sign of one feature) generalises to unseen shards
    config, params = load_scorer(out, example_inputs(GLOBAL_WIDTH, PART_WIDTH))
    assert config.epochs == 30 and params
    capsys.readouterr()


def test_part_groups_separate_objects_clouds_and_parts():
    labels = {"object": np.array([0, 0, 0, 1]), "cloud": np.array([0, 0, 1, 0]), "part": np.array([2, 2, 2, 2])}
    groups = part_groups(labels)
    assert groups[0] == groups[1] and len(set(groups.tolist())) == 3


def test_contact_vote_ratio_is_large_on_the_minority_half_of_a_merged_segment():
    rng = np.random.default_rng(0)
    points = rng.uniform(-0.3, 0.3, (300, 3))
    # two drawers merged into one segment: 200 points vote for (0, 0, 0.2), 100 for (0, 0, -0.2), each +- 1 cm
    centres = np.where(np.arange(300)[:, None] < 200, [0.0, 0.0, 0.2], [0.0, 0.0, -0.2])
    votes = centres + rng.normal(0.0, 0.01, (300, 3))
    outputs = type("Outputs", (), {"offset": votes - points})()
    ratio = contact_vote_ratio(points, outputs, np.arange(300), np.array([0, 50, 250, 299]))
    assert ratio.dtype == np.float32 and ratio.shape == (4,)
    assert np.all(ratio[:2] < 3.0) and np.all(ratio[2:] > 10.0)
    # one clean part: every contact sits near the median spread
    single = contact_vote_ratio(points[:200], type("Outputs", (), {"offset": votes[:200] - points[:200]})(),
                                np.arange(200), np.arange(200))
    assert 0.9 < np.median(single) < 1.1 and single.max() < 4.0
