"""Dataset configurations: presets from a smoke test to the paper's scale (see `PRESETS`, in gamma_jax.configs).

Paper: 562 objects (328 train, 94 validation, 140 test), 20 joint states x 5 views an object, 448x448 depth resampled
to 10000 points. Our test set is split in two: unseen instances of the training categories and unseen categories.
`RENDER_PRESETS` are the two ways of rendering an object (CPU: 160x160 rays -> 2048 points, native caster; GPU:
448x448 -> 10000 points, polytope caster) that the data presets use.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from gamma_jax.configs.serialize import FrozenMapping
from gamma_jax.objects.types import TRAINING_CATEGORIES, UNSEEN_CATEGORIES
from gamma_jax.sim.camera import CameraRanges, Intrinsics
from gamma_jax.sim.render import Padding, RenderConfig

# A split renders hundreds of objects x 100 views: one compiled program for nearly all of them (each new padded size
# costs a 3-4 s compile on an H100; the default steps made ~6 sizes per 14 objects) beats the extra padded rows.
SPLIT_PADDING = Padding(boxes=64, hulls=16, planes=64)

SPLITS = ("train", "validation", "unseen-instances", "unseen-categories")


@dataclasses.dataclass(frozen=True)
class DataConfig:
    """How many objects per category each split holds, and how each object is rendered.

    `object_variety` is the procedural generator's variety level for the training categories of every split
    (gamma_jax.objects.procedural.VARIETY_LEVELS): 0, the default, is the original generator, byte for byte (the
    test splits and Table I); 1 adds horizontally hinged doors and unequal drawer stacks. The unseen categories are
    always generated at level 0. `closed_fraction` / `closed_span`: the share of joints drawn nearly closed, from the
    bottom `closed_span` of their range (`gamma_jax.sim.scene.sample_states`; 0, the default, is the paper's uniform
    states).
    """

    name: str
    objects_per_category: Mapping[str, int]  # split -> objects of each of its categories (every split)
    states: int
    views: int
    render: RenderConfig
    seed: int = 20240
    object_variety: int = 0
    closed_fraction: float = 0.0
    closed_span: float = 0.1

    def __post_init__(self):
        if isinstance(self.closed_fraction, bool) or not 0.0 <= self.closed_fraction <= 1.0:
            raise ValueError(f"closed_fraction must lie in [0, 1], got {self.closed_fraction!r}")
        if isinstance(self.closed_span, bool) or not 0.0 < self.closed_span <= 1.0:
            raise ValueError(f"closed_span must lie in (0, 1], got {self.closed_span!r}")
        from gamma_jax.objects.procedural import VARIETY_LEVELS

        if self.object_variety not in VARIETY_LEVELS:
            raise ValueError(f"object_variety must be one of {tuple(VARIETY_LEVELS)}, got {self.object_variety!r}")
        counts = self.objects_per_category
        if not isinstance(counts, Mapping) or set(counts) != set(SPLITS):
            raise ValueError(f"objects_per_category needs a count for each split {SPLITS}, got {counts!r}")
        if any(isinstance(n, bool) or not isinstance(n, int) or n < 0 for n in counts.values()):
            raise ValueError(f"objects_per_category: counts must be ints >= 0, got {dict(counts)}")
        if self.states < 1 or self.views < 1:
            raise ValueError(f"states and views must be >= 1, got {self.states} and {self.views}")
        object.__setattr__(self, "objects_per_category", FrozenMapping(counts))  # hashable, still a dict

    def categories(self, split: str) -> tuple[str, ...]:
        check_split(split)
        return UNSEEN_CATEGORIES if split == "unseen-categories" else TRAINING_CATEGORIES

    @property
    def samples_per_object(self) -> int:
        return self.states * self.views


def check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; expected one of {SPLITS}")


def cpu_render() -> RenderConfig:
    """160x160 rays resampled to 2048 points with MuJoCo's native ray caster (the 2-core CPU path)."""
    return RenderConfig(intrinsics=Intrinsics(160, 160), ranges=CameraRanges(), num_points=2048, chunk=4096,
                        backend="native")


def gpu_render() -> RenderConfig:
    """448x448 rays resampled to 10000 points (the authors' clouds) with the polytope caster (the accelerator
    path), split-wide padding so one compiled program serves nearly every object."""
    return RenderConfig(intrinsics=Intrinsics(448, 448), ranges=CameraRanges(), num_points=10000, chunk=8192,
                        backend="polytope", padding=SPLIT_PADDING)


def smoke_config() -> DataConfig:
    """A smoke test: 3/1/1/1 objects a category, 4 states x 2 views, cpu rendering (96 training clouds)."""
    return DataConfig(name="smoke", objects_per_category={"train": 3, "validation": 1, "unseen-instances": 1,
                                                          "unseen-categories": 1},
                      states=4, views=2, render=cpu_render())


def cpu_config() -> DataConfig:
    """What the shipped gamma_cpu weights trained on: 50 training objects a category (200 objects x 4 states x 2
    views = 1600 clouds of 2048 points), 1 object a category in the other splits."""
    return DataConfig(name="cpu", objects_per_category={"train": 50, "validation": 1, "unseen-instances": 1,
                                                        "unseen-categories": 1},
                      states=4, views=2, render=cpu_render())


def gpu_config() -> DataConfig:
    """The paper's scale: 328 train / 96 validation / 80 + 60 test objects, 20 states x 5 views, 448x448 -> 10000."""
    return DataConfig(name="gpu", objects_per_category={"train": 82, "validation": 24, "unseen-instances": 20,
                                                        "unseen-categories": 20},
                      states=20, views=5, render=gpu_render())


def gpu_train_config() -> DataConfig:
    """What the shipped gamma_gpu weights trained on: the gpu preset with 8 joint states an object (328 objects x 40
    views = 13120 clouds, rendered into the accelerator host's memory)."""
    return dataclasses.replace(gpu_config(), name="gpu_train", states=8)


def gpu_train_variety_config() -> DataConfig:
    """gamma_gpu's fourth stage: the generator's variety level 1 (flip-up / drop-down flaps, drop-down-door ovens,
    unequal drawer stacks) and 160 training objects a category (640 objects x 4 states x 5 views = 12800 clouds);
    validation at variety 1 too. The test splits are not drawn from this preset (their categories keep variety 0
    in every preset that evaluates)."""
    counts = {**gpu_config().objects_per_category, "train": 160}
    return dataclasses.replace(gpu_config(), name="gpu_train_variety", states=4, object_variety=1,
                               objects_per_category=counts)


PRESETS = {"smoke": smoke_config, "cpu": cpu_config, "gpu": gpu_config, "gpu_train": gpu_train_config,
           "gpu_train_variety": gpu_train_variety_config}
RENDER_PRESETS = {"cpu": cpu_render, "gpu": gpu_render}


def get_config(name: str) -> DataConfig:
    """The data preset `name` (`gamma_jax.configs.get("data", name)`)."""
    from gamma_jax.configs import get

    return get("data", name)
