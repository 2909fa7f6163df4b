"""Network configuration: a frozen, JSON-serialisable description of the PointNet++ MSG articulation network.

`default_config()` is the authors' network (GAMMA's PointNet++ MSG segmentation backbone, N = 10000 points; preset
"authors"); `gpu_config()` is the same network as the shipped gamma_gpu weights use it (gravity-levelled input, fused
FPS); `cpu_config()` is a narrower PointNet++ MSG of the same shape that trains on a 2-core CPU on N = 2048-point
clouds. Checkpoints store `gamma_jax.configs.to_dict(config)` and refuse to load into another configuration, so
every field is a plain int / float / str / tuple.

Parameter counts (trainable `params` only, BatchNorm running statistics not counted):
  default_config(): 1,942,249 (BatchNorm statistics: 11,984)        cpu_config(): 492,617
"""

from __future__ import annotations

import dataclasses
from typing import Any

from gamma_jax.configs.serialize import to_dict
from gamma_jax.data.frames import check_input_frame

FPS_MODES = ("exact", "fused", "strided")
"""How centroids are chosen (see `sampling.farthest_point_sample`). Their timings (experiments/bench_model.py: FPS
10000 -> 1024 at B = 1 / 16, and the whole default network) are in experiments/results/bench_model_h100.md and
bench_model_h200.md (the `sampling` and `network` entries of the .json beside each):

- "exact": farthest point sampling as the PointNet++ CUDA op (start at index 0, ties to the lowest index), one
  `lax.fori_loop` step per centroid (unrolled `fps_unroll` times). Runs everywhere; the reference.
- "fused": the same indices (checked identical on the GPU) from one Pallas (Triton) kernel, one program per cloud:
  the serial loop stays on one SM instead of launching XLA kernels per step. Falls back to "exact" off GPU.
- "strided": approximate. Each SA level with more than `fps_strided_min_points` input points runs exact FPS on the
  strided subset `points[::stride]` (stride = input points // (fps_strided_ratio * centroids), at least 1); indices
  refer to the full cloud, smaller levels stay exact. Gains little over "exact": the XLA loop is bound by its
  per-step launches, not by the points it touches. Kept for platforms without the fused kernel.
"""

RUNTIME_FIELDS = ("fps", "fps_unroll", "fps_strided_min_points", "fps_strided_ratio", "ball_query", "max_pairs")
"""NetConfig fields that choose how sampling is computed, not the parameters: a checkpoint stays loadable across
them ("exact" and "fused" even give the same indices). See `architecture_dict`."""

BALL_QUERY_METHODS = ("auto", "top_k", "cumsum")


@dataclasses.dataclass(frozen=True)
class SALevel:
    """One multi-scale-grouping set-abstraction level: centroids, and per scale a radius, sample count and MLP."""

    num_centroids: int
    radii: tuple[float, ...]
    num_samples: tuple[int, ...]
    mlps: tuple[tuple[int, ...], ...]

    @property
    def out_features(self) -> int:
        return sum(mlp[-1] for mlp in self.mlps)


