"""A fast exact ray caster for scenes of convex geoms: every box and convex mesh as an intersection of half-spaces.

A ray enters a convex polytope {x : n_i . x <= d_i} at the largest entering-plane distance and leaves at the smallest
exiting one; it hits when enter <= exit. With one camera origin per image, the ray-plane denominators of all rays and
all planes are one matmul (rays x planes), so the whole image is a few fused array ops on an accelerator instead of
`mjx.ray`'s per-ray loop over geom types and triangles. The surfaces are the same as MuJoCo's (boxes exactly; mesh
geoms as MuJoCo's convex hulls), so depth and geom ids match `mjx.ray` / `mj_multiRay` (tests check it).

The per-scene tables are padded to fixed sizes (`PolytopeTable`), and geom poses come in as arrays, so one compiled
renderer serves every object of a dataset: no recompilation per object.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from scipy.spatial import ConvexHull

INACTIVE_OFFSET = 1e9  # a padded plane 0 . x <= 1e9 never constrains


class PolytopeError(ValueError):
    """A geom the polytope caster cannot represent (not a box or convex mesh), or a table that is too small."""


@struct.dataclass
class PolytopeTable:
    """Half-spaces of G geoms (padded), in each geom's local frame: n . x <= d with unit n."""

    normals: jax.Array  # (G, P, 3)
    offsets: jax.Array  # (G, P)
    geom: jax.Array  # (G,) model geom id, -1 for padding
    active: jax.Array  # (G,) bool


def _box_planes(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    normals = np.concatenate([np.eye(3), -np.eye(3)])
    return normals, np.concatenate([half, half])


def _mesh_planes(model: mujoco.MjModel, geom: int) -> tuple[np.ndarray, np.ndarray]:
    """Facet planes of the mesh's convex hull, coplanar facets merged (what MuJoCo collides and casts against)."""
    mesh = model.geom_dataid[geom]
    start, count = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
    verts = model.mesh_vert[start : start + count].astype(np.float64)
    equations = ConvexHull(verts).equations  # (F, 4): n . x + c <= 0 inside
    scale = np.abs(verts).max() + 1e-12
    key = np.round(np.concatenate([equations[:, :3], equations[:, 3:] / scale], axis=1), 6)
    _, unique = np.unique(key, axis=0, return_index=True)
    equations = equations[np.sort(unique)]
    return equations[:, :3], -equations[:, 3]


def polytope_table(model: mujoco.MjModel, geoms: np.ndarray, num_geoms: int | None = None,
                   num_planes: int | None = None) -> PolytopeTable:
    """Half-space tables of `geoms` (model ids; boxes and convex meshes), padded to `num_geoms` x `num_planes`."""
    planes = []
    for g in np.asarray(geoms, dtype=np.int64):
        kind = int(model.geom_type[g])
        if kind == int(mujoco.mjtGeom.mjGEOM_BOX):
            planes.append(_box_planes(model.geom_size[g].astype(np.float64)))
        elif kind == int(mujoco.mjtGeom.mjGEOM_MESH):
            planes.append(_mesh_planes(model, int(g)))
        else:
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, int(g))
            raise PolytopeError(f"geom {name!r} is a {mujoco.mjtGeom(kind).name}: only boxes and meshes are "
                                f"polytopes")
    width = max((len(n) for n, _ in planes), default=1)
    num_planes = width if num_planes is None else num_planes
    num_geoms = len(planes) if num_geoms is None else num_geoms
    if width > num_planes or len(planes) > num_geoms:
        raise PolytopeError(f"table of {num_geoms} geoms x {num_planes} planes is too small for "
                            f"{len(planes)} geoms with up to {width} planes")
    normals = np.zeros((num_geoms, num_planes, 3), np.float32)
    offsets = np.full((num_geoms, num_planes), INACTIVE_OFFSET, np.float32)
    geom_ids = np.full(num_geoms, -1, np.int32)
    for i, ((n, d), g) in enumerate(zip(planes, geoms)):
        normals[i, : len(n)] = n
        offsets[i, : len(n)] = d
        geom_ids[i] = g
    return PolytopeTable(normals=jnp.asarray(normals), offsets=jnp.asarray(offsets), geom=jnp.asarray(geom_ids),
                         active=jnp.asarray(geom_ids >= 0))


def raycast_polytopes(table: PolytopeTable, geom_pos: jax.Array, geom_rot: jax.Array, origin: jax.Array,
                      directions: jax.Array, *, chunk: int = 8192) -> tuple[jax.Array, jax.Array]:
    """Cast `directions` (R, 3) from `origin` (3,) against the table's geoms posed by `geom_pos` (G, 3) and
    `geom_rot` (G, 3, 3) (world-from-geom). Returns (R,) distance (-1 miss) and model geom id (-1 miss)."""
    exact = jax.lax.Precision.HIGHEST  # no TF32 on GPUs: depth and hit tests need full float32
    normals = jnp.einsum("gij,gpj->gpi", geom_rot, table.normals, precision=exact)  # world frame (G, P, 3)
    offsets = table.offsets + jnp.einsum("gpi,gi->gp", normals, geom_pos, precision=exact)
    numer = offsets - jnp.matmul(normals, origin, precision=exact)  # (G, P): >= 0 where the origin is inside
    flat_normals = normals.reshape(-1, 3).T  # (3, G*P)
    num_geoms, num_planes = table.offsets.shape

    def cast(dirs: jax.Array) -> tuple[jax.Array, jax.Array]:
        denom = jnp.matmul(dirs, flat_normals, precision=exact).reshape(dirs.shape[0], num_geoms, num_planes)
        t = numer / jnp.where(denom == 0, 1.0, denom)
        enter = jnp.max(jnp.where(denom < 0, t, -jnp.inf), axis=-1)
        leave = jnp.min(jnp.where(denom > 0, t, jnp.inf), axis=-1)
        parallel_outside = jnp.any((denom == 0) & (numer < 0), axis=-1)
        hit = table.active & (enter <= leave) & (enter > 0) & ~parallel_outside
        dist = jnp.where(hit, enter, jnp.inf)
        best = jnp.argmin(dist, axis=-1)
        best_dist = jnp.take_along_axis(dist, best[:, None], axis=-1)[:, 0]
        missed = jnp.isinf(best_dist)
        return jnp.where(missed, -1.0, best_dist), jnp.where(missed, -1, table.geom[best])

    rays = directions.shape[0]
    chunk = min(chunk, rays)
    pad = (-rays) % chunk
    padded = jnp.concatenate([directions, jnp.zeros((pad, 3), directions.dtype)]) if pad else directions
    dist, geom = jax.lax.map(cast, padded.reshape(-1, chunk, 3))
    return dist.reshape(-1)[:rays], geom.reshape(-1)[:rays]
