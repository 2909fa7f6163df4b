"""Cloud (metres, camera frame) -> network outputs in metres -> ArticulationEstimate, with trained weights.

`load_predictor()` reads the shipped checkpoint (or any exported / training-run checkpoint); a `Predictor` runs many
clouds through the network in one jitted call: the authors' normalisation on the device, the forward pass, and the
length outputs (offset, projection) scaled back to metres. Clustering and voting then run per cloud on the host.
"""

from __future__ import annotations

import dataclasses
import functools
import os
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.data.normalize import denormalize_lengths, normalize_cloud
from gamma_jax.infer.cluster import InferConfig, estimate_articulation
from gamma_jax.infer.estimate import ArticulationEstimate
from gamma_jax.model.config import NetConfig
from gamma_jax.model.network import check_cloud, forward

REPO = Path(__file__).resolve().parents[2]
SHIPPED_CHECKPOINTS = (REPO / "assets" / "checkpoints" / "gamma_gpu", REPO / "assets" / "checkpoints" / "gamma_cpu")
RAW_LIMIT_M = 1e3  # clouds come in metres (normalised on the device); a kilometre-wide one is a units bug


@dataclasses.dataclass(frozen=True, eq=False)
class Predictor:
    """Trained network variables and their config; call it on clouds (B, N, 3) or (N, 3) in metres."""

    net_config: NetConfig
    variables: dict
    source: str

    def __call__(self, points) -> dict[str, np.ndarray]:
        """seg_logits, offset, projection, direction, point_features (numpy, metres), batched like `points`."""
        checked = check_cloud(points, self.net_config, max_abs=RAW_LIMIT_M)  # shape, dtype, NaN/inf, too few points
        single = checked.ndim == 2
        batch = checked[None] if single else checked
        outputs = jax.device_get(_network(self.net_config)(self.variables, jnp.asarray(batch)))
        return {key: value[0] for key, value in outputs.items()} if single else outputs


@functools.lru_cache(maxsize=4)
def _network(net_config: NetConfig):
    def run(variables, points):
        normalised, _, scale = normalize_cloud(points)
        out = forward(net_config, variables, normalised, train=False)
        return {"seg_logits": out.seg_logits, "offset": denormalize_lengths(out.offset, scale),
                "projection": denormalize_lengths(out.projection, scale), "direction": out.direction,
                "point_features": out.point_features}
    return jax.jit(run)


def load_predictor(checkpoint: str | os.PathLike | None = None, *, fps: str | None = None) -> Predictor:
    """A Predictor from `checkpoint` (default: the shipped weights, see `default_checkpoint`); `fps` picks the
    sampling mode ("exact", "fused" (same indices, one GPU kernel), "strided") without changing the weights."""
    from gamma_jax.training.checkpoint import load_checkpoint

    path = Path(checkpoint) if checkpoint is not None else default_checkpoint()
    if not path.exists():
        hint = " (the shipped weights: is assets/ checked out?)" if checkpoint is None else ""
        raise FileNotFoundError(f"{path}: no checkpoint{hint}")
    net_config, variables = load_checkpoint(path)
    if fps is not None:
        net_config = dataclasses.replace(net_config, fps=fps)
    return Predictor(net_config=net_config, variables=variables, source=str(path))


def default_checkpoint() -> Path:
    """The shipped weights: the gpu-preset network when it has been trained and committed, else the cpu one."""
    for path in SHIPPED_CHECKPOINTS:
        if path.exists():
            return path
    return SHIPPED_CHECKPOINTS[0]


def predict(points, predictor: Predictor, infer_config: InferConfig = InferConfig()) -> ArticulationEstimate:
    """One cloud (N, 3) in metres -> its ArticulationEstimate (parts, joint types, axes, origins, confidences)."""
    outputs = predictor(points)
    return estimate_articulation(np.asarray(points, np.float32), outputs["seg_logits"], outputs["offset"],
                                 outputs["projection"], outputs["direction"], config=infer_config,
                                 point_features=outputs["point_features"])


def predict_fn(predictor: Predictor):
    """`evaluate_modeling`'s predict_fn: a batch of clouds -> the network's outputs in metres."""
    return lambda points: predictor(points)