@dataclasses.dataclass(frozen=True)
class NetConfig:
    """PointNet++ MSG segmentation backbone + GAMMA's per-point heads.

    `sa_levels` run from the input cloud down; `fp_mlps[i]` is the feature-propagation MLP that upsamples onto the
    i-th coarsest level, so `fp_mlps[-1]` ends on the input points. The shared head is Dense(head_width) + BatchNorm
    + ReLU + Dropout(dropout) over points; the task heads follow the authors' code (segmentation: one bias-free
    layer; offset: two ReLU layers then tanh; projection and direction: two ReLU layers with `joint_dropout`
    between them, then tanh).
    """

    name: str
    num_points: int
    sa_levels: tuple[SALevel, ...]
    fp_mlps: tuple[tuple[int, ...], ...]
    head_width: int = 128
    dropout: float = 0.5
    joint_dropout: float = 0.2
    num_classes: int = 3
    batchnorm_momentum: float = 0.9  # flax convention (torch momentum 0.1)
    batchnorm_epsilon: float = 1e-5
    fps: str = "exact"
    fps_unroll: int = 8  # lax.fori_loop unroll of the exact FPS loop
    fps_strided_min_points: int = 4096
    fps_strided_ratio: int = 2
    ball_query: str = "auto"  # "cumsum" on GPU, "top_k" elsewhere; same indices, see sampling.ball_query
    max_pairs: int = 1 << 26  # most (cloud, query, point) triples one ball-query / 3-NN step holds in memory
    input_frame: str = "camera"  # "camera" (authors) | "level": gravity-levelled camera frame (gamma_jax.data.frames)

    def __post_init__(self):
        if self.fps not in FPS_MODES:
            raise ValueError(f"fps must be one of {FPS_MODES}, got {self.fps!r}")
        if self.ball_query not in BALL_QUERY_METHODS:
            raise ValueError(f"ball_query must be one of {BALL_QUERY_METHODS}, got {self.ball_query!r}")
        check_input_frame(self.input_frame)
        if len(self.fp_mlps) != len(self.sa_levels):
            raise ValueError(f"need one FP MLP per SA level: {len(self.fp_mlps)} vs {len(self.sa_levels)}")
        previous = self.num_points
        for level in self.sa_levels:
            if not len(level.radii) == len(level.num_samples) == len(level.mlps):
                raise ValueError(f"SA level {level}: radii, num_samples and mlps must have the same length")
            if level.num_centroids > previous:
                raise ValueError(f"SA level with {level.num_centroids} centroids follows a level of {previous}")
            previous = level.num_centroids

    @property
    def min_points(self) -> int:
        """A cloud needs at least as many points as the first SA level has centroids."""
        return self.sa_levels[0].num_centroids


def default_config() -> NetConfig:
    """The authors' PointNet++ MSG (xyz input in the camera frame, N = 10000): 1.94 M parameters with the heads."""
    return NetConfig(
        name="authors",
        num_points=10000,
        sa_levels=(
            SALevel(1024, (0.05, 0.1), (16, 32), ((16, 16, 32), (32, 32, 64))),
            SALevel(256, (0.1, 0.2), (16, 32), ((64, 64, 128), (64, 96, 128))),
            SALevel(64, (0.2, 0.4), (16, 32), ((128, 196, 256), (128, 196, 256))),
            SALevel(16, (0.4, 0.8), (16, 32), ((256, 256, 512), (256, 384, 512))),
        ),
        fp_mlps=((256, 256), (256, 256), (256, 128), (128, 128, 128)),
    )


def cpu_config() -> NetConfig:
    """A narrower PointNet++ MSG for N = 2048 on a 2-core CPU: 4x fewer centroids, radii x1.5, half-width MLPs."""
    return NetConfig(
        name="cpu",
        num_points=2048,
        sa_levels=(
            SALevel(256, (0.075, 0.15), (16, 32), ((16, 16, 32), (16, 16, 32))),
            SALevel(64, (0.15, 0.3), (16, 32), ((32, 32, 64), (32, 48, 64))),
            SALevel(16, (0.3, 0.6), (16, 32), ((64, 96, 128), (64, 96, 128))),
            SALevel(4, (0.6, 1.2), (16, 16), ((128, 128, 256), (128, 192, 256))),
        ),
        fp_mlps=((128, 128), (128, 128), (128, 64), (64, 64, 64)),
        head_width=64,
    )


def gpu_config() -> NetConfig:
    """The authors' network as the shipped gamma_gpu weights use it: gravity-levelled input clouds
    (`gamma_jax.data.frames`) and the fused GPU farthest-point-sampling kernel (the same indices as "exact")."""
    return dataclasses.replace(default_config(), name="gpu", fps="fused", input_frame="level")


PRESETS = {"cpu": cpu_config, "gpu": gpu_config, "authors": default_config}


def get_config(name: str) -> NetConfig:
    """The network preset `name` (`gamma_jax.configs.get("net", name)`)."""
    from gamma_jax.configs import get

    return get("net", name)


def architecture_dict(config: NetConfig) -> dict[str, Any]:
    """`to_dict(config)` without the RUNTIME_FIELDS: what two configs must share for one's weights to fit the other."""
    return {k: v for k, v in to_dict(config).items() if k not in RUNTIME_FIELDS}
