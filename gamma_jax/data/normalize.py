"""The authors' cloud normalisation: centre = bounding-box centre, scale = largest extent; targets follow.

The network sees `(points - centre) / scale`. Offsets and projection vectors are lengths, so they divide by `scale`;
axis directions are unit vectors and stay as they are. Everything works on leading batch dimensions, in JAX (jit- and
vmap-able) and gives the same answer on numpy input.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

MIN_SCALE = 1e-6  # a cloud of one repeated point gets scale 1e-6, not a division by zero


def cloud_frame(points):
    """(centre (..., 3), scale (...)) of clouds (..., N, 3): bounding-box centre and largest side. Numpy input is
    computed in numpy (host-side clustering must not round-trip through the accelerator)."""
    xp = np if isinstance(points, np.ndarray) else jnp
    lo = xp.min(points, axis=-2)
    hi = xp.max(points, axis=-2)
    centre = 0.5 * (lo + hi)
    scale = xp.maximum(xp.max(hi - lo, axis=-1), MIN_SCALE)
    return centre, scale


def normalize_points(points, centre, scale):
    return (points - centre[..., None, :]) / scale[..., None, None]


def normalize_lengths(vectors, scale):
    """Offsets / projection vectors (..., N, 3) into the normalised frame."""
    return vectors / scale[..., None, None]


def denormalize_lengths(vectors, scale):
    return vectors * scale[..., None, None]


def normalize_cloud(points):
    """`(normalised points, centre, scale)` of clouds (..., N, 3)."""
    centre, scale = cloud_frame(points)
    return normalize_points(points, centre, scale), centre, scale
