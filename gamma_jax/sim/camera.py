"""Pinhole cameras placed as in the GAMMA paper: on the object's front (-X) hemisphere, looking at its centre.

Camera frame follows OpenCV: x right, y down, z forward. A camera is a `CameraPose` pytree (position and
world-from-camera rotation) plus static `Intrinsics`; sampling takes an explicit PRNG key and vmaps over keys.
"""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
from flax import struct


@dataclasses.dataclass(frozen=True)
class Intrinsics:
    """Image size and vertical field of view (square pixels)."""

    width: int = 448
    height: int = 448
    fovy_deg: float = 40.0

    @property
    def focal(self) -> float:
        return 0.5 * self.height / math.tan(math.radians(self.fovy_deg) / 2)


@dataclasses.dataclass(frozen=True)
class CameraRanges:
    """The paper's view distribution: yaw about the front normal, elevation, distance in object radii."""

    yaw_deg: tuple[float, float] = (-90.0, 90.0)
    pitch_deg: tuple[float, float] = (30.0, 60.0)
    distance_radii: tuple[float, float] = (2.4, 3.2)


@struct.dataclass
class CameraPose:
    position: jax.Array  # (3,) world
    rotation: jax.Array  # (3, 3) world-from-camera; columns are the camera x, y, z axes in the world


def look_at(position: jax.Array, target: jax.Array) -> CameraPose:
    """A camera at `position` whose optical axis points at `target`, image 'up' toward world +Z."""
    forward = target - position
    forward = forward / jnp.linalg.norm(forward)
    up = jnp.array([0.0, 0.0, 1.0], dtype=forward.dtype)
    right = jnp.cross(forward, up)
    # Looking straight down makes `right` vanish: fall back to world +Y as the right axis.
    right = jnp.where(jnp.linalg.norm(right) < 1e-6, jnp.array([0.0, 1.0, 0.0], dtype=forward.dtype), right)
    right = right / jnp.linalg.norm(right)
    down = jnp.cross(forward, right)
    return CameraPose(position=position, rotation=jnp.stack([right, down, forward], axis=1))


def sample_camera(key: jax.Array, centre: jax.Array, radius: jax.Array, ranges: CameraRanges) -> CameraPose:
    """Sample a view: yaw/pitch uniform in the paper's ranges about the front normal (-X), distance in radii."""
    k_yaw, k_pitch, k_dist = jax.random.split(key, 3)
    yaw = jnp.deg2rad(jax.random.uniform(k_yaw, (), minval=ranges.yaw_deg[0], maxval=ranges.yaw_deg[1]))
    pitch = jnp.deg2rad(jax.random.uniform(k_pitch, (), minval=ranges.pitch_deg[0], maxval=ranges.pitch_deg[1]))
    dist = radius * jax.random.uniform(
        k_dist, (), minval=ranges.distance_radii[0], maxval=ranges.distance_radii[1]
    )
    direction = jnp.stack(
        [-jnp.cos(pitch) * jnp.cos(yaw), jnp.cos(pitch) * jnp.sin(yaw), jnp.sin(pitch)]
    )
    return look_at(centre + dist * direction, centre)


def pixel_rays(intrinsics: Intrinsics) -> jax.Array:
    """(H*W, 3) unit ray directions in the camera frame, row-major over pixel centres."""
    v, u = jnp.meshgrid(
        jnp.arange(intrinsics.height, dtype=jnp.float32) + 0.5,
        jnp.arange(intrinsics.width, dtype=jnp.float32) + 0.5,
        indexing="ij",
    )
    x = (u - intrinsics.width / 2) / intrinsics.focal
    y = (v - intrinsics.height / 2) / intrinsics.focal
    dirs = jnp.stack([x, y, jnp.ones_like(x)], axis=-1).reshape(-1, 3)
    return dirs / jnp.linalg.norm(dirs, axis=-1, keepdims=True)


def world_rays(camera: CameraPose, camera_rays: jax.Array) -> jax.Array:
    """Camera-frame ray directions rotated into the world."""
    return jnp.matmul(camera_rays, camera.rotation.T, precision=jax.lax.Precision.HIGHEST)
