"""Training configurations: frozen dataclasses, and the presets that made (and remake) the shipped weights.

- `smoke`: minutes on 2 cores (12 training objects, 15 short epochs): checks that the pipeline runs, nothing more.
- `cpu`: the recipe of the shipped gamma_cpu weights (200 training objects, batch 8, 20 epochs; its record.json).
- `gpu`, `gpu_finetune`, `gpu_finetune2`, `gpu_finetune3`: the four stages of the shipped gamma_gpu weights (its
  record.json): clouds rendered into memory on the accelerator, 12 planned epochs at 1e-3, then warm starts at 5e-4
  and 2.5e-4 for 8 more each, then 4e-4 on more and more varied objects (`gpu_train_variety`).
- `paper`: the authors' schedule (batch 16, Adam 1e-3, 10 warm-up epochs then cosine to lr/100, 100 epochs,
  segmentation loss only for the first 5) at the paper's data scale.
`default_recipe()` is what `gamma-jax train` (and `make train`) runs without `--config`: the shipped weights' recipe
for this machine.
"""

from __future__ import annotations

import dataclasses

from gamma_jax.configs.compare import ConfigMismatchError  # noqa: F401  (re-exported: what checkpoint checks raise)
from gamma_jax.data.augment import AugmentConfig, SensorConfig


@dataclasses.dataclass(frozen=True)
class DataSource:
    """Where the training and validation clouds come from: the data preset `preset` (gamma_jax.data.config),
    either as shard directories (rendered where missing when `generate_missing` is on; resumable) or, with
    `in_memory`, rendered into host memory at the start of every call (the accelerator path: no disk round trip).
    `validation_every` keeps every k-th validation cloud."""

    preset: str = "cpu"
    train_dir: str = "out/data/cpu/train"
    validation_dir: str = "out/data/cpu/validation"
    generate_missing: bool = True
    in_memory: bool = False
    validation_every: int = 1

    def __post_init__(self):
        if self.validation_every < 1:
            raise ValueError(f"validation_every must be >= 1, got {self.validation_every}")


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run: network preset, data, optimisation schedule (in epochs), augmentation, checkpoints, seed.
    `init_from` warm-starts a new run from a checkpoint's weights (fresh optimiser, this schedule)."""

    name: str
    net: str  # gamma_jax.model.config preset name
    data: DataSource
    batch_size: int
    epochs: int
    seg_only_epochs: int  # segmentation loss only for these first epochs
    warmup_epochs: float  # linear warm-up from lr/100 to lr, then cosine to lr * final_lr_fraction
    learning_rate: float = 1e-3
    final_lr_fraction: float = 0.01
    augment: AugmentConfig = AugmentConfig.paper()
    sensor: SensorConfig = SensorConfig.off()
    checkpoint_every: int = 500  # steps
    keep_checkpoints: int = 3
    seed: int = 0
    init_from: str | None = None
    separation_weight: float = 0.0  # weight of model.losses.separation_loss (0: the authors' loss)
    separation_margin: float = 0.1  # its margin, normalised units (DBSCAN's eps is 0.075)
    offset_weight: float = 1.0  # weights of the three vector terms of model.losses.articulation_loss (1: the authors')
    projection_weight: float = 1.0
    direction_weight: float = 1.0

    def loss_weights(self) -> dict:
        """The keyword arguments of model.losses.articulation_loss that this run sets."""
        return {"separation_weight": self.separation_weight, "separation_margin": self.separation_margin,
                "offset_weight": self.offset_weight, "projection_weight": self.projection_weight,
                "direction_weight": self.direction_weight}

    def __post_init__(self):
        if self.separation_weight < 0 or self.separation_margin <= 0:
            raise ValueError(f"separation_weight must be >= 0 and separation_margin > 0, got "
                             f"{self.separation_weight} and {self.separation_margin}")
        for name in ("offset_weight", "projection_weight", "direction_weight"):
            if not 0 <= getattr(self, name) < float("inf"):
                raise ValueError(f"{name} must be finite and >= 0, got {getattr(self, name)}")
        for name in ("batch_size", "epochs", "checkpoint_every", "keep_checkpoints"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)}")
        if not 0 <= self.seg_only_epochs <= self.epochs:
            raise ValueError(f"seg_only_epochs must be in [0, epochs={self.epochs}], got {self.seg_only_epochs}")
        if self.warmup_epochs < 0 or self.learning_rate <= 0:
            raise ValueError(f"warmup_epochs must be >= 0 and learning_rate > 0, got {self.warmup_epochs} and "
                             f"{self.learning_rate}")


