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
