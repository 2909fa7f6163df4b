"""Input frames of the network: the camera frame (the authors') or the gravity-levelled camera frame.

GAMMA feeds camera-frame clouds, so a vertical hinge reaches the network tilted by the camera's pitch (30-60 deg
here), and the network must read the pitch off the geometry. A robot knows which way is up (its camera extrinsics or
an IMU), so we can also feed the cloud in the *level* frame: the camera frame turned about its own x axis until the
world's up is +z. Yaw stays relative to the camera (x = the camera's forward direction projected onto the
horizontal plane, z = up, y = z x x), so nothing about the object's placement leaks in; only gravity does.

Everything here is a rotation: points and the vector targets (offset, projection, direction) turn alike, lengths and
angles are kept, and estimates made in the level frame turn back to the camera frame exactly.
"""

from __future__ import annotations

import numpy as np

INPUT_FRAMES = ("camera", "level")
VECTOR_KEYS = ("points", "offset", "projection", "direction")


def check_input_frame(frame: str) -> None:
    if frame not in INPUT_FRAMES:
        raise ValueError(f"input_frame must be one of {INPUT_FRAMES}, got {frame!r}")


def up_in_camera(camera_rotation) -> np.ndarray:
    """The world's up direction in the camera frame, from world-from-camera rotations (..., 3, 3)."""
    rotation = np.asarray(camera_rotation, np.float64)
    if rotation.shape[-2:] != (3, 3):
        raise ValueError(f"camera rotations must be (..., 3, 3), got shape {rotation.shape}")
    return rotation[..., 2, :]  # R^T e_z = the last row of R


def level_rotation(up) -> np.ndarray:
    """level-from-camera rotations (..., 3, 3) for camera-frame up vectors (..., 3) (normalised here).

    Rows are the level axes in camera coordinates: x = the camera's forward (0, 0, 1) with its up component removed,
    z = up, y = z x x. A camera looking straight along the up axis falls back to its own x axis for x.
    """
    up = np.asarray(up, np.float64)
    if up.shape[-1] != 3:
        raise ValueError(f"up vectors need 3 components, got shape {up.shape}")
    norm = np.linalg.norm(up, axis=-1, keepdims=True)
    if not np.all(np.isfinite(up)) or np.any(norm < 1e-9):
        raise ValueError("up vectors must be finite and non-zero")
    z = up / norm
    forward = np.broadcast_to(np.array([0.0, 0.0, 1.0]), z.shape)
    x = forward - np.sum(forward * z, axis=-1, keepdims=True) * z
    fallback = np.broadcast_to(np.array([1.0, 0.0, 0.0]), z.shape)
    fallback = fallback - np.sum(fallback * z, axis=-1, keepdims=True) * z
    degenerate = np.linalg.norm(x, axis=-1, keepdims=True) < 1e-6
    x = np.where(degenerate, fallback, x)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-2)


def input_rotation(frame: str, up=None, batch_shape: tuple[int, ...] = ()) -> np.ndarray:
    """input-from-camera rotations (*batch_shape, 3, 3) float32: identity for "camera", `level_rotation(up)` for
    "level" (then `up` is required: the world up in the camera frame, one per cloud or one for all)."""
    check_input_frame(frame)
    if frame == "camera":
        return np.broadcast_to(np.eye(3, dtype=np.float32), (*batch_shape, 3, 3)).copy()
    if up is None:
        raise ValueError("this network takes gravity-levelled clouds: pass `up`, the world's up direction in the "
                         "camera frame (for a world-from-camera rotation R, its last row R[2])")
    rotation = level_rotation(up)
    return np.broadcast_to(rotation, (*batch_shape, 3, 3)).astype(np.float32)


def rotate_vectors(vectors, rotation):
    """Row vectors (..., N, 3) turned by per-cloud rotations (..., 3, 3): v' = R v (works on numpy and jax)."""
    return vectors @ rotation.swapaxes(-1, -2)


def arrays_in_frame(arrays: dict, frame: str) -> dict:
    """Stacked training arrays (S, N, 3 under VECTOR_KEYS, `camera_rotation` (S, 3, 3)) in the input frame."""
    check_input_frame(frame)
    if frame == "camera":
        return arrays
    if "camera_rotation" not in arrays:
        raise ValueError("the level input frame needs each sample's camera_rotation (world-from-camera); "
                         "these arrays have none")
    rotation = input_rotation(frame, up_in_camera(arrays["camera_rotation"]), arrays["points"].shape[:1])
    out = dict(arrays)
    for key in VECTOR_KEYS:
        out[key] = rotate_vectors(np.asarray(arrays[key], np.float32), rotation).astype(np.float32)
    return out
