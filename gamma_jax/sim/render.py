"""Labelled partial point clouds: joint state + camera -> ray-cast depth -> N labelled points in the camera frame.

`render_clouds(scene, key, states, config)` renders one view per state, batched. Three backends behind one function:
`"mjx"` (jit + vmap of chunked `mjx.ray`), `"native"` (MuJoCo's C `mj_multiRay`, the fast CPU path)
and `"polytope"` (an exact half-space caster for boxes and convex meshes on padded tables: one compiled program for
every object, the fast accelerator path). All share the camera sampling and the point selection and labelling code, so for the
same key they return the same content (checked by a test).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Literal

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from gamma_jax.sim import camera as cam
from gamma_jax.sim.labels import PointLabels, label_points
from gamma_jax.sim.polytope import polytope_caster, polytope_table, raycast_chunked, raycast_until_enough
from gamma_jax.sim.raycast import DEFAULT_CHUNK, raycast_mjx, raycast_native
from gamma_jax.sim.scene import OBJECT_GROUPS, Scene

Backend = Literal["mjx", "native", "polytope"]


NATIVE_GEOM_STEP = 64  # the native renderer's per-geom label tables round up to this many rows


@dataclasses.dataclass(frozen=True)
class Padding:
    """Granularity the polytope renderer (and the native renderer's qpos) pads scenes to, so objects of similar size
    share one compiled program. Coarser steps mean fewer distinct programs (each compile costs seconds) and more
    padded rows per ray (the cast costs milliseconds a batch): rendering many objects a few views each wants coarse
    steps."""

    boxes: int = 16
    hulls: int = 8
    planes: int = 8
    parts: int = 8
    qpos: int = 16


@dataclasses.dataclass(frozen=True)
class RenderConfig:
    intrinsics: cam.Intrinsics = cam.Intrinsics()
    ranges: cam.CameraRanges = cam.CameraRanges()
    num_points: int = 10000
    chunk: int = DEFAULT_CHUNK
    backend: Backend = "mjx"
    # polytope backend: cast rays in the selection's order and stop at N object hits. The points and labels are
    # identical to casting every ray; only `num_hits` then counts the hits among the rays actually cast.
    stop_at_enough_hits: bool = True
    padding: Padding = Padding()  # polytope backend: table sizes round up to these steps (content unaffected)


class RenderError(ValueError):
    """A view that cannot give a cloud (every ray missed the object); names the scene and the sample."""


@struct.dataclass
class Cloud:
    """One labelled view. Points and vectors in the camera frame (OpenCV: x right, y down, z forward)."""

    points: jax.Array  # (N, 3)
    labels: PointLabels
    camera_position: jax.Array  # (3,) world
    camera_rotation: jax.Array  # (3, 3) world-from-camera
    qpos: jax.Array  # (nq,) joint state rendered
    part_type: jax.Array  # (K,) 1 revolute, 2 prismatic
    part_axis: jax.Array  # (K, 3) oriented axis, camera frame
    part_origin: jax.Array  # (K, 3) point on the axis, camera frame
    part_axis_world: jax.Array  # (K, 3)
    part_origin_world: jax.Array  # (K, 3)
    part_range: jax.Array  # (K, 2) joint limits (nan where unlimited)
    part_state: jax.Array  # (K,) joint value of each part
    num_hits: jax.Array  # () rays that hit the object (before resampling)


@struct.dataclass
class PartTables:
    """Per-scene label tables as arrays (so one compiled renderer can serve many scenes of padded sizes)."""

    object_geom: jax.Array  # (ngeom,) bool: ray hits on these count as object points
    geom_part: jax.Array  # (ngeom,) movable part of each geom (0 static)
    part_type: jax.Array  # (K,) 1 revolute, 2 prismatic (0 for padding)
    part_range: jax.Array  # (K, 2) limits, nan where unlimited
    part_qposadr: jax.Array  # (K,) qpos address of each part's joint


def part_tables(scene: Scene) -> PartTables:
    """The scene's label tables on the device (`jax.device_put`: an eager `jnp.asarray` compiles per new shape)."""
    model = scene.model
    limited = np.asarray(model.jnt_limited[scene.part_joints], dtype=bool)
    part_range = np.where(limited[:, None], model.jnt_range[scene.part_joints], np.nan).reshape(-1, 2)
    return PartTables(
        object_geom=jax.device_put(np.asarray(scene.object_geom)),
        geom_part=jax.device_put(np.asarray(scene.geom_part)), part_type=jax.device_put(np.asarray(scene.part_type)),
        part_range=jnp.asarray(part_range, jnp.float32),
        part_qposadr=jnp.asarray(model.jnt_qposadr[scene.part_joints], jnp.int32),
    )


def _part_frames(scene: Scene, xaxis, xanchor):
    joints = jnp.asarray(scene.part_joints)
    return xaxis[joints], xanchor[joints]


def finish_cloud(config: RenderConfig, tables: PartTables, key, camera, directions, dist, geom, qpos, axis_w,
                 origin_w) -> Cloud:
    """Select N of the object hits (without replacement when there are enough), label and move to the camera."""
    valid = (dist >= 0) & (geom >= 0) & tables.object_geom[jnp.clip(geom, 0)]
    k_pick, k_fill = jax.random.split(key)
    score = jnp.where(valid, jax.random.uniform(k_pick, valid.shape), -1.0)
    top_score, top_index = jax.lax.top_k(score, config.num_points)
    fill = jax.random.choice(k_fill, valid.shape[0], (config.num_points,), p=valid / jnp.maximum(valid.sum(), 1))
    index = jnp.where(top_score >= 0, top_index, fill)
    points_w = camera.position + dist[index, None] * directions[index]
    labels_w = label_points(points_w, valid[index], geom[index], tables.geom_part, tables.part_type, axis_w,
                            origin_w)
    to_cam = lambda v: jnp.matmul(v, camera.rotation, precision=jax.lax.Precision.HIGHEST)
    labels = labels_w.replace(offset=to_cam(labels_w.offset), projection=to_cam(labels_w.projection),
                              direction=to_cam(labels_w.direction))
    return Cloud(
        points=to_cam(points_w - camera.position), labels=labels, camera_position=camera.position,
        camera_rotation=camera.rotation, qpos=qpos, part_type=tables.part_type,
        part_axis=to_cam(axis_w), part_origin=to_cam(origin_w - camera.position), part_axis_world=axis_w,
        part_origin_world=origin_w, part_range=tables.part_range, part_state=qpos[tables.part_qposadr],
        num_hits=valid.sum(),
    )


def make_mjx_renderer(scene: Scene, config: RenderConfig):
    """A jitted `(keys (B,), states (B, nq)) -> Cloud` batch renderer on MJX (compile once per scene/config)."""
    mjx_model = mjx.put_model(scene.model)
    tables = part_tables(scene)
    camera_rays = cam.pixel_rays(config.intrinsics)
    centre, radius = jnp.asarray(scene.centre, jnp.float32), jnp.float32(scene.radius)

    def one(key, qpos):
        k_cam, k_pick = jax.random.split(key)
        data = mjx.kinematics(mjx_model, mjx.make_data(mjx_model).replace(qpos=qpos))
        camera = cam.sample_camera(k_cam, centre, radius, config.ranges)
        directions = cam.world_rays(camera, camera_rays)
        dist, geom = raycast_mjx(mjx_model, data, camera.position, directions, geomgroup=OBJECT_GROUPS,
                                 chunk=config.chunk)
        axis_w, origin_w = _part_frames(scene, data.xaxis, data.xanchor)
        return finish_cloud(config, tables, k_pick, camera, directions, dist, geom, qpos, axis_w, origin_w)

    return jax.jit(jax.vmap(one))


@functools.partial(jax.jit, static_argnames=("ranges",))
def _native_camera(key, centre, radius, ranges: cam.CameraRanges):
    """(pick key, camera) of one native view, the key split as the other renderers split it."""
    return jax.random.split(key)[1], cam.sample_camera(jax.random.split(key)[0], centre, radius, ranges)


_native_world_rays = jax.jit(cam.world_rays)
_native_finish = jax.jit(finish_cloud, static_argnums=0)


def _padded_part_tables(scene: Scene, padding: Padding) -> tuple[PartTables, int]:
    """`part_tables` with the per-geom rows padded to NATIVE_GEOM_STEP (no object geom, no part), so scenes of similar
    size share the native renderer's compiled programs; and qpos padded to `padding.qpos`. The part count stays
    exact: padding it too changed the camera-frame part origins by an ulp (another matmul shape)."""
    base = part_tables(scene)
    g_pad = _round_up(len(scene.object_geom), NATIVE_GEOM_STEP)
    pad = lambda a, value: np.concatenate([np.asarray(a), np.full(g_pad - len(a), value, np.asarray(a).dtype)])
    tables = base.replace(object_geom=jax.device_put(pad(base.object_geom, False)),
                          geom_part=jax.device_put(pad(base.geom_part, 0)))
    return tables, _round_up(scene.model.nq, padding.qpos)


def make_native_renderer(scene: Scene, config: RenderConfig):
    """The same batch renderer on MuJoCo's native ray caster (CPU), one view at a time. Its jitted pieces live at
    module level and take the scene's label tables, padded, as arguments, so a new scene of seen sizes compiles
    nothing (closures over each scene's tables recompiled them for every object); host arrays go in as
    NumPy, never through an eager `jnp.asarray`, which compiles a program for every new shape."""
    camera_rays = cam.pixel_rays(config.intrinsics)
    centre, radius = np.asarray(scene.centre, np.float32), np.float32(scene.radius)
    tables, q_pad = _padded_part_tables(scene, config.padding)
    nq = scene.model.nq
    joints = np.asarray(scene.part_joints)
    data = mujoco.MjData(scene.model)

    def render(keys, states):
        clouds = []
        for key, qpos in zip(keys, np.asarray(states, dtype=np.float64)):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(scene.model, data)
            k_pick, camera = _native_camera(key, centre, radius, config.ranges)
            directions = _native_world_rays(camera, camera_rays)
            dist, geom = raycast_native(scene.model, data, np.asarray(camera.position), np.asarray(directions),
                                        geomgroup=OBJECT_GROUPS)
            # fresh arrays each view: a jitted call may still read its inputs (zero-copy on the CPU) after it returns
            qpos_padded = np.zeros(q_pad, np.float32)
            qpos_padded[:nq] = qpos
            clouds.append(_native_finish(config, tables, k_pick, camera, directions, np.asarray(dist, np.float32),
                                         np.asarray(geom, np.int32), qpos_padded,
                                         data.xaxis[joints].astype(np.float32),
                                         data.xanchor[joints].astype(np.float32)))
        stacked = jax.tree.map(lambda *xs: np.stack([np.asarray(x) for x in xs]), *clouds)
        return jax.device_put(stacked.replace(qpos=stacked.qpos[:, :nq]))

    return render


def _round_up(value: int, step: int) -> int:
    return max(step, -(-value // step) * step)


@functools.partial(jax.jit, static_argnums=0)
def _polytope_batch(config: RenderConfig, table, tables, centre, radius, keys, qpos, geom_pos, geom_rot, axis_w,
                    origin_w):
    camera_rays = cam.pixel_rays(config.intrinsics)

    def one(key, q, pos, rot, axis, origin):
        k_cam, k_pick = jax.random.split(key)
        camera = cam.sample_camera(k_cam, centre, radius, config.ranges)
        directions = cam.world_rays(camera, camera_rays)
        cast = polytope_caster(table, pos, rot, camera.position)
        if config.stop_at_enough_hits:
            score = jax.random.uniform(jax.random.split(k_pick)[0], (directions.shape[0],))  # finish_cloud's
            order = jnp.argsort(-score, stable=True)  # the order its top_k prefers rays in (ties: lower index)
            dist, row, _ = raycast_until_enough(cast, directions, order, lambda d, g: (d >= 0) & (g >= 0),
                                                config.num_points, chunk=config.chunk)
        else:
            dist, row = raycast_chunked(cast, directions, chunk=config.chunk)
        return finish_cloud(config, tables, k_pick, camera, directions, dist, row, q, axis, origin)

    return jax.vmap(one)(keys, qpos, geom_pos, geom_rot, axis_w, origin_w)


def _split_tables(model: mujoco.MjModel, geoms: np.ndarray, padding: Padding):
    """Boxes and hull meshes in two padded tables, always both so every object has the same program structure
    (rows: boxes, then hulls). Returns (tables, row -> model geom id, -1 for padding)."""
    is_box = model.geom_type[geoms] == int(mujoco.mjtGeom.mjGEOM_BOX)
    groups = [(geoms[is_box], padding.boxes, 6), (geoms[~is_box], padding.hulls, None)]
    tables, row_geom, start = [], [], 0
    for members, step, planes in groups:
        width = polytope_table(model, members).offsets.shape[1]  # both tables always: one program shape
        rows = _round_up(len(members), step)
        table = polytope_table(model, members, rows, planes or _round_up(width, padding.planes))
        index = np.arange(rows)
        tables.append(table.replace(geom=jnp.asarray(np.where(index < len(members), start + index, -1), jnp.int32)))
        row_geom.append(np.concatenate([members, np.full(rows - len(members), -1)]))
        start += rows
    return tuple(tables), np.concatenate(row_geom).astype(np.int64)


def make_polytope_renderer(scene: Scene, config: RenderConfig, padding: Padding | None = None):
    """The exact polytope ray caster (boxes + convex meshes) on padded tables: host MuJoCo kinematics gives geom
    poses, one jitted program per padded size renders and labels the batch. Same content as the other backends."""
    model = scene.model
    padding = config.padding if padding is None else padding
    table, row_geom = _split_tables(model, np.nonzero(scene.object_geom)[0], padding)
    real_rows = np.nonzero(row_geom >= 0)[0]
    geoms = row_geom[real_rows]
    num_rows = len(row_geom)
    k, k_pad = scene.num_parts, _round_up(scene.num_parts, padding.parts)
    nq, q_pad = model.nq, _round_up(model.nq, padding.qpos)
    base = part_tables(scene)
    pad = lambda a, n, value: np.concatenate([np.asarray(a), np.full((n - len(a),) + np.shape(a)[1:], value,
                                                                     np.asarray(a).dtype)])
    geom_part = np.zeros(num_rows, np.asarray(scene.geom_part).dtype)
    geom_part[real_rows] = scene.geom_part[geoms]
    tables = PartTables(
        object_geom=jnp.asarray(row_geom >= 0), geom_part=jnp.asarray(geom_part),
        part_type=jnp.asarray(pad(scene.part_type, k_pad, 0)),
        part_range=jnp.asarray(pad(base.part_range.reshape(-1, 2), k_pad, np.nan)),
        part_qposadr=jnp.asarray(pad(base.part_qposadr, k_pad, 0)),
    )
    centre, radius = jnp.asarray(scene.centre, jnp.float32), jnp.float32(scene.radius)
    data = mujoco.MjData(model)

    def render(keys, states):
        states = np.asarray(states, dtype=np.float64)
        batch = states.shape[0]
        pos = np.zeros((batch, num_rows, 3), np.float32)
        rot = np.tile(np.eye(3, dtype=np.float32), (batch, num_rows, 1, 1))
        axis, origin = np.zeros((batch, k_pad, 3), np.float32), np.zeros((batch, k_pad, 3), np.float32)
        qpos = np.zeros((batch, q_pad), np.float32)
        for b in range(batch):
            data.qpos[:] = states[b]
            mujoco.mj_kinematics(model, data)
            pos[b, real_rows] = data.geom_xpos[geoms]
            rot[b, real_rows] = data.geom_xmat[geoms].reshape(-1, 3, 3)
            axis[b, :k] = data.xaxis[scene.part_joints]
            origin[b, :k] = data.xanchor[scene.part_joints]
            qpos[b, :nq] = states[b]
        clouds = _polytope_batch(config, table, tables, centre, radius, keys, qpos, pos, rot, axis, origin)
        return clouds.replace(
            qpos=clouds.qpos[:, :nq], part_type=clouds.part_type[:, :k], part_axis=clouds.part_axis[:, :k],
            part_origin=clouds.part_origin[:, :k], part_axis_world=clouds.part_axis_world[:, :k],
            part_origin_world=clouds.part_origin_world[:, :k], part_range=clouds.part_range[:, :k],
            part_state=clouds.part_state[:, :k],
        )

    return render


def make_renderer(scene: Scene, config: RenderConfig):
    """The batch renderer of `config.backend`: `(keys (B,), states (B, nq)) -> Cloud`."""
    makers = {"mjx": make_mjx_renderer, "native": make_native_renderer, "polytope": make_polytope_renderer}
    if config.backend not in makers:
        raise ValueError(f"unknown render backend {config.backend!r}; expected one of {tuple(makers)}")
    return makers[config.backend](scene, config)


def render_clouds(scene: Scene, key: jax.Array, states, config: RenderConfig = RenderConfig()) -> Cloud:
    """Render one labelled view per joint state in `states` (B, nq); raises RenderError for empty views."""
    states = jnp.asarray(states, jnp.float32)
    keys = jax.random.split(key, states.shape[0])
    clouds = make_renderer(scene, config)(keys, states)
    empty = np.nonzero(np.asarray(clouds.num_hits) == 0)[0]
    if empty.size:
        raise RenderError(f"{scene.source}: sample {int(empty[0])} (of {states.shape[0]}): every ray missed the "
                          f"object (camera inside it, or the object is empty)")
    return clouds
