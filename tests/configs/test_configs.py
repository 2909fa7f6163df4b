"""The config registry, `--set` overrides and the one serialiser, checked against the shipped checkpoints' records."""

from __future__ import annotations

import copy
import dataclasses
import json

import pytest

from gamma_jax import configs
from gamma_jax.assets import checkpoint
from gamma_jax.configs import ConfigError, FrozenMapping, from_dict, to_dict
from gamma_jax.configs import registry
from gamma_jax.data.config import DataConfig
from gamma_jax.model.config import NetConfig
from gamma_jax.training.config import TrainConfig
from gamma_jax.training.run import resolve

RECIPE_FIELDS = ("net", "batch_size", "epochs", "seg_only_epochs", "warmup_epochs", "learning_rate",
                 "final_lr_fraction", "augment", "sensor", "checkpoint_every", "keep_checkpoints", "seed")


def shipped(name: str) -> tuple[dict, dict]:
    folder = checkpoint(name)
    return json.loads((folder / "net_config.json").read_text()), json.loads((folder / "record.json").read_text())


def test_every_preset_builds_hashes_and_round_trips_through_json():
    assert {"data", "render", "net", "train", "infer", "sensor", "augment"} <= set(configs.sections())
    for section in configs.sections():
        assert configs.names(section), section
        for name in configs.names(section):
            config = configs.get(section, name)
            assert dataclasses.is_dataclass(config) and isinstance(config, configs.config_type(section))
            assert hash(config) == hash(configs.get(section, name)) and config == configs.get(section, name)
            text = json.dumps(to_dict(config))
            assert from_dict(type(config), json.loads(text)) == config, (section, name)
    assert len({configs.get("train", n) for n in configs.names("train")}) == len(configs.names("train"))
    with pytest.raises(ConfigError, match="unknown train config 'tpu'"):
        configs.get("train", "tpu")
    with pytest.raises(ConfigError, match="unknown config section 'grip'"):
        configs.names("grip")


def test_data_config_holds_a_frozen_mapping_with_the_old_serialised_form():
    config = configs.get("data", "cpu")
    counts = config.objects_per_category
    assert isinstance(counts, FrozenMapping) and isinstance(counts, dict) and counts["train"] == 50
    assert {config: 1}[configs.get("data", "cpu")] == 1  # hashable, by value
    with pytest.raises(TypeError, match="immutable"):
        counts["train"] = 3
    with pytest.raises(TypeError, match="immutable"):
        counts.update(train=3)
    assert copy.deepcopy(counts) == counts and type(copy.deepcopy(counts)) is FrozenMapping
    # the manifest's form: a plain JSON object, as when the field was a dict
    assert to_dict(config)["objects_per_category"] == json.loads(json.dumps(dataclasses.asdict(config)))[
        "objects_per_category"] == {"train": 50, "validation": 1, "unseen-instances": 1, "unseen-categories": 1}
    bigger = dataclasses.replace(config, objects_per_category={**counts, "train": 99})  # a plain dict is frozen
    assert isinstance(bigger.objects_per_category, FrozenMapping) and hash(bigger) != hash(config)
    with pytest.raises(ValueError, match="a count for each split"):
        dataclasses.replace(config, objects_per_category={"train": 3})


@pytest.mark.parametrize("name", ["gamma_gpu", "gamma_cpu", "gamma_cpu_level"])
def test_shipped_checkpoints_json_loads_with_the_one_serialiser(name):
    net_json, record = shipped(name)
    net = from_dict(NetConfig, net_json)
    assert to_dict(net) == {"input_frame": "camera", **net_json}  # written before input_frame existed: camera
    train = from_dict(TrainConfig, record["train_config"])
    written = to_dict(train)
    assert {k: written[k] for k in record["train_config"]} == {**record["train_config"],
                                                                "data": {**written["data"],
                                                                         **record["train_config"]["data"]}}
    if "init_from" not in record["train_config"]:  # written before these fields existed: they take their defaults
        assert train.init_from is None and not train.data.in_memory
    else:  # gamma_gpu's stage 4: a warm start rendered into memory
        assert train.init_from and train.data.in_memory
    with pytest.raises(ConfigError, match=r"NetConfig\.sa_levels\[0\]\.radii: expected a tuple"):
        from_dict(NetConfig, {**net_json, "sa_levels": [{**net_json["sa_levels"][0], "radii": 0.1}]})
    with pytest.raises(ConfigError, match=r"TrainConfig\.epochs: expected an int, got 'many'"):
        from_dict(TrainConfig, {**record["train_config"], "epochs": "many"})


