"""Proposals and grasp scores for a batch of clouds in one compiled program each: the accelerator's way to prepare
many trials at once, row for row what each cloud gives alone.

`sample_batch` vmaps `proposals.sample` over clouds of one point bucket (`stack_clouds`). `propose_clouds` takes raw
clouds and their part masks: with `ProposalConfig.device_batch` it builds every surface cloud on the device, normals
included (`surface_clouds_device`), pads the batch to a given size with copies of its last cloud (so that batches of
different sizes share a few compiled shapes) and samples them in one program, so that nothing of the batch but its
checks runs on the host; without it, it proposes cloud by cloud (the CPU's faster way). `grasp_scores_batch` does
the same for the affordance scorer: the local-geometry feature of every trial's proposals in one vmapped call
(`grasp.local.local_feature_batch`), then one scorer call over all of them. The manipulation benchmark prepares its
trials with these (`eval.prepare`).
"""

from __future__ import annotations

import functools
import math

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.grasp.normals import CloudError, check_points, estimate_normals_device
from gamma_jax.grasp.proposals import ProposalConfig, ProposalError, SurfaceCloud, sample, surface_cloud
from gamma_jax.grasp.types import Proposals


def stack_clouds(clouds: list[SurfaceCloud]) -> SurfaceCloud:
    """One SurfaceCloud with a leading batch axis from clouds padded to the same size (one object's trial clouds
    all have the render's point count); a ProposalError names the first size that differs."""
    if not clouds:
        raise ProposalError("stack_clouds needs at least one SurfaceCloud")
    size = clouds[0].points.shape[0]
    for index, cloud in enumerate(clouds):
        if cloud.points.shape[0] != size:
            raise ProposalError(f"stack_clouds: cloud {index} is padded to {cloud.points.shape[0]} points, cloud 0 to "
                                f"{size}: batch clouds of one point bucket (ProposalConfig.point_bucket)")
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *clouds)


@functools.partial(jax.jit, static_argnames="config")
def sample_batch(keys, clouds: SurfaceCloud, config: ProposalConfig = ProposalConfig()) -> Proposals:
    """`sample` over a batch of clouds (`stack_clouds`) and keys (B,), vmapped in one compiled program: row b is
    `sample(keys[b], cloud b, config)`."""
    if clouds.points.ndim != 3 or jnp.shape(keys)[:1] != clouds.points.shape[:1]:
        raise ProposalError(f"sample_batch needs one key a cloud and clouds with a batch axis (stack_clouds): got keys "
                            f"{jnp.shape(keys)} for cloud points {clouds.points.shape}")
    return jax.vmap(lambda key, cloud: sample(key, cloud, config))(keys, clouds)


def _pad_rows(rows: list, size: int | None) -> list:
    """`rows` with copies of its last entry appended up to `size` (None or <= len: unchanged)."""
    return rows + [rows[-1]] * max(0, (size or 0) - len(rows))


def unstack(batch, count: int) -> list:
    """The first `count` rows of a batched pytree, one pytree each."""
    return [jax.tree.map(lambda leaf, b=b: leaf[b], batch) for b in range(count)]


@functools.partial(jax.jit, static_argnames=("k", "chunk"))
def _device_surfaces(points, valid, part, viewpoint, k: int, chunk: int) -> SurfaceCloud:
    normals, variation = jax.lax.map(lambda row: estimate_normals_device(row[0], row[1], viewpoint, k, chunk),
                                     (points, valid))
    batch = points.shape[0]
    return SurfaceCloud(points=points, normals=normals, variation=variation, valid=valid, part=part,
                        viewpoint=jnp.broadcast_to(viewpoint, (batch, 3)))


