"""Depth by ray casting, with two interchangeable backends that return the same content.

- `raycast_mjx`: `mjx.ray` vmapped over rays in bounded chunks (`jax.lax.map(..., batch_size=chunk)`), so memory
  stays ~ chunk x triangles whatever the image size (DESIGN.md: an unchunked vmap asked for 42 GB). jit/vmap-able:
  this is the accelerator path.
- `raycast_native`: MuJoCo's C `mj_multiRay` (one origin, many directions), much faster than MJX on a CPU
  (DESIGN.md, measured facts).

Both return `(dist, geom)`: distance along each unit ray (-1 for a miss) and the geom id hit (-1 for a miss). MJX's
ray skips cylinder and hfield geoms; scenes built by gamma_jax contain none (cylinders become prisms).
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from mujoco import mjx

DEFAULT_CHUNK = 4096


def raycast_mjx(
    model: mjx.Model,
    data: mjx.Data,
    origin: jax.Array,
    directions: jax.Array,
    *,
    geomgroup: Sequence[int] = (),
    chunk: int = DEFAULT_CHUNK,
) -> tuple[jax.Array, jax.Array]:
    """Cast `directions` (R, 3) from `origin` (3,) through an MJX scene; (R,) distances and geom ids."""
    geomgroup = tuple(int(g) for g in geomgroup)

    def one_ray(direction: jax.Array) -> tuple[jax.Array, jax.Array]:
        dist, geom = mjx.ray(model, data, origin, direction, geomgroup=geomgroup)
        return jnp.reshape(dist, ()), jnp.reshape(geom, ()).astype(jnp.int32)

    return jax.lax.map(one_ray, directions, batch_size=min(chunk, directions.shape[0]))


def raycast_native(
    model: mujoco.MjModel,
    data: mujoco.MjData,
    origin: np.ndarray,
    directions: np.ndarray,
    *,
    geomgroup: Sequence[int] = (),
    cutoff: float = 1e6,
) -> tuple[np.ndarray, np.ndarray]:
    """The same cast through MuJoCo's native `mj_multiRay` (CPU); `data` must have been forwarded."""
    directions = np.ascontiguousarray(directions, dtype=np.float64).reshape(-1, 3)
    n = directions.shape[0]
    geom = np.empty(n, dtype=np.int32)
    dist = np.empty(n, dtype=np.float64)
    group = None
    if geomgroup:
        group = np.zeros(mujoco.mjNGROUP, dtype=np.uint8)
        group[: len(geomgroup)] = np.asarray(geomgroup, dtype=bool)
    mujoco.mj_multiRay(
        model, data, np.asarray(origin, np.float64), directions.reshape(-1), group, 1, -1, geom, dist, None, n,
        cutoff,
    )
    dist = np.where(geom < 0, -1.0, dist)
    return dist, geom
