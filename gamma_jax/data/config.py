"""Dataset configurations: a `cpu` preset small enough for a laptop and a `gpu` preset at the paper's scale.

Paper: 562 objects (328 train, 94 validation, 140 test), 20 joint states x 5 views an object, 448x448 depth resampled
to 10000 points. Our test set is split in two: unseen instances of the training categories and unseen categories.
"""

from __future__ import annotations

import dataclasses

from gamma_jax.objects.types import TRAINING_CATEGORIES, UNSEEN_CATEGORIES
from gamma_jax.sim.camera import CameraRanges, Intrinsics
from gamma_jax.sim.render import Padding, RenderConfig

# A split renders hundreds of objects x 100 views: one compiled program for nearly all of them (each new padded size
# costs a 3-4 s compile on an H100; the default steps made ~6 sizes per 14 objects) beats the extra padded rows.
SPLIT_PADDING = Padding(boxes=64, hulls=16, planes=64)

SPLITS = ("train", "validation", "unseen-instances", "unseen-categories")


@dataclasses.dataclass(frozen=True)
class DataConfig:
    """How many objects per category each split holds, and how each object is rendered."""

    name: str
    objects_per_category: dict[str, int]  # split -> objects of each of its categories
    states: int
    views: int
    render: RenderConfig
    seed: int = 20240

    def categories(self, split: str) -> tuple[str, ...]:
        check_split(split)
        return UNSEEN_CATEGORIES if split == "unseen-categories" else TRAINING_CATEGORIES

    @property
    def samples_per_object(self) -> int:
        return self.states * self.views


def check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")


def cpu_config() -> DataConfig:
    """Minutes on a 2-core CPU: 3/1/1/1 objects a category, 4 states x 2 views, 160x160 rays -> 2048 points."""
    return DataConfig(
        name="cpu",
        objects_per_category={"train": 3, "validation": 1, "unseen-instances": 1, "unseen-categories": 1},
        states=4,
        views=2,
        render=RenderConfig(intrinsics=Intrinsics(160, 160), ranges=CameraRanges(), num_points=2048, chunk=4096,
                            backend="native"),
    )


def gpu_config() -> DataConfig:
    """The paper's scale: 328 train / 94 validation / 80 + 60 test objects, 20 states x 5 views, 448x448 -> 10000."""
    return DataConfig(
        name="gpu",
        objects_per_category={"train": 82, "validation": 24, "unseen-instances": 20, "unseen-categories": 20},
        states=20,
        views=5,
        render=RenderConfig(intrinsics=Intrinsics(448, 448), ranges=CameraRanges(), num_points=10000, chunk=8192,
                            backend="polytope", padding=SPLIT_PADDING),
    )


PRESETS = {"cpu": cpu_config, "gpu": gpu_config}


def get_config(name: str) -> DataConfig:
    if name not in PRESETS:
        raise ValueError(f"unknown data config {name!r}; expected one of {tuple(PRESETS)}")
    return PRESETS[name]()
