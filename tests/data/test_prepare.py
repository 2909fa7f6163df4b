"""Worker-process conversion ahead of the renderer gives the same models, in the same order, as the inline loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from gamma_jax.data.prepare import converted_objects
from gamma_jax.data.splits import split_objects
from tests.helpers.tiny import tiny_data_config


def _tree_bytes(folder):
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_pool_writes_the_inline_models_in_split_order(tmp_path):
    specs = split_objects(tiny_data_config(), "train")  # one object of each training category
    inline = list(converted_objects(specs, [tmp_path / "inline" / s.name for s in specs], workers=0))
    pooled = list(converted_objects(specs, [tmp_path / "pool" / s.name for s in specs], workers=2))
    assert [s for s, _ in pooled] == list(specs)
    for (spec, a), (_, b) in zip(inline, pooled):
        assert a.name == b.name and a.exists() and b.exists()
        assert _tree_bytes(tmp_path / "inline" / spec.name) == _tree_bytes(tmp_path / "pool" / spec.name)


def test_pool_and_inline_render_the_same_clouds():
    from gamma_jax.data.online import render_pool

    cfg = dataclasses.replace(tiny_data_config(), states=1, views=1)
    inline = render_pool(cfg, "train", limit=2, progress=False, workers=0)
    pooled = render_pool(cfg, "train", limit=2, progress=False, workers=2)
    assert set(inline) == set(pooled)
    for key in inline:
        np.testing.assert_array_equal(inline[key], pooled[key], err_msg=key)


def test_mismatched_folders_are_refused(tmp_path):
    specs = split_objects(tiny_data_config(), "train")
    with pytest.raises(ValueError, match="4 specs but 1 folders"):
        list(converted_objects(specs, [tmp_path], workers=0))
