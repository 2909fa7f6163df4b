"""PNG of a labelled cloud: points coloured by class (static grey, revolute red, prismatic blue) with each movable
part's axis and origin drawn, from a shard sample or a `gamma-jax render` output. Drawn upright in the world frame
(from the sample's camera pose), seen from the object's front."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gamma_jax.plotting import frame_cloud_axes, save_figure, view_frame
from gamma_jax.types import NUM_CLASSES, JointType

CLASS_COLOURS = {JointType.STATIC: (0.65, 0.65, 0.65), JointType.REVOLUTE: (0.85, 0.15, 0.1),
                 JointType.PRISMATIC: (0.1, 0.3, 0.9)}


def plot_cloud(arrays: dict[str, np.ndarray], sample: int, out_path: str | Path, title: str = "") -> Path:
    """Draw sample `sample` of shard-format `arrays` to `out_path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    count = arrays["points"].shape[0]
    if not 0 <= sample < count:
        raise ValueError(f"sample {sample} out of range: the file holds {count} samples")
    points = arrays["points"][sample]
    cls = arrays["cls"][sample]
    to_point, to_direction, axis_labels, view = view_frame(arrays["camera_rotation"][sample],
                                                           arrays["camera_position"][sample])
    shown = to_point(points)
    fig = plt.figure(figsize=(7, 6), dpi=110)
    ax = fig.add_subplot(projection="3d")
    colours = np.array([CLASS_COLOURS[int(c)] for c in cls])
    ax.scatter(shown[:, 0], shown[:, 1], shown[:, 2], c=colours, s=1.5, depthshade=False)
    span = float(np.max(shown.max(0) - shown.min(0)))
    for k, kind in enumerate(arrays["part_type"][sample]):
        if kind == JointType.STATIC:  # padding of a stacked pool
            continue
        axis = to_direction(arrays["part_axis"][sample, k])
        origin = to_point(arrays["part_origin"][sample, k])
        visible = arrays["instance"][sample] == k + 1
        if visible.any():  # draw the axis beside the part: through the foot of its visible centroid
            centroid = shown[visible].mean(axis=0)
            origin = centroid if kind == JointType.PRISMATIC else origin + ((centroid - origin) @ axis) * axis
        colour = CLASS_COLOURS[int(kind)]
        start = origin - 0.3 * span * axis
        ax.plot(*np.stack([start, origin + 0.3 * span * axis]).T, color=colour, linewidth=2.5)
        ax.quiver(*origin, *(0.3 * span * axis), color="k", linewidth=1.5, arrow_length_ratio=0.2)
        ax.scatter(*origin, color="k", s=30, marker="x")
    frame_cloud_axes(ax, (shown.max(0) + shown.min(0)) / 2, span, labels=axis_labels, **view)
    counts = np.bincount(cls.astype(np.int64), minlength=NUM_CLASSES)
    ax.set_title(title or f"sample {sample}: " + ", ".join(f"{t.label} {counts[t]}" for t in JointType) + " pts",
                 fontsize=9)
    return save_figure(fig, out_path)
