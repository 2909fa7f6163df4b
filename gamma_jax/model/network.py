"""GAMMA's articulation network: PointNet++ MSG backbone + per-point heads, and its checked Python edge.

Per point the network predicts segmentation logits (0 static, 1 revolute, 2 prismatic), the offset to its part's
centre, the projection vector to its foot on the joint axis, and the axis direction, all in the normalised cloud
frame (`gamma_jax.data.normalize`). The vector heads end in tanh, as the authors' code.

Variables are `{"params": ..., "batch_stats": ...}`. Pure use, e.g. inside a jitted train step:

    net = ArticulationNet(config)
    out, updates = net.apply(variables, points, train=True, rngs={"dropout": key}, mutable=["batch_stats"])
    out = net.apply(variables, points, train=False)               # inference: running statistics, no dropout

`forward` wraps the same two calls; `init_model` / `apply_model` add the input checks (`check_cloud`) that must run
outside jit, so bad clouds fail with a clear ValueError instead of deep inside XLA.
"""

from __future__ import annotations

import functools

import flax.linen as nn
import flax.struct
import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.model.config import NetConfig
from gamma_jax.model.pointnet2 import PointNet2MSGBackbone

MAX_ABS_COORDINATE = 2.0  # normalised clouds lie in [-0.5, 0.5]^3 (plus augmentation noise)


@flax.struct.dataclass
class NetOutput:
    """Per-point predictions ((B,) N, ...) and the features the affordance scorer reads.

    The network's own output is in the normalised cloud frame; `infer.predict.Predictor` returns the same type with
    the lengths in metres, camera frame, and inference (`infer.estimate`) reads it so. Outputs that did not come
    from a network (the evaluation's oracle) may leave the features None.
    """

    seg_logits: jax.Array  # (B, N, num_classes)
    offset: jax.Array  # (B, N, 3) point -> part centre
    projection: jax.Array  # (B, N, 3) point -> foot on the joint axis
    direction: jax.Array  # (B, N, 3) joint axis direction (not normalised)
    point_features: jax.Array | None = None  # (B, N, head_width) shared head output
    global_feature: jax.Array | None = None  # (B, C) max-pool of the deepest SA level


class ArticulationNet(nn.Module):
    """PointNet++ MSG + shared head (Dense, BatchNorm, ReLU, Dropout) + GAMMA's four per-point heads."""

    config: NetConfig

    @nn.compact
    def __call__(self, points, *, train: bool = False) -> NetOutput:
        cfg = self.config
        features, global_feature = PointNet2MSGBackbone(cfg, name="backbone")(points, train=train)
        width = cfg.head_width
        x = nn.Dense(width, use_bias=False, name="shared_dense")(features)
        x = nn.BatchNorm(use_running_average=not train, momentum=cfg.batchnorm_momentum,
                         epsilon=cfg.batchnorm_epsilon, name="shared_norm")(x)
        x = nn.Dropout(cfg.dropout, deterministic=not train)(nn.relu(x))

        seg_logits = nn.Dense(cfg.num_classes, use_bias=False, name="seg_head")(x)

        h = nn.relu(nn.Dense(width, use_bias=False, name="offset_dense_0")(x))
        h = nn.relu(nn.Dense(width, use_bias=False, name="offset_dense_1")(h))
        offset = jnp.tanh(nn.Dense(3, name="offset_head")(h))

        j = nn.relu(nn.Dense(width, use_bias=False, name="joint_dense_0")(x))
        j = nn.Dropout(cfg.joint_dropout, deterministic=not train)(j)
        j = nn.relu(nn.Dense(width, use_bias=False, name="joint_dense_1")(j))
        projection = jnp.tanh(nn.Dense(3, name="projection_head")(j))
        direction = jnp.tanh(nn.Dense(3, name="direction_head")(j))
        return NetOutput(seg_logits, offset, projection, direction, x, global_feature)


# ------------------------------------------------------------------------------------------------- input checks