def surface_clouds_device(points: np.ndarray, masks: np.ndarray, config: ProposalConfig = ProposalConfig(),
                          viewpoint=(0.0, 0.0, 0.0)) -> SurfaceCloud:
    """`proposals.surface_cloud` for B clouds of one point count at once, normals on the device: `points`
    (B, N, 3), part `masks` (B, N) bool, one `viewpoint`; a stacked SurfaceCloud padded to the point bucket. The
    host checks the inputs (errors name the cloud)."""
    points, masks = np.asarray(points), np.asarray(masks)
    if points.ndim != 3 or points.shape[2] != 3 or masks.shape != points.shape[:2] or masks.dtype != bool:
        raise CloudError(f"surface_clouds_device needs points (B, N, 3) and bool masks (B, N), got {points.shape} "
                         f"and {masks.dtype} {masks.shape}")
    for b in range(len(points)):
        check_points(points[b], f"cloud {b}")
        if not masks[b].any():
            raise ProposalError(f"cloud {b}: the part selects no points (empty part mask): nothing to propose on")
    if points.shape[1] < config.normal_neighbours:
        raise CloudError(f"normals need at least k={config.normal_neighbours} points, got {points.shape[1]}")
    size = -(-points.shape[1] // config.point_bucket) * config.point_bucket
    pad = size - points.shape[1]
    valid = np.broadcast_to(np.arange(size) < points.shape[1], (len(points), size))
    return _device_surfaces(jnp.asarray(np.pad(points, ((0, 0), (0, pad), (0, 0))), jnp.float32), jnp.asarray(valid),
                            jnp.asarray(np.pad(masks, ((0, 0), (0, pad)))), jnp.asarray(viewpoint, jnp.float32),
                            config.normal_neighbours, math.gcd(512, size))


def propose_clouds(keys: list, points: np.ndarray, masks: np.ndarray, config: ProposalConfig = ProposalConfig(),
                   size: int | None = None) -> list[Proposals]:
    """Proposals on the part `masks[b]` of each cloud `points[b]` ((B, N, 3), camera frame): with
    `config.device_batch` one device program over the batch padded to `size` rows, normals included; otherwise
    `proposals.propose` cloud by cloud (normals from the host's cKDTree). Row for row the same sampler."""
    points, masks = np.asarray(points), np.asarray(masks)
    if len(keys) != len(points):
        raise ProposalError(f"propose_clouds: {len(keys)} keys for {len(points)} clouds")
    if masks.dtype != bool or masks.shape != points.shape[:2]:
        raise ProposalError(f"propose_clouds needs bool part masks (B, N) for clouds {points.shape}, got {masks.dtype} "
                            f"{masks.shape}")
    if len(points) == 0:
        return []
    if not config.device_batch:
        return [sample(keys[b], surface_cloud(points[b], config, part=masks[b]), config) for b in range(len(points))]
    rows = _pad_rows(list(range(len(points))), size)
    clouds = surface_clouds_device(points[rows], masks[rows], config)
    return unstack(sample_batch(jnp.stack([keys[r] for r in rows]), clouds, config), len(points))


def grasp_scores_batch(scorer, points: np.ndarray, outputs: list, parts: list, proposals: list[Proposals],
                       ups: np.ndarray, input_frame: str, hand: ProposalConfig | None = None,
                       size: int | None = None) -> list[np.ndarray]:
    """`affordance.grasp_scores` for B trials of one point count: `points` (B, N, 3), per trial the network's
    `outputs`, the estimated part and its K proposals, `ups` (B, 3). The local features come from one vmapped call
    and the scores from one scorer call, the batch padded to `size` trials. Returns B arrays (K,)."""
    from gamma_jax.grasp.affordance import scorer_inputs
    from gamma_jax.grasp.local import local_feature_batch
    from gamma_jax.grasp.scorer import score_jit, stack_inputs

    count = len(proposals)
    if not (len(points) == len(outputs) == len(parts) == len(ups) == count):
        raise ValueError(f"grasp_scores_batch: {len(points)} clouds, {len(outputs)} outputs, {len(parts)} parts, "
                         f"{len(ups)} up vectors for {count} proposal sets")
    if count == 0:
        return []
    if len({p.num for p in proposals}) != 1:
        raise ValueError(f"grasp_scores_batch: every trial needs the same number of proposals (one ProposalConfig), "
                         f"got {sorted({p.num for p in proposals})}")
    hand = hand or ProposalConfig()
    points = np.asarray(points, np.float32)
    masks = np.zeros(points.shape[:2], bool)
    for b, part in enumerate(parts):
        masks[b, np.asarray(part.point_indices)] = True
    stacked = jax.tree.map(lambda *leaves: jnp.stack(leaves), *_pad_rows(list(proposals), size))
    pad = lambda x: np.concatenate([x, np.repeat(x[-1:], max(0, (size or 0) - count), axis=0)])  # noqa: E731
    local = local_feature_batch(jnp.asarray(pad(points)), jnp.ones(pad(masks).shape, bool), jnp.asarray(pad(masks)),
                                jnp.zeros((len(stacked.position), 3)), stacked.position, stacked.rotation,
                                stacked.depth, stacked.alignment, hand)
    local = np.asarray(local)
    rows = [scorer_inputs(points[b], outputs[b], parts[b], proposals[b], ups[b], input_frame, hand, local=local[b])
            for b in range(count)]
    config, params = scorer
    scores = np.asarray(score_jit(config, params, stack_inputs(_pad_rows(rows, size))))
    num = proposals[0].num
    return [scores[b * num:(b + 1) * num] for b in range(count)]