def _same_recipe(preset: TrainConfig, written: dict) -> None:
    recipe = from_dict(TrainConfig, written)
    for field in RECIPE_FIELDS:
        assert getattr(preset, field) == getattr(recipe, field), field


def test_the_registry_presets_are_the_recipes_of_the_shipped_weights():
    # gamma_cpu: `gamma-jax train --config cpu`
    net_json, record = shipped("gamma_cpu")
    run = resolve("cpu")
    _same_recipe(run.train, record["train_config"])
    assert run.net == from_dict(NetConfig, net_json)
    data = record["data"]
    assert (run.data.name, run.data.seed, run.data.states, run.data.views) == (data["preset"], data["seed"],
                                                                               data["states"], data["views"])
    assert 4 * run.data.objects_per_category["train"] == data["train_objects"] == 200
    assert run.train.data.validation_every == data["validation_every"] and not run.train.data.in_memory
    # gamma_cpu_level: the same with --set net.input_frame=level
    level_json, level_record = shipped("gamma_cpu_level")
    level = resolve("cpu", {"net": {"input_frame": "level"}})
    _same_recipe(level.train, level_record["train_config"])
    assert level.net == from_dict(NetConfig, level_json)
    # gamma_gpu: `--config gpu` (stage 1), `--config gpu_finetune` (stage 2), `--config gpu_finetune2` (stage 3),
    # `--config gpu_finetune3` (stage 4, the record's top level)
    net_json, record = shipped("gamma_gpu")
    stages = [resolve(name) for name in ("gpu", "gpu_finetune", "gpu_finetune2", "gpu_finetune3")]
    for run, written in zip(stages[:3], record["stages"]):
        _same_recipe(run.train, written["train_config"])
    _same_recipe(stages[3].train, record["train_config"])
    assert record["stages"][3]["train_config"] == record["train_config"]
    assert [s["stage"] for s in record["stages"]] == [1, 2, 3, 4]
    assert all(run.net == from_dict(NetConfig, net_json) for run in stages)
    for before, run in zip(stages, stages[1:]):
        assert run.train.init_from == f"out/train/{before.train.name}/inference"
    # stages 1-3 trained on the same data (written with stage 3), stage 4 on its own
    for run, data in zip(stages, [record["stages"][2]["data"]] * 3 + [record["data"]]):
        assert (run.data.seed, run.data.states, run.data.views) == (data["seed"], data["states"], data["views"])
        assert 4 * run.data.objects_per_category["train"] == data["train_objects"]
        assert run.train.data.in_memory and run.train.data.validation_every == data["validation_every"] == 10
        assert run.data.render == configs.get("render", "gpu")
    assert record["stages"][2]["data"]["train_objects"] == 328 and record["data"]["train_objects"] == 640
    assert stages[3].data.object_variety == record["data"]["object_variety"] == 1


