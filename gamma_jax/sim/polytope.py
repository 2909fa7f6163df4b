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


def polytope_caster(tables: PolytopeTable | tuple[PolytopeTable, ...], geom_pos: jax.Array, geom_rot: jax.Array,
                    origin: jax.Array):
    """`cast(directions (R, 3)) -> (distance (R,) with -1 for a miss, table geom id (R,) or -1)` for rays from
    `origin` against the geoms of `tables` posed by `geom_pos` (G, 3) and `geom_rot` (G, 3, 3) (world-from-geom; G
    the tables' geoms end to end). Several tables let boxes (6 planes) and hulls (tens of planes) each be padded only
    to their own plane count, so the rays x planes work is not dominated by padding."""
    tables = tables if isinstance(tables, tuple) else (tables,)
    exact = jax.lax.Precision.HIGHEST  # no TF32 on GPUs: depth and hit tests need full float32
    posed, start = [], 0
    for table in tables:
        num_geoms, num_planes = table.offsets.shape
        pos, rot = geom_pos[start : start + num_geoms], geom_rot[start : start + num_geoms]
        start += num_geoms
        normals = jnp.einsum("gij,gpj->gpi", rot, table.normals, precision=exact)  # world frame (G, P, 3)
        offsets = table.offsets + jnp.einsum("gpi,gi->gp", normals, pos, precision=exact)
        numer = offsets - jnp.matmul(normals, origin, precision=exact)  # (G, P): >= 0 where the origin is inside
        posed.append((table, normals.reshape(-1, 3).T, numer))

    def cast_one(dirs, table, flat_normals, numer):
        num_geoms, num_planes = table.offsets.shape
        denom = jnp.matmul(dirs, flat_normals, precision=exact).reshape(dirs.shape[0], num_geoms, num_planes)
        t = numer / jnp.where(denom == 0, 1.0, denom)
        enter = jnp.max(jnp.where(denom < 0, t, -jnp.inf), axis=-1)
        leave = jnp.min(jnp.where(denom > 0, t, jnp.inf), axis=-1)
        parallel_outside = jnp.any((denom == 0) & (numer < 0), axis=-1)
        hit = table.active & (enter <= leave) & (enter > 0) & ~parallel_outside
        dist = jnp.where(hit, enter, jnp.inf)
        best = jnp.argmin(dist, axis=-1)
        return jnp.take_along_axis(dist, best[:, None], axis=-1)[:, 0], table.geom[best]

    def cast(dirs: jax.Array) -> tuple[jax.Array, jax.Array]:
        dists, geoms = zip(*(cast_one(dirs, *entry) for entry in posed))
        dist, geom = jnp.stack(dists), jnp.stack(geoms)
        nearest = jnp.argmin(dist, axis=0)
        best_dist = jnp.take_along_axis(dist, nearest[None], axis=0)[0]
        best_geom = jnp.take_along_axis(geom, nearest[None], axis=0)[0]
        missed = jnp.isinf(best_dist)
        return jnp.where(missed, -1.0, best_dist), jnp.where(missed, -1, best_geom)

    return cast


def raycast_chunked(cast, directions: jax.Array, *, chunk: int = 8192) -> tuple[jax.Array, jax.Array]:
    """Every ray of `directions` (R, 3) through `cast`, `chunk` rays at a time (memory stays bounded)."""
    rays = directions.shape[0]
    chunk = min(chunk, rays)
    pad = (-rays) % chunk
    padded = jnp.concatenate([directions, jnp.zeros((pad, 3), directions.dtype)]) if pad else directions
    dist, geom = jax.lax.map(cast, padded.reshape(-1, chunk, 3))
    return dist.reshape(-1)[:rays], geom.reshape(-1)[:rays]


def raycast_until_enough(cast, directions: jax.Array, order: jax.Array, is_hit, enough: int, *,
                         chunk: int = 8192) -> tuple[jax.Array, jax.Array, jax.Array]:
    """Cast rays in the given `order`, `chunk` at a time, and stop once `enough` of them hit (`is_hit(dist, geom)`).

    Returns full-length (R,) distance and geom arrays with the rays never cast marked as misses (-1), and the number
    of rays cast. When the first rays of `order` are the ones a later selection prefers, the selection sees exactly
    what it would have seen after casting every ray, at a fraction of the cost (an object covers a part of the image;
    N points need only about N / coverage rays).
    """
    rays = directions.shape[0]
    chunk = min(chunk, rays)
    num_chunks = -(-rays // chunk)
    padded_order = jnp.concatenate([order, jnp.full((num_chunks * chunk - rays,), rays, order.dtype)])
    padded_dirs = jnp.concatenate([directions, jnp.zeros((1, 3), directions.dtype)])  # row `rays`: a null ray

    def more(carry):
        i, _, _, hits = carry
        return (hits < enough) & (i < num_chunks)

    def step(carry):
        i, dist, geom, hits = carry
        index = jax.lax.dynamic_slice(padded_order, (i * chunk,), (chunk,))
        d, g = cast(padded_dirs[index])
        hits = hits + jnp.sum(is_hit(d, g) & (index < rays))
        return i + 1, dist.at[index].set(d, mode="drop"), geom.at[index].set(g, mode="drop"), hits

    start = (jnp.int32(0), jnp.full((rays,), -1.0, directions.dtype), jnp.full((rays,), -1, jnp.int32),
             jnp.int32(0))
    chunks, dist, geom, _ = jax.lax.while_loop(more, step, start)
    return dist, geom, jnp.minimum(chunks * chunk, rays)
