"""Object splits decided by seeds: which procedural objects belong to which split, recorded and leak-free.

Every (split, category) pair draws its object seeds from its own child of `SeedSequence(config.seed)`, keyed by
the split's and category's index, so splits can never share an object, and growing one split never changes another.
Unseen categories (safe, washing machine, table) appear only in `unseen-categories`, and always at variety 0:
`DataConfig.object_variety` changes the shapes of the training categories only (same seeds, new generator level;
their names get a `_v<level>` suffix so shards of two levels never mix).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gamma_jax.data.config import SPLITS, DataConfig, check_split
from gamma_jax.objects.types import ALL_CATEGORIES, TRAINING_CATEGORIES


@dataclasses.dataclass(frozen=True)
class ObjectSpec:
    """One object of a split: procedural `category` generated from `seed`, stored as `name`."""

    split: str
    category: str
    seed: int
    index: int  # position within its split (the shard number)
    variety: int = 0  # procedural generator level (gamma_jax.objects.procedural.VARIETY_LEVELS)

    @property
    def name(self) -> str:
        return f"{self.category}_{self.seed:016x}" + (f"_v{self.variety}" if self.variety else "")


def split_objects(config: DataConfig, split: str) -> tuple[ObjectSpec, ...]:
    """The objects of `split`, in a fixed order (categories interleaved so partial runs stay balanced)."""
    check_split(split)
    count = config.objects_per_category[split]
    per_category = []
    for category in config.categories(split):
        key = (SPLITS.index(split), ALL_CATEGORIES.index(category))
        seq = np.random.SeedSequence(config.seed, spawn_key=key)
        seeds = seq.generate_state(count, np.uint64) >> np.uint64(1)
        per_category.append([(category, int(s)) for s in seeds])
    ordered = [pair for group in zip(*per_category) for pair in group]
    return tuple(ObjectSpec(split, c, s, i, config.object_variety if c in TRAINING_CATEGORIES else 0)
                 for i, (c, s) in enumerate(ordered))


def _spec_record(spec: ObjectSpec) -> dict:
    """A spec as JSON; `variety` only when it is not 0, so records of variety-0 splits stay as they were."""
    record = dataclasses.asdict(spec) | {"name": spec.name}
    if not spec.variety:
        del record["variety"]
    return record


def split_record(config: DataConfig) -> dict:
    """JSON-able record of every split's objects (written beside the shards)."""
    return {split: [_spec_record(o) for o in split_objects(config, split)]
            for split in SPLITS}