def test_overrides_set_typed_fields_and_name_the_field_that_is_wrong():
    base = configs.get("train", "cpu")
    changed = configs.override(base, {"epochs": "3", "learning_rate": "5e-4", "augment.noise_fraction": "0.1,0.2",
                                      "data.in_memory": "true", "init_from": "runs/a", "sensor.dropout": 0.05})
    assert (changed.epochs, changed.learning_rate, changed.augment.noise_fraction) == (3, 5e-4, (0.1, 0.2))
    assert changed.data.in_memory and changed.init_from == "runs/a" and changed.sensor.dropout == 0.05
    assert base == configs.get("train", "cpu")  # presets are values: the original is untouched
    assert configs.override(changed, {"init_from": "none"}).init_from is None
    data = configs.get("data", "cpu", {"objects_per_category.train": "7", "render.backend": "mjx",
                                       "render.intrinsics.width": "64"})
    assert data.objects_per_category["train"] == 7 and data.render.backend == "mjx"
    assert data.render.intrinsics.width == 64
    bad = [({"epoch": "3"}, r"train\.epoch: TrainConfig has no field 'epoch'"),
           ({"epochs": "three"}, r"train\.epochs: expected an int, got 'three'"),
           ({"epochs": "2.5"}, r"train\.epochs: expected an int, got 2\.5"),
           ({"data.in_memory": "maybe"}, r"train\.data\.in_memory: expected a bool"),
           ({"augment.noise_fraction": "0.1"}, r"train\.augment\.noise_fraction: expected 2 values"),
           ({"augment": "paper"}, r"train\.augment is an AugmentConfig: set one of its fields"),
           ({"epochs.x": "1"}, r"train\.epochs is an int value: it has no field 'x'"),
           ({"epochs": "0"}, r"train\.epochs='0': epochs must be >= 1, got 0")]
    for change, message in bad:
        with pytest.raises(ConfigError, match=message):
            configs.get("train", "cpu", change)
    with pytest.raises(ConfigError, match=r"render\.backend: 'gpu' is not one of \('mjx', 'native', 'polytope'\)"):
        configs.get("render", "cpu", {"backend": "gpu"})
    with pytest.raises(ConfigError, match=r"data\.objects_per_category\.tests: no key 'tests'"):
        configs.get("data", "cpu", {"objects_per_category.tests": "1"})
    with pytest.raises(ConfigError, match=r"net\.fps='fastest': fps must be one of"):
        configs.get("net", "cpu", {"fps": "fastest"})


def test_assignments_parse_per_section_and_resolve_follows_the_train_config():
    parsed = configs.parse_assignments(["train.net=authors", "net.input_frame=level", "data.states=2"],
                                       ("train", "net", "data"))
    assert parsed == {"train": {"net": "authors"}, "net": {"input_frame": "level"}, "data": {"states": "2"}}
    run = resolve("cpu", parsed)
    assert run.train.net == "authors" and run.net == dataclasses.replace(configs.get("net", "authors"),
                                                                         input_frame="level")
    assert run.data.states == 2 and run.data.name == "cpu"
    with pytest.raises(ConfigError, match=r"unknown config section 'infer'; this command's sections are train"):
        configs.parse_assignments(["infer.eps=0.1"], ("train", "net", "data"))
    with pytest.raises(ConfigError, match="expected SECTION.FIELD=VALUE"):
        configs.parse_assignments(["epochs=3"], ("train",))


def test_sections_can_be_registered_by_later_stages(monkeypatch):
    monkeypatch.setattr(registry, "_SECTIONS", {k: list(v) for k, v in registry._SECTIONS.items()})

    @dataclasses.dataclass(frozen=True)
    class ToyConfig:
        proposals: int = 64
        width: float = 0.08

    configs.register("toy", {"cpu": ToyConfig, "gpu": lambda: ToyConfig(proposals=1024)})
    configs.register("toy", lambda: {"wide": lambda: ToyConfig(width=0.12)})  # loaded on first use
    assert "toy" in configs.sections() and configs.names("toy") == ("cpu", "gpu", "wide")
    assert configs.get("toy", "gpu", {"width": "0.1"}) == ToyConfig(proposals=1024, width=0.1)
    with pytest.raises(ConfigError, match=r"already has presets \['cpu'\]"):
        configs.register("toy", {"cpu": ToyConfig})
    with pytest.raises(ConfigError, match="Python identifier"):
        configs.register("eval toy", {"cpu": ToyConfig})
