"""Procedural articulated objects for the seven GAMMA categories, in metres, Z up, floor at z = 0, front facing -X.

Links are built from boxes and convex prism meshes only (no cylinders: the ray caster skips them). Each object has
a "body" root and at least one door, drawer or lid; dials are "knob" links on continuous joints. Dimensions, panel
thicknesses, gaps, bevels, handle types and layouts are drawn from `numpy.random.default_rng(seed)`, so the same
(category, seed) always gives the same object. `generate_folders` writes a batch as PartNet-Mobility folders.

`variety` (VARIETY_LEVELS) opts into newer shapes for the training categories without touching what a seed gave
before: variety 0 is the original generator, byte for byte (the test splits and the published Table I are made from
it); variety 1 adds horizontally hinged doors (flip-up and drop-down cabinet doors, drop-down-door ovens among the
microwaves) and unequal drawer stacks. The unseen categories (safe, washing machine, table) have no variants:
asking for one is an error, so they can never be trained on new shapes by accident. Categories without variants at
a level (door, refrigerator) give their variety-0 object.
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
from gamma_jax.objects.types import UNSEEN_CATEGORIES, ArticulatedObject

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
VARIETY_LEVELS = {0: "the original generator", 1: "horizontal-hinge doors (cabinet flaps, microwave-category ovens), "
                  "unequal drawer stacks"}
MAX_VARIETY = max(VARIETY_LEVELS)
_WITH_VARIETY = ("cabinet", "microwave")  # generators taking a `variety` argument

__all__ = ["CATEGORIES", "MAX_VARIETY", "VARIETY_LEVELS", "check_variety", "folder_seeds", "generate",
           "generate_folders"]


def _check_category(category: str) -> None:
    if category not in _GENERATORS:
        raise ValueError(f"unknown procedural category {category!r}; expected one of {CATEGORIES}")


def check_variety(category: str, variety: int) -> None:
    """Refuse an unknown variety level, and any level but 0 for an unseen category."""
    if isinstance(variety, bool) or not isinstance(variety, (int, np.integer)) or variety not in VARIETY_LEVELS:
        raise ValueError(f"variety must be one of {tuple(VARIETY_LEVELS)}, got {variety!r}")
    if variety and category in UNSEEN_CATEGORIES:
        raise ValueError(f"category {category!r} is an unseen (test-only) category: it has no variety {variety} "
                         f"variants, only variety 0")


def generate(category: str, seed: int, variety: int = 0) -> ArticulatedObject:
    """The procedural object of `category` for `seed` (a non-negative int), named '<category>_s<seed>' (with
    '_v<variety>' appended when variety > 0 and the category has variants)."""
    _check_category(category)
    check_variety(category, variety)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    rng, name = np.random.default_rng(int(seed)), f"{category}_s{int(seed)}"
    if variety and category in _WITH_VARIETY:
        return _GENERATORS[category](rng, f"{name}_v{int(variety)}", variety=int(variety))
    return _GENERATORS[category](rng, name)


def folder_seeds(seed: int, count: int) -> list[int]:
    """Per-object seeds of a batch: children of SeedSequence(seed), so batches of different sizes share a prefix."""
    return [int(child.generate_state(1, np.uint64)[0] >> np.uint64(1)) for child in
            np.random.SeedSequence(seed).spawn(count)]


def generate_folders(category: str, count: int, seed: int, out_dir: str | os.PathLike,
                     variety: int = 0) -> list[Path]:
    """Write `count` objects of `category` as PartNet-Mobility folders `<out_dir>/<category>_<k:04d>` and return
    their paths; object k is `generate(category, folder_seeds(seed, count)[k], variety)`."""
    from gamma_jax.objects.partnet_writer import write_partnet

    _check_category(category)
    check_variety(category, variety)
    if count < 0:
        raise ValueError(f"count must be >= 0, got {count}")
    out = Path(out_dir)
    folders = []
    for k, object_seed in enumerate(folder_seeds(seed, count)):
        folder_name = f"{category}_{k:04d}"
        folders.append(write_partnet(generate(category, object_seed, variety), out / folder_name,
                                     model_id=folder_name))
    return folders
