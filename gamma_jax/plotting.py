"""Shared matplotlib helpers for the PNG figures (headless Agg backend)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


CAMERA_LABELS = ("x (right)", "depth", "up")
WORLD_LABELS = ("world x (front faces -x)", "world y", "world z (up)")


def frame_cloud_axes(ax, centre: np.ndarray, span: float, *, elev: float, azim: float,
                     labels: tuple[str, str, str] = CAMERA_LABELS) -> None:
    """A 3-D axes box of side 1.1 * span around `centre`, seen from (elev, azim), with axis labels."""
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - 0.55 * span, c + 0.55 * span)
    ax.view_init(elev=elev, azim=azim)
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[1])
    ax.set_zlabel(labels[2])


def save_figure(fig, out_path: str | Path) -> Path:
    """Lay out, write (creating folders) and close `fig`; returns the path."""
    import matplotlib.pyplot as plt

    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out_path)
    plt.close(fig)
    return out_path


def camera_to_plot(p) -> np.ndarray:
    """Camera frame (x right, y down, z forward) -> plot frame (x right, y depth, z up)."""
    p = np.asarray(p, np.float64)
    return np.stack([p[..., 0], p[..., 2], -p[..., 1]], axis=-1)


def view_frame(camera_rotation=None, camera_position=None):
    """(point map, direction map, axis labels, view angles) for drawing camera-frame data: the world frame (Z up,
    the object upright, seen from its front) when the camera pose is known, else the camera frame."""
    if camera_rotation is None or camera_position is None:
        return camera_to_plot, camera_to_plot, CAMERA_LABELS, dict(elev=25, azim=-60)
    rotation = np.asarray(camera_rotation, np.float64)  # world-from-camera
    position = np.asarray(camera_position, np.float64)
    return (lambda p: np.asarray(p, np.float64) @ rotation.T + position,
            lambda d: np.asarray(d, np.float64) @ rotation.T, WORLD_LABELS, dict(elev=20, azim=-155))