def check_cloud(points, config: NetConfig, *, max_abs: float = MAX_ABS_COORDINATE) -> np.ndarray:
    """Validate a normalised cloud (N, 3) or batch (B, N, 3) at the Python edge; return it as float32 numpy.

    Raises ValueError naming the problem: wrong rank or last axis, an empty batch, fewer points than the first SA
    level's centroids, a non-floating dtype, NaN / inf, or coordinates far outside the normalised frame.
    Call it outside jit (it reads the values).
    """
    if isinstance(points, jax.core.Tracer):
        raise ValueError("check_cloud reads the cloud's values: call it outside jit, on concrete arrays")
    try:
        array = np.asarray(points)
    except Exception as err:  # ragged lists and the like
        raise ValueError(f"points must be an array of shape (N, 3) or (B, N, 3): {err}") from None
    if array.ndim not in (2, 3):
        raise ValueError(f"points must have shape (N, 3) or (B, N, 3), got rank {array.ndim} shape {array.shape}")
    if array.shape[-1] != 3:
        raise ValueError(f"points must have 3 coordinates (xyz) on the last axis, got shape {array.shape}")
    if array.ndim == 3 and array.shape[0] == 0:
        raise ValueError("empty batch: points has shape (0, N, 3)")
    if not (np.issubdtype(array.dtype, np.floating) or array.dtype == jnp.bfloat16):
        raise ValueError(f"points must be floating point (float32 preferred), got dtype {array.dtype}")
    num_points = array.shape[-2]
    if num_points < config.min_points:
        raise ValueError(f"the {config.name!r} network needs at least {config.min_points} points per cloud "
                         f"(its first SA level's centroids), got {num_points}")
    array = array.astype(np.float32)
    finite = np.isfinite(array).all(axis=-1)
    if not finite.all():
        where = np.argwhere(~finite)
        raise ValueError(f"points contain NaN or inf at {len(where)} points (first at index {tuple(where[0])})")
    largest = float(np.abs(array).max())
    if largest > max_abs:
        raise ValueError(f"coordinates up to {largest:.3g} in magnitude: the network expects clouds normalised "
                         f"to [-0.5, 0.5]^3 (gamma_jax.data.normalize.normalize_cloud); limit is {max_abs}")
    return array


# ------------------------------------------------------------------------------------------------- pure helpers

def forward(config: NetConfig, variables, points, *, train: bool = False, dropout_key=None):
    """Jit-able forward pass: NetOutput, and in training also the updated `batch_stats` collection."""
    net = ArticulationNet(config)
    if not train:
        return net.apply(variables, points, train=False)
    if dropout_key is None:
        raise ValueError("training mode needs a dropout_key")
    out, updates = net.apply(variables, points, train=True, rngs={"dropout": dropout_key}, mutable=["batch_stats"])
    return out, updates["batch_stats"]


def count_parameters(params) -> int:
    return int(sum(np.prod(leaf.shape) for leaf in jax.tree.leaves(params)))


@functools.lru_cache(maxsize=8)
def _jitted_init(config: NetConfig, num_points: int):
    def init(key):
        cloud_key, param_key = jax.random.split(key)
        cloud = jax.random.uniform(cloud_key, (1, num_points, 3), minval=-0.5, maxval=0.5)
        return ArticulationNet(config).init({"params": param_key}, cloud, train=False)
    return jax.jit(init)


@functools.lru_cache(maxsize=8)
def _jitted_forward(config: NetConfig, train: bool):
    return jax.jit(functools.partial(forward, config, train=train))


def init_model(config: NetConfig, key, num_points: int | None = None):
    """Fresh variables `{"params", "batch_stats"}` for clouds of `num_points` (default config.num_points)."""
    num_points = config.num_points if num_points is None else int(num_points)
    if num_points < config.min_points:
        raise ValueError(f"the {config.name!r} network needs at least {config.min_points} points, got {num_points}")
    return _jitted_init(config, num_points)(key)


def apply_model(config: NetConfig, variables, points, *, train: bool = False, dropout_key=None):
    """Checked, jitted forward pass on a cloud (N, 3) or batch (B, N, 3).

    Inference returns NetOutput; `train=True` returns (NetOutput, new batch_stats) and needs `dropout_key`.
    An unbatched cloud gives unbatched outputs.
    """
    array = check_cloud(points, config)
    unbatched = array.ndim == 2
    batch = jnp.asarray(array[None] if unbatched else array)
    if train:
        if dropout_key is None:
            raise ValueError("training mode needs a dropout_key")
        out, stats = _jitted_forward(config, True)(variables, batch, dropout_key=dropout_key)
    else:
        out, stats = _jitted_forward(config, False)(variables, batch), None
    if unbatched:
        out = jax.tree.map(lambda a: a[0], out)
    return (out, stats) if train else out
