"""Procedural articulated objects for the seven GAMMA categories, in metres, Z up, floor at z = 0, front facing -X.

Links are built from boxes and convex prism meshes only (no cylinders: the ray caster skips them). Each object has
a "body" root and at least one door, drawer or lid; dials are "knob" links on continuous joints. Dimensions, panel
thicknesses, gaps, bevels, handle types and layouts are drawn from `numpy.random.default_rng(seed)`, so the same
(category, seed) always gives the same object. `generate_folders` writes a batch as PartNet-Mobility folders.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from gamma_jax.objects.procedural.cabinet import generate_cabinet
from gamma_jax.objects.procedural.door import generate_door
from gamma_jax.objects.procedural.microwave import generate_microwave
from gamma_jax.objects.procedural.refrigerator import generate_refrigerator
from gamma_jax.objects.procedural.safe import generate_safe
from gamma_jax.objects.procedural.table import generate_table
from gamma_jax.objects.procedural.washing_machine import generate_washing_machine
from gamma_jax.objects.types import ArticulatedObject

_GENERATORS = {
    "cabinet": generate_cabinet,
    "door": generate_door,
    "microwave": generate_microwave,
    "refrigerator": generate_refrigerator,
    "safe": generate_safe,
    "washing_machine": generate_washing_machine,
    "table": generate_table,
}
CATEGORIES = tuple(_GENERATORS)

__all__ = ["CATEGORIES", "folder_seeds", "generate", "generate_folders"]


def _check_category(category: str) -> None:
    if category not in _GENERATORS:
        raise ValueError(f"unknown procedural category {category!r}; expected one of {CATEGORIES}")


def generate(category: str, seed: int) -> ArticulatedObject:
    """The procedural object of `category` for `seed` (a non-negative int), named '<category>_s<seed>'."""
    _check_category(category)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return _GENERATORS[category](np.random.default_rng(int(seed)), f"{category}_s{int(seed)}")


def folder_seeds(seed: int, count: int) -> list[int]:
    """Per-object seeds of a batch: children of SeedSequence(seed), so batches of different sizes share a prefix."""
    return [int(child.generate_state(1, np.uint64)[0] >> np.uint64(1)) for child in
            np.random.SeedSequence(seed).spawn(count)]


def generate_folders(category: str, count: int, seed: int, out_dir: str | os.PathLike) -> list[Path]:
    """Write `count` objects of `category` as PartNet-Mobility folders `<out_dir>/<category>_<k:04d>` and return
    their paths; object k is `generate(category, folder_seeds(seed, count)[k])`."""
    from gamma_jax.objects.partnet_writer import write_partnet

    _check_category(category)
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    out = Path(out_dir)
    folders = []
    for k, object_seed in enumerate(folder_seeds(seed, count)):
        folder_name = f"{category}_{k:04d}"
        folders.append(write_partnet(generate(category, object_seed), out / folder_name, model_id=folder_name))
    return folders