def shards(preset: str, **changes) -> DataSource:
    """Shard directories out/data/PRESET/{train,validation} of data preset `preset`."""
    return DataSource(preset=preset, train_dir=f"out/data/{preset}/train",
                      validation_dir=f"out/data/{preset}/validation", **changes)


def smoke_config() -> TrainConfig:
    """The smoke data preset (96 training clouds of 2048 points), cpu network, batch 4, 15 epochs (360 steps)."""
    return TrainConfig(name="smoke", net="cpu", data=shards("smoke"), batch_size=4, epochs=15, seg_only_epochs=2,
                       warmup_epochs=1.0, checkpoint_every=72)


def cpu_config() -> TrainConfig:
    """gamma_cpu's recipe: the cpu data preset (1600 clouds of 2048 points), cpu network, batch 8, 20 epochs
    (4000 steps), 2 segmentation-only, 1 warm-up, Adam 1e-3 cosine to 1e-5."""
    return TrainConfig(name="cpu", net="cpu", data=shards("cpu"), batch_size=8, epochs=20, seg_only_epochs=2,
                       warmup_epochs=1.0, checkpoint_every=200)


def gpu_config() -> TrainConfig:
    """gamma_gpu's first stage: the gpu_train data (13120 clouds of 10000 points) rendered into memory, every
    10th validation cloud, the gpu network, batch 16, 12 epochs, 1 segmentation-only, 1 warm-up, Adam 1e-3."""
    data = shards("gpu_train", in_memory=True, validation_every=10)
    return TrainConfig(name="gpu", net="gpu", data=data, batch_size=16, epochs=12, seg_only_epochs=1,
                       warmup_epochs=1.0, checkpoint_every=400, keep_checkpoints=1)


def gpu_finetune_config() -> TrainConfig:
    """gamma_gpu's second stage: a warm start from the first stage's export, Adam 5e-4, 8 epochs, no
    segmentation-only epoch."""
    return dataclasses.replace(gpu_config(), name="gpu_finetune", epochs=8, seg_only_epochs=0, learning_rate=5e-4,
                               init_from="out/train/gpu/inference")


def gpu_finetune2_config() -> TrainConfig:
    """gamma_gpu's third stage: a warm start from the second stage's export,
    Adam 2.5e-4, 8 epochs, no segmentation-only epoch."""
    return dataclasses.replace(gpu_config(), name="gpu_finetune2", epochs=8, seg_only_epochs=0, learning_rate=2.5e-4,
                               init_from="out/train/gpu_finetune/inference")


def gpu_finetune3_config() -> TrainConfig:
    """gamma_gpu's fourth stage (the shipped weights since 2026-12-16, cut at 5 of its 8 epochs): a warm start from
    the third stage's export on the gpu_train_variety data (more and more varied objects), Adam 4e-4, 8 epochs."""
    data = shards("gpu_train_variety", in_memory=True, validation_every=10)
    return dataclasses.replace(gpu_config(), name="gpu_finetune3", data=data, epochs=8, seg_only_epochs=0,
                               learning_rate=4e-4, init_from="out/train/gpu_finetune2/inference")


def paper_config() -> TrainConfig:
    """The authors' recipe on the gpu data preset: batch 16, 100 epochs, 10 warm-up, 5 segmentation-only."""
    return TrainConfig(name="paper", net="authors", data=shards("gpu"), batch_size=16, epochs=100,
                       seg_only_epochs=5, warmup_epochs=10.0, checkpoint_every=1000)


PRESETS = {"smoke": smoke_config, "cpu": cpu_config, "gpu": gpu_config, "gpu_finetune": gpu_finetune_config,
           "gpu_finetune2": gpu_finetune2_config, "gpu_finetune3": gpu_finetune3_config, "paper": paper_config}


def default_recipe() -> tuple[str, ...]:
    """The presets, in order, that made the shipped weights of this machine's kind: ('gpu', 'gpu_finetune',
    'gpu_finetune2', 'gpu_finetune3') when JAX sees an accelerator, else ('cpu',)."""
    import jax

    return ("cpu",) if jax.default_backend() == "cpu" else ("gpu", "gpu_finetune", "gpu_finetune2", "gpu_finetune3")


def get_config(name: str) -> TrainConfig:
    """The training preset `name` (`gamma_jax.configs.get("train", name)`)."""
    from gamma_jax.configs import get

    return get("train", name)
