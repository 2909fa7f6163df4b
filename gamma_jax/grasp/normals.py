"""Surface normals of a partial point cloud: PCA over each point's k nearest neighbours, oriented to the viewpoint.

The normal is the eigenvector of the smallest eigenvalue of the neighbourhood's covariance; its sign is chosen so
that it points toward the viewpoint (the camera: a single view only sees surfaces that face it, so this is the
outward normal of every visible point). Neighbours come from scipy's `cKDTree` on the host: on the 2-core CPU, 10000
points, k = 16, the tree takes 45 ms (build + query) against 1240 ms for a brute-force JAX kNN (`x @ x.T` +
`lax.top_k`) and 92 s for `lax.approx_min_k` (measured 2026-12, median of 5). The PCA itself is a batched numpy
`eigh` over (N, 3, 3). kNN is scale-free, so metres and PartNet-Mobility units behave alike.
`estimate_normals_device` is the same estimate as one jitted program for the accelerator: exact squared distances
(differences, not the matmul expansion, which TF32 matmuls would spoil) in row chunks, `lax.top_k`, a batched
float32 `eigh`; it serves batches of clouds (`grasp.batch.propose_clouds` with `ProposalConfig.device_batch`).
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
from scipy.spatial import cKDTree


class CloudError(ValueError):
    """A point cloud that cannot be used: wrong shape, non-finite values, or too few points."""


def check_points(points, name: str = "points") -> np.ndarray:
    """`points` as a float (N, 3) array, or a CloudError naming the problem (shape, NaN/inf and where)."""
    array = np.asarray(points)
    if array.ndim != 2 or array.shape[1] != 3:
        raise CloudError(f"{name} must have shape (N, 3), got {array.shape}")
    if not np.issubdtype(array.dtype, np.floating):
        array = array.astype(np.float64)
    bad = ~np.all(np.isfinite(array), axis=1)
    if bad.any():
        first = int(np.flatnonzero(bad)[0])
        raise CloudError(f"{name} has {int(bad.sum())} of {len(array)} points with NaN or inf (first at index "
                         f"{first}: {array[first].tolist()}); drop or fill them before proposing grasps")
    return array


def estimate_normals(points, k: int = 16, viewpoint=(0.0, 0.0, 0.0)) -> tuple[np.ndarray, np.ndarray]:
    """Unit normals (N, 3) oriented toward `viewpoint`, and the surface variation (N,) in [0, 1/3].

    The variation `l0 / (l0 + l1 + l2)` of the covariance's eigenvalues is 0 on a plane and grows at edges and
    corners, where a normal means little. `points` (N, 3) in any units; N must be at least `k`.
    """
    points = check_points(points)
    if k < 3:
        raise CloudError(f"normals need k >= 3 neighbours, got k={k}")
    if len(points) < k:
        raise CloudError(f"normals need at least k={k} points, got {len(points)}")
    viewpoint = np.asarray(viewpoint, np.float64)
    if viewpoint.shape != (3,) or not np.all(np.isfinite(viewpoint)):
        raise CloudError(f"viewpoint must be a finite (3,) point, got {viewpoint.tolist()}")
    xyz = points.astype(np.float64)
    _, neighbours = cKDTree(xyz).query(xyz, k=k, workers=-1)
    local = xyz[neighbours]
    local -= local.mean(axis=1, keepdims=True)
    covariance = np.einsum("nki,nkj->nij", local, local) / k
    eigenvalues, eigenvectors = np.linalg.eigh(covariance)
    normals = eigenvectors[:, :, 0]
    flip = np.sum(normals * (viewpoint - xyz), axis=1) < 0
    normals[flip] *= -1.0
    total = np.maximum(eigenvalues.sum(axis=1), np.finfo(np.float64).tiny)
    variation = np.clip(eigenvalues[:, 0], 0.0, None) / total
    return normals.astype(points.dtype), variation.astype(points.dtype)


@functools.partial(jax.jit, static_argnames=("k", "chunk"))
def estimate_normals_device(points, valid, viewpoint, k: int = 16, chunk: int = 512):
    """`estimate_normals` of a padded cloud on the device: `points` (N, 3) with N a multiple of `chunk`, `valid`
    (N,) marking real points (padding is never a neighbour, and gets zero normals and variation), `viewpoint` (3,).
    Needs at least `k` valid points (the caller checks: inside jit there is no error to raise)."""
    far = jnp.where(valid, 0.0, jnp.inf)

    def neighbours(rows):  # (chunk, 3) -> (chunk, k) indices of the nearest valid points
        d2 = jnp.sum(jnp.square(rows[:, None, :] - points[None, :, :]), axis=-1) + far[None, :]
        return jax.lax.top_k(-d2, k)[1]

    index = jax.lax.map(neighbours, points.reshape(-1, chunk, 3)).reshape(-1, k)
    local = points[index]
    local = local - local.mean(axis=1, keepdims=True)
    covariance = jnp.einsum("nki,nkj->nij", local, local) / k
    eigenvalues, eigenvectors = jnp.linalg.eigh(covariance)
    normals = eigenvectors[:, :, 0]
    normals = jnp.where((jnp.sum(normals * (viewpoint - points), axis=1) < 0)[:, None], -normals, normals)
    total = jnp.maximum(eigenvalues.sum(axis=1), jnp.finfo(points.dtype).tiny)
    variation = jnp.clip(eigenvalues[:, 0], 0.0, None) / total
    return jnp.where(valid[:, None], normals, 0.0), jnp.where(valid, variation, 0.0)
