"""Labelled partial point clouds: joint state + camera -> ray-cast depth -> N labelled points in the camera frame.

`render_clouds(scene, key, states, config)` renders one view per state, batched. Two backends behind one function:
`"mjx"` (jit + vmap of chunked `mjx.ray`, the accelerator path) and `"native"` (MuJoCo's C `mj_multiRay`, ~10x
faster than MJX on a CPU). Both share the camera sampling and the point selection and labelling code, so for the
same key they return the same content (checked by a test).
"""

from __future__ import annotations

import dataclasses
from typing import Literal

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
from flax import struct
from mujoco import mjx

from gamma_jax.sim import camera as cam
from gamma_jax.sim.labels import PointLabels, label_points
from gamma_jax.sim.raycast import DEFAULT_CHUNK, raycast_mjx, raycast_native
from gamma_jax.sim.scene import OBJECT_GROUPS, Scene

Backend = Literal["mjx", "native"]


@dataclasses.dataclass(frozen=True)
class RenderConfig:
    intrinsics: cam.Intrinsics = cam.Intrinsics()
    ranges: cam.CameraRanges = cam.CameraRanges()
    num_points: int = 10000
    chunk: int = DEFAULT_CHUNK
    backend: Backend = "mjx"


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


def _part_frames(scene: Scene, xaxis, xanchor):
    joints = jnp.asarray(scene.part_joints)
    return xaxis[joints], xanchor[joints]


def _finish(scene: Scene, config: RenderConfig, key, camera, directions, dist, geom, qpos, axis_w, origin_w):
    """Select N of the object hits (without replacement when there are enough), label and move to the camera."""
    object_geom = jnp.asarray(scene.object_geom)
    valid = (dist >= 0) & (geom >= 0) & object_geom[jnp.clip(geom, 0)]
    k_pick, k_fill = jax.random.split(key)
    score = jnp.where(valid, jax.random.uniform(k_pick, valid.shape), -1.0)
    top_score, top_index = jax.lax.top_k(score, config.num_points)
    fill = jax.random.choice(k_fill, valid.shape[0], (config.num_points,), p=valid / jnp.maximum(valid.sum(), 1))
    index = jnp.where(top_score >= 0, top_index, fill)
    points_w = camera.position + dist[index, None] * directions[index]
    geom_n = geom[index]
    labels_w = label_points(points_w, valid[index], geom_n, jnp.asarray(scene.geom_part),
                            jnp.asarray(scene.part_type), axis_w, origin_w)
    rot_t = camera.rotation.T
    to_cam = lambda v: v @ rot_t.T
    labels = labels_w.replace(offset=to_cam(labels_w.offset), projection=to_cam(labels_w.projection),
                              direction=to_cam(labels_w.direction))
    model = scene.model
    limited = np.asarray(model.jnt_limited[scene.part_joints], dtype=bool)
    part_range = np.where(limited[:, None], model.jnt_range[scene.part_joints], np.nan).reshape(-1, 2)
    return Cloud(
        points=to_cam(points_w - camera.position), labels=labels, camera_position=camera.position,
        camera_rotation=camera.rotation, qpos=qpos, part_type=jnp.asarray(scene.part_type),
        part_axis=to_cam(axis_w), part_origin=to_cam(origin_w - camera.position), part_axis_world=axis_w,
        part_origin_world=origin_w, part_range=jnp.asarray(part_range, dtype=jnp.float32),
        part_state=qpos[jnp.asarray(model.jnt_qposadr[scene.part_joints])], num_hits=valid.sum(),
    )


def make_mjx_renderer(scene: Scene, config: RenderConfig):
    """A jitted `(keys (B,), states (B, nq)) -> Cloud` batch renderer on MJX (compile once per scene/config)."""
    mjx_model = mjx.put_model(scene.model)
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
        return _finish(scene, config, k_pick, camera, directions, dist, geom, qpos, axis_w, origin_w)

    return jax.jit(jax.vmap(one))


def make_native_renderer(scene: Scene, config: RenderConfig):
    """The same batch renderer on MuJoCo's native ray caster (CPU), one view at a time."""
    camera_rays = cam.pixel_rays(config.intrinsics)
    centre, radius = jnp.asarray(scene.centre, jnp.float32), jnp.float32(scene.radius)
    split_and_camera = jax.jit(lambda key: (jax.random.split(key)[1],
                                            cam.sample_camera(jax.random.split(key)[0], centre, radius,
                                                              config.ranges)))
    finish = jax.jit(lambda *args: _finish(scene, config, *args))
    world_rays = jax.jit(cam.world_rays)
    data = mujoco.MjData(scene.model)

    def render(keys, states):
        clouds = []
        for key, qpos in zip(keys, np.asarray(states, dtype=np.float64)):
            data.qpos[:] = qpos
            mujoco.mj_kinematics(scene.model, data)
            k_pick, camera = split_and_camera(key)
            directions = world_rays(camera, camera_rays)
            dist, geom = raycast_native(scene.model, data, np.asarray(camera.position), np.asarray(directions),
                                        geomgroup=OBJECT_GROUPS)
            axis_w, origin_w = _part_frames(scene, jnp.asarray(data.xaxis, jnp.float32),
                                            jnp.asarray(data.xanchor, jnp.float32))
            clouds.append(finish(k_pick, camera, directions, jnp.asarray(dist, jnp.float32),
                                 jnp.asarray(geom), jnp.asarray(qpos, jnp.float32), axis_w, origin_w))
        return jax.tree.map(lambda *xs: jnp.stack(xs), *clouds)

    return render


def render_clouds(scene: Scene, key: jax.Array, states, config: RenderConfig = RenderConfig()) -> Cloud:
    """Render one labelled view per joint state in `states` (B, nq); raises RenderError for empty views."""
    states = jnp.asarray(states, jnp.float32)
    keys = jax.random.split(key, states.shape[0])
    renderer = make_mjx_renderer(scene, config) if config.backend == "mjx" else make_native_renderer(scene, config)
    clouds = renderer(keys, states)
    empty = np.nonzero(np.asarray(clouds.num_hits) == 0)[0]
    if empty.size:
        raise RenderError(f"{scene.source}: sample {int(empty[0])} (of {states.shape[0]}): every ray missed the "
                          f"object (camera inside it, or the object is empty)")
    return clouds
