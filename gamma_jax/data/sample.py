"""Labelled clouds as one typed pytree: what training batches, sensor simulation and augmentation carry.

A `Sample` is N points (camera frame, metres; the normalised frame after `loader.normalize_batch`) with their
per-point labels (`gamma_jax.sim.labels.PointLabels`: class, instance, offset, projection, direction), under any
leading batch axes, plus an optional per-cloud `weight` (evaluation batches mark padding clouds with 0). Functions
that move points (sensor noise, dropout, augmentation) take and return a Sample, so a point's labels travel with it.

Files keep their string keys (`gamma_jax.data.shards`); `from_arrays` / `as_arrays` convert at that boundary.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

import jax
import numpy as np
from flax import struct

from gamma_jax.sim.labels import PointLabels

LABEL_FIELDS = tuple(field.name for field in dataclasses.fields(PointLabels))
ARRAY_KEYS = ("points",) + LABEL_FIELDS  # the shard keys a Sample is made of


@struct.dataclass
class Sample:
    """Labelled clouds (..., N): points (..., N, 3), labels (..., N[, 3]), weight (...,) or None (all real)."""

    points: jax.Array
    labels: PointLabels
    weight: jax.Array | None = None

    @classmethod
    def from_arrays(cls, arrays: Mapping, index=None) -> "Sample":
        """The Sample under `arrays`' shard keys (and `weight` when present), rows `index` of each when given."""
        missing = [key for key in ARRAY_KEYS if key not in arrays]
        if missing:
            raise KeyError(f"a labelled cloud needs the arrays {list(ARRAY_KEYS)}; missing {missing}")
        take = (lambda value: value) if index is None else (lambda value: value[index])
        return cls(points=take(arrays["points"]),
                   labels=PointLabels(**{name: take(arrays[name]) for name in LABEL_FIELDS}),
                   weight=take(arrays["weight"]) if "weight" in arrays else None)

    def as_arrays(self) -> dict[str, np.ndarray]:
        """The points and labels under the shard keys (the weight is not a shard key and is left out)."""
        return {"points": self.points, **{name: getattr(self.labels, name) for name in LABEL_FIELDS}}
