"""PointNet++ building blocks in Flax: shared MLPs, multi-scale-grouping set abstraction, feature propagation.

Layouts are channels-last: a cloud is `(B, N, 3)` with features `(B, N, C)`; grouped neighbourhoods are
`(B, S, K, C)`. A "shared MLP" is a stack of Dense layers applied to every point (the 1x1 convolutions of the
PyTorch code) each followed by BatchNorm and ReLU; Dense layers that feed a BatchNorm carry no bias (BatchNorm's
shift replaces it, as in Pointnet2_PyTorch with `bn=True`).
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax.numpy as jnp

from gamma_jax.model import sampling
from gamma_jax.model.config import NetConfig, SALevel


class SharedMLP(nn.Module):
    """Dense (no bias) -> BatchNorm -> ReLU per width, over the last axis of any (..., C) input."""

    features: Sequence[int]
    momentum: float = 0.9
    epsilon: float = 1e-5

    @nn.compact
    def __call__(self, x, *, train: bool):
        for i, width in enumerate(self.features):
            x = nn.Dense(width, use_bias=False, name=f"dense_{i}")(x)
            x = nn.BatchNorm(use_running_average=not train, momentum=self.momentum, epsilon=self.epsilon,
                             name=f"norm_{i}")(x)
            x = nn.relu(x)
        return x


class SetAbstractionMSG(nn.Module):
    """Sample centroids by FPS, group each scale's ball neighbourhood, shared MLP, max-pool; concat the scales.

    Grouped inputs are the neighbours' xyz relative to their centroid, concatenated with the neighbours' features
    (PointNet++ `use_xyz=True`). Returns (centroids (B, S, 3), features (B, S, sum of the scales' last widths)).
    `config` supplies the sampling options (fps mode, ball-query method and chunking) and BatchNorm settings.
    """

    level: SALevel
    config: NetConfig

    @nn.compact
    def __call__(self, xyz, features, *, train: bool):
        level, cfg = self.level, self.config
        centre_index = sampling.farthest_point_sample(
            xyz, level.num_centroids, mode=cfg.fps, unroll=cfg.fps_unroll,
            strided_min_points=cfg.fps_strided_min_points, strided_ratio=cfg.fps_strided_ratio)
        centres = sampling.gather_points(xyz, centre_index)
        groups = sampling.ball_query(xyz, centres, tuple(level.radii), tuple(level.num_samples),
                                     max_pairs=cfg.max_pairs, method=cfg.ball_query)
        pooled = []
        for scale, (group_index, widths) in enumerate(zip(groups, level.mlps)):
            grouped = sampling.gather_points(xyz, group_index) - centres[:, :, None, :]
            if features is not None:
                grouped = jnp.concatenate([grouped, sampling.gather_points(features, group_index)], axis=-1)
            mlp = SharedMLP(widths, cfg.batchnorm_momentum, cfg.batchnorm_epsilon, name=f"scale_{scale}")
            pooled.append(jnp.max(mlp(grouped, train=train), axis=2))
        return centres, jnp.concatenate(pooled, axis=-1)


class FeaturePropagation(nn.Module):
    """3-NN inverse-distance interpolation of coarse features onto finer points, concat skip features, shared MLP."""

    features: Sequence[int]
    config: NetConfig

    @nn.compact
    def __call__(self, xyz, coarse_xyz, skip_features, coarse_features, *, train: bool):
        cfg = self.config
        x = sampling.three_nn_interpolate(xyz, coarse_xyz, coarse_features, max_pairs=cfg.max_pairs)
        if skip_features is not None:
            x = jnp.concatenate([x, skip_features], axis=-1)
        return SharedMLP(self.features, cfg.batchnorm_momentum, cfg.batchnorm_epsilon, name="mlp")(x, train=train)


class PointNet2MSGBackbone(nn.Module):
    """Segmentation-style PointNet++ MSG: SA levels down, FP levels back up onto the input points.

    Input: normalised xyz (B, N, 3) only. Returns (per-point features (B, N, fp_mlps[-1][-1]),
    global feature (B, C_deepest) = max-pool of the deepest SA level).
    """

    config: NetConfig

    @nn.compact
    def __call__(self, points, *, train: bool):
        cfg = self.config
        xyz, features = [points], [None]
        for i, level in enumerate(cfg.sa_levels):
            centres, pooled = SetAbstractionMSG(level, cfg, name=f"sa_{i + 1}")(xyz[-1], features[-1], train=train)
            xyz.append(centres)
            features.append(pooled)
        global_feature = jnp.max(features[-1], axis=1)
        x = features[-1]
        depth = len(cfg.sa_levels)
        for j, widths in enumerate(cfg.fp_mlps):
            target = depth - 1 - j
            x = FeaturePropagation(widths, cfg, name=f"fp_{target + 1}")(
                xyz[target], xyz[target + 1], features[target], x, train=train)
        return x, global_feature
