"""PNG of proposals on a cloud: the part's valid grasps as contact-to-contact segments (pushes as short approach
strokes) coloured by a score, the chosen proposal drawn as a hand (palm, two fingers, stem), matplotlib Agg.

Three panels: the whole cloud, the part, and a close-up around the chosen proposal. Drawn upright in the world frame when the camera pose
is given (`camera_rotation` world-from-camera, `camera_position`), else in the camera frame (x right, y down, z
forward, shown with up as up)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from gamma_jax.grasp.hand import hand_outline
from gamma_jax.grasp.types import ProposalKind, Proposals
from gamma_jax.plotting import frame_cloud_axes, view_frame


def _hand_segments(proposals: Proposals, index: int, hand) -> np.ndarray:
    """(S, 2, 3) the hand of proposal `index` in the cloud frame (open to its width plus clearance, or closed)."""
    width = float(proposals.width[index])
    opening = 0.0 if int(proposals.kind[index]) == ProposalKind.PUSH else min(width + 2 * hand.clearance,
                                                                              hand.max_opening)
    local = np.asarray(hand_outline(hand, opening, float(proposals.depth[index])))
    rotation, position = np.asarray(proposals.rotation[index]), np.asarray(proposals.position[index])
    return local @ rotation.T + position


def plot_proposals(out_path: str | Path, points, proposals: Proposals, scores=None, *, part=None, chosen=None,
                   hand=None, camera_rotation=None, camera_position=None, title: str = "",
                   max_points: int = 6000) -> Path:
    """Write the figure to `out_path`. `scores` (K,) colour the valid proposals (default: their smaller contact
    alignment); `part` (N,) bool highlights the part's points; `chosen` is the index drawn as a hand (default: the
    best-scored valid grasp, else push); `hand` is the `ProposalConfig` the proposals were sampled with. At most
    `max_points` cloud points are drawn (an even subsample)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Line3DCollection

    from gamma_jax.grasp.proposals import ProposalConfig

    hand = hand or ProposalConfig()
    points = np.asarray(points, np.float64)
    valid = np.asarray(proposals.valid, bool)
    if not valid.any():
        raise ValueError("plot_proposals: no valid proposal to draw")
    scores = np.min(np.asarray(proposals.alignment), axis=1) if scores is None else np.asarray(scores, np.float64)
    if scores.shape != valid.shape:
        raise ValueError(f"plot_proposals: scores must have shape {valid.shape}, got {scores.shape}")
    kind = np.asarray(proposals.kind)
    if chosen is None:
        grasps = valid & (kind == ProposalKind.GRASP)
        chosen = int(np.argmax(np.where(grasps if grasps.any() else valid, scores, -np.inf)))
    elif not (0 <= chosen < len(valid) and valid[chosen]):
        raise ValueError(f"plot_proposals: chosen={chosen} is not a valid proposal index")
    part = np.zeros(len(points), bool) if part is None else np.asarray(part, bool)
    to_point, _, labels, view = view_frame(camera_rotation, camera_position)
    contacts = np.asarray(proposals.contacts)
    tips = np.asarray(proposals.position) - 0.03 * np.asarray(proposals.approach)
    segments = np.where((kind == ProposalKind.PUSH)[:, None, None],
                        np.stack([tips, np.asarray(proposals.position)], 1), contacts)[valid]
    lo, hi = np.min(scores[valid]), np.max(scores[valid])
    colours = plt.get_cmap("viridis")((scores[valid] - lo) / max(hi - lo, 1e-9))
    every = to_point(points)
    stride = max(1, -(-len(points) // max_points))
    hand_lines = to_point(_hand_segments(proposals, chosen, hand))
    focus = every[part] if part.any() else to_point(contacts[valid].reshape(-1, 3))
    panels = [  # centre, span, point size, title; the close-up is 1.75 palm widths across, around the chosen pose
        (0.5 * (every.min(0) + every.max(0)), float(np.max(np.ptp(every, axis=0))), 1.0, "whole cloud"),
        (0.5 * (focus.min(0) + focus.max(0)), max(float(np.max(np.ptp(focus, axis=0))), 0.15), 2.0, "the part"),
        (hand_lines.reshape(-1, 3).mean(0), 1.75 * hand.palm_width, 6.0, f"close-up: the chosen #{chosen}")]

    fig = plt.figure(figsize=(16, 6), dpi=110)
    for panel, (centre, span, size, name) in enumerate(panels):
        ax = fig.add_subplot(1, 3, panel + 1, projection="3d")
        near = np.all(np.abs(every - centre) <= 0.55 * span, axis=1)
        if panel < 2:  # the wide views draw an even subsample; the close-up every point
            near &= np.arange(len(every)) % stride == 0
        ax.scatter(*every[near & ~part].T, s=size * 0.5, c=[(0.7, 0.7, 0.7)], depthshade=False)
        ax.scatter(*every[near & part].T, s=size, c=[(0.95, 0.55, 0.3)], depthshade=False)
        ax.add_collection3d(Line3DCollection(to_point(segments), colors=colours, linewidths=1.2))
        ax.add_collection3d(Line3DCollection(hand_lines, colors="crimson", linewidths=2.5))
        frame_cloud_axes(ax, centre, span, labels=labels, **view)
        ax.set_title(name, fontsize=9)
    mappable = plt.cm.ScalarMappable(cmap="viridis", norm=plt.Normalize(lo, hi))
    fig.colorbar(mappable, ax=fig.axes, shrink=0.6, pad=0.08, label="score")
    fig.suptitle(title or f"{int(valid.sum())} valid proposals; chosen #{chosen} (score {scores[chosen]:.3f})")
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out_path)
    plt.close(fig)
    return out_path
