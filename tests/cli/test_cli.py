"""The command line: preset choices come from the config registry, `--set` reaches the library's configs and
refuses unknown sections, fields and wrong types with one line naming the field."""

from __future__ import annotations

import argparse
import dataclasses
import json

import pytest

from gamma_jax import configs
from gamma_jax.cli import build_parser, main
from gamma_jax.configs import registry

PRESET_FLAGS = ("--config", "--infer", "--sensor")


def parsers(parser: argparse.ArgumentParser, path: tuple[str, ...] = ()):
    """(command path, parser) of every (sub)command."""
    yield path, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from parsers(child, path + (name,))


def test_every_preset_choice_comes_from_the_registry():
    seen = set()
    for path, parser in parsers(build_parser()):
        for action in parser._actions:
            section = getattr(action, "config_section", None)
            if set(action.option_strings) & set(PRESET_FLAGS):
                assert section is not None, f"{' '.join(path)} {action.option_strings}: choices typed by hand"
            if section is not None:
                assert tuple(action.choices) == configs.names(section), (path, section)
                assert action.default is None or action.default in configs.names(section)
                seen.add((" ".join(path), section))
            elif action.choices and not isinstance(action, argparse._SubParsersAction):
                for other in configs.sections():  # no hand-typed copy of a registry's names anywhere
                    assert set(action.choices) != set(configs.names(other)), (path, action.option_strings)
    assert {("train", "train"), ("predict", "infer"), ("render", "render"), ("data generate", "data"),
            ("eval modeling", "render"), ("eval modeling", "sensor"), ("eval table1", "data")} <= seen


def test_a_registered_preset_becomes_a_choice(monkeypatch):
    monkeypatch.setattr(registry, "_SECTIONS", {k: list(v) for k, v in registry._SECTIONS.items()})
    configs.register("infer", {"loose": lambda: dataclasses.replace(configs.get("infer", "default"), eps=0.2)})
    args = build_parser().parse_args(["predict", "cloud.npy", "--infer", "loose", "--out", "x.json"])
    assert args.infer == "loose"


def test_set_reaches_the_config_of_data_generate(tmp_path):
    out = tmp_path / "train"
    code = main(["data", "generate", "--config", "smoke", "--split", "train", "--limit", "0", "--out", str(out),
                 "--set", "data.states=3", "--set", "data.render.intrinsics.width=64"])
    assert code == 0
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["config"]["states"] == 3 and manifest["config"]["render"]["intrinsics"]["width"] == 64
    assert manifest["config"]["name"] == "smoke"


@pytest.mark.parametrize("argv, message", [
    (["train", "--set", "train.epoch=3"], "train.epoch: TrainConfig has no field 'epoch'"),
    (["train", "--set", "train.epochs=three"], "train.epochs: expected an int, got 'three'"),
    (["train", "--set", "net.input_frame=sideways"], "net.input_frame='sideways': input_frame must be one of"),
    (["train", "--set", "infer.eps=0.1"], "unknown config section 'infer'; this command's sections are train, net"),
    (["train", "--set", "epochs=3"], "expected SECTION.FIELD=VALUE"),
    (["predict", "missing.npy", "--set", "infer.eps=-1", "--out", "x.json"], "infer.eps='-1': invalid InferConfig"),
    (["eval", "table1", "--set", "data.render.backend=cuda", "--out", "x"],
     "data.render.backend: 'cuda' is not one of ('mjx', 'native', 'polytope')"),
    (["eval", "manipulation", "--split", "unseen-instances", "--object-batch", "0", "--out", "x.json"],
     "--object-batch 0: must be at least 1"),
    (["eval", "manipulation", "--split", "unseen-instances", "--set", "infer.split_method=optics", "--out", "x.json"],
     "split_method 'optics'"),
])
def test_bad_overrides_are_one_clear_error(argv, message, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing may be written or trained before the error
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("gamma-jax: error: ") and message in err and err.count("\n") == 1
    assert not any(tmp_path.iterdir())


def test_test_only_switches_are_not_options():
    with pytest.raises(SystemExit):
        build_parser().parse_args(["train", "--stop-after-steps", "3"])
