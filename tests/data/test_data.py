"""Dataset splits (no leaks), resumable sharded generation, and the render command's file format."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from gamma_jax.cli import main
from gamma_jax.data.config import SPLITS, cpu_config, get_config, gpu_config
from gamma_jax.data.generate import generate_split
from gamma_jax.data.shards import CLOUD_KEYS, META_KEYS, ShardError, read_shard
from gamma_jax.data.splits import split_objects
from gamma_jax.objects.types import TRAINING_CATEGORIES, UNSEEN_CATEGORIES
from gamma_jax.sim.camera import Intrinsics


def tiny_config():
    cfg = cpu_config()
    render = dataclasses.replace(cfg.render, intrinsics=Intrinsics(48, 48), num_points=256)
    return dataclasses.replace(cfg, render=render, states=2, views=1,
                               objects_per_category={"train": 1, "validation": 1, "unseen-instances": 1,
                                                     "unseen-categories": 1})


@pytest.mark.parametrize("config", [cpu_config(), gpu_config()], ids=["cpu", "gpu"])
def test_splits_never_share_objects_or_unseen_categories(config):
    seen = {}
    for split in SPLITS:
        objects = split_objects(config, split)
        assert len(objects) == config.objects_per_category[split] * len(config.categories(split))
        for spec in objects:
            assert (spec.category, spec.seed) not in seen, f"{spec} also in {seen[(spec.category, spec.seed)]}"
            seen[(spec.category, spec.seed)] = split
        categories = {o.category for o in objects}
        if split == "unseen-categories":
            assert categories == set(UNSEEN_CATEGORIES)
        else:
            assert categories == set(TRAINING_CATEGORIES)
    # growing the training split leaves the other splits as they were
    bigger = dataclasses.replace(config, objects_per_category={**config.objects_per_category, "train": 99})
    for split in SPLITS[1:]:
        assert split_objects(bigger, split) == split_objects(config, split)
    assert split_objects(bigger, "train")[: len(split_objects(config, "train"))] != ()


def test_paper_scale_preset():
    cfg = get_config("gpu")
    assert sum(len(split_objects(cfg, s)) for s in ("train",)) == 328
    assert len(split_objects(cfg, "validation")) == 96
    assert cfg.samples_per_object == 100 and cfg.render.num_points == 10000
    assert cfg.render.intrinsics.width == 448
    with pytest.raises(ValueError, match="unknown data config"):
        get_config("tpu")


def test_nearly_closed_share_reaches_the_rendered_states(tmp_path):
    """DataConfig.closed_fraction is validated and reaches the states render_pool draws: with all joints nearly
    closed, every rendered joint value lies in the bottom closed_span of its range."""
    from gamma_jax.data.online import render_pool

    with pytest.raises(ValueError, match="closed_fraction"):
        dataclasses.replace(tiny_config(), closed_fraction=-0.1)
    with pytest.raises(ValueError, match="closed_span"):
        dataclasses.replace(tiny_config(), closed_span=1.5)
    cfg = dataclasses.replace(tiny_config(), closed_fraction=1.0, closed_span=0.05)
    arrays = render_pool(cfg, "train", limit=1, progress=False, workers=0)
    low, high = arrays["part_range"][..., 0], arrays["part_range"][..., 1]
    assert np.isfinite(low).all()
    values = arrays["part_state"]
    assert ((values - low) <= 0.05 * (high - low) + 1e-6).all()
    assert ((values - low) >= -1e-6).all()


def test_generation_resumes_and_repairs(tmp_path):
    cfg = tiny_config()
    out = tmp_path / "train"
    first = generate_split(cfg, "train", out, limit=2, progress=False)
    assert first["rendered"] == 2
    shard0, shard1 = out / "shard_00000.npz", out / "shard_00001.npz"
    kept = shard0.read_bytes()
    # a kill mid-write leaves a .tmp; a truncated shard is a corrupt file
    (out / "shard_00002.npz.tmp").write_bytes(b"partial")
    shard1.write_bytes(shard1.read_bytes()[:200])
    with pytest.raises(ShardError, match="shard_00001"):
        read_shard(shard1)
    second = generate_split(cfg, "train", out, progress=False)
    assert second["skipped"] == 1 and second["rendered"] == 3 and second["repaired"] == ["shard_00001.npz"]
    assert shard0.read_bytes() == kept  # nothing already written is rewritten
    assert not list(out.glob("*.tmp"))
    shards = sorted(out.glob("shard_*.npz"))
    assert len(shards) == 4
    for path in shards:
        arrays = read_shard(path)
        assert arrays["points"].shape == (2, 256, 3)
        assert set(np.unique(arrays["cls"])) <= {0, 1, 2}
        assert (arrays["cls"] > 0).any(), f"{path.name}: no moving points visible in any sample"
        assert str(arrays["split"]) == "train"
    # regenerating the repaired shard gives the same clouds as an uninterrupted run (seeded per object)
    fresh = generate_split(cfg, "train", tmp_path / "fresh", limit=2, progress=False)
    assert fresh["rendered"] == 2
    np.testing.assert_array_equal(read_shard(tmp_path / "fresh" / "shard_00001.npz")["points"],
                                  read_shard(shard1)["points"])
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["split"] == "train" and len(manifest["objects"]) == 4 and manifest["commit"]
    with pytest.raises(ValueError, match="another config or split"):
        generate_split(dataclasses.replace(cfg, states=3), "train", out, progress=False)


def test_render_command_writes_shard_format(tmp_path, capsys):
    from gamma_jax.objects.procedural import generate_folders

    (folder,) = generate_folders("microwave", 1, 5, tmp_path / "objects")
    out = tmp_path / "clouds.npz"
    assert main(["render", str(folder), "--states", "2", "--views", "2", "--seed", "3", "--out", str(out),
                 "--png", "1"]) == 0
    report = json.loads(capsys.readouterr().out)
    arrays = read_shard(out)
    assert set(CLOUD_KEYS + META_KEYS) <= set(arrays)
    assert arrays["points"].shape[0] == 4 == report["samples"]
    assert arrays["part_type"].shape[1] >= 1
    assert (tmp_path / "clouds_0.png").stat().st_size > 10_000
    # the same states repeat across the views of a state
    np.testing.assert_array_equal(arrays["qpos"][0], arrays["qpos"][1])
    assert not np.array_equal(arrays["camera_position"][0], arrays["camera_position"][1])


def test_render_command_rejects_bad_input(tmp_path, capsys):
    assert main(["render", str(tmp_path / "missing"), "--out", str(tmp_path / "x.npz")]) == 2
    assert "missing" in capsys.readouterr().err


def test_online_pool_holds_the_shards_samples(tmp_path):
    """Rendering a split into memory gives exactly the arrays the shards of the same split hold."""
    from gamma_jax.data.online import render_pool

    cfg = tiny_config()
    generate_split(cfg, "unseen-categories", tmp_path, limit=3, progress=False)
    pool = render_pool(cfg, "unseen-categories", limit=3, progress=False)
    shards = [read_shard(tmp_path / f"shard_{i:05d}.npz") for i in range(3)]
    samples = cfg.samples_per_object
    assert pool["points"].shape == (3 * samples, 256, 3)
    width = pool["part_type"].shape[1]
    for i, shard in enumerate(shards):
        rows = slice(i * samples, (i + 1) * samples)
        assert set(pool["category"][rows]) == {str(shard["category"])}
        assert set(pool["object"][rows]) == {str(shard["object"])}
        np.testing.assert_allclose(pool["diagonal"][rows], float(shard["diagonal"]))
        for key in CLOUD_KEYS:
            if key.startswith("part_"):
                k = shard[key].shape[1]
                np.testing.assert_array_equal(pool[key][rows, :k], shard[key], err_msg=key)
                assert (pool["part_type"][rows, k:] == 0).all() and k <= width
            elif key != "qpos":
                np.testing.assert_array_equal(pool[key][rows], shard[key], err_msg=key)
