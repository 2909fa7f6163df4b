"""A PNG picture of a compiled object model: shaded ray-cast views (closed and opened) with joint axes drawn.

Drawn from the compiled `mujoco.MjModel`, not the source files, so the picture shows exactly the geometry that
simulation and the ray caster see. MuJoCo's native `mj_multiRay` gives depth and normals; matplotlib writes the
PNG, so it works on headless machines without OpenGL.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from gamma_jax.plotting import save_figure
from gamma_jax.types import JointType


def joint_configuration(model: mujoco.MjModel, fraction: float) -> np.ndarray:
    """qpos with every limited joint at `fraction` of its range (unlimited joints stay at 0)."""
    qpos = model.qpos0.copy()
    for j in range(model.njnt):
        if model.jnt_limited[j]:
            lo, hi = model.jnt_range[j]
            qpos[model.jnt_qposadr[j]] = lo + fraction * (hi - lo)
    return qpos


def _geom_bounds(model: mujoco.MjModel, data: mujoco.MjData) -> tuple[np.ndarray, np.ndarray]:
    rot = data.geom_xmat.reshape(-1, 3, 3)
    centre = data.geom_xpos + np.einsum("gij,gj->gi", rot, model.geom_aabb[:, :3])
    half = np.einsum("gij,gj->gi", np.abs(rot), model.geom_aabb[:, 3:])
    keep = model.geom_type != int(mujoco.mjtGeom.mjGEOM_PLANE)
    return (centre - half)[keep].min(axis=0), (centre + half)[keep].max(axis=0)


def _camera(centre, size, azim_deg, elev_deg, fov_deg):
    a, e = np.radians(azim_deg), np.radians(elev_deg)
    forward = -np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])
    position = centre - forward * size / (2 * np.tan(np.radians(fov_deg) / 2)) * 1.15
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    return position, forward, right, np.cross(right, forward)


def shaded_view(model, data, centre, size, *, resolution=320, azim_deg=-145.0, elev_deg=25.0, fov_deg=40.0):
    """(image (H, W, 3), project) where `project(points (k, 3)) -> (k, 2)` maps world points to pixel coords."""
    position, forward, right, up = _camera(centre, size, azim_deg, elev_deg, fov_deg)
    focal = 1.0 / np.tan(np.radians(fov_deg) / 2)
    ys, xs = np.mgrid[0:resolution, 0:resolution]
    px = (xs + 0.5) / resolution * 2 - 1
    py = 1 - (ys + 0.5) / resolution * 2
    dirs = forward * focal + px[..., None] * right + py[..., None] * up
    dirs = (dirs / np.linalg.norm(dirs, axis=-1, keepdims=True)).reshape(-1, 3)
    n = len(dirs)
    geom, dist, normal = np.zeros(n, np.int32), np.zeros(n), np.zeros(n * 3)
    mujoco.mj_multiRay(model, data, position, dirs.reshape(-1), None, 1, -1, geom, dist, normal, n, 1e3 * size)
    image = np.ones((n, 3))
    hit = geom >= 0
    light = np.array([-0.6, -0.4, 0.7]) / np.linalg.norm([-0.6, -0.4, 0.7])
    shade = 0.35 + 0.65 * np.clip(np.abs(normal.reshape(-1, 3) @ light), 0, 1)
    image[hit] = model.geom_rgba[geom[hit], :3] * shade[hit, None]

    def project(points):
        rel = np.atleast_2d(points) - position
        depth = rel @ forward
        u = (rel @ right) / depth * focal
        v = (rel @ up) / depth * focal
        return np.stack([(u + 1) / 2 * resolution - 0.5, (1 - v) / 2 * resolution - 0.5], axis=-1)

    return image.reshape(resolution, resolution, 3), project


def plot_model(
    model: mujoco.MjModel,
    out_path: str | Path,
    *,
    open_fraction: float = 0.6,
    movable_joints: tuple[str, ...] | None = None,
    title: str = "",
    resolution: int = 320,
) -> Path:
    """Write a PNG of `model` closed and with limited joints at `open_fraction`, each joint axis drawn through its
    anchor: red for revolute, blue for prismatic (only `movable_joints` by name, if given)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if model.ngeom == 0:
        raise ValueError("model has no geoms to draw")
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lo, hi = _geom_bounds(model, data)
    centre, size = (lo + hi) / 2, float(np.linalg.norm(hi - lo))
    fig, axes = plt.subplots(1, 2, figsize=(10, 5.2), dpi=110)
    for ax, fraction in zip(axes, (0.0, open_fraction)):
        data.qpos[:] = joint_configuration(model, fraction)
        mujoco.mj_forward(model, data)
        image, project = shaded_view(model, data, centre, size * 1.1, resolution=resolution)
        ax.imshow(image)
        for j in range(model.njnt):
            name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
            if movable_joints is not None and name not in movable_joints:
                continue
            revolute = int(model.jnt_type[j]) == JointType.REVOLUTE.to_mujoco()
            anchor, axis = data.xanchor[j], data.xaxis[j]
            if not revolute:  # draw a slide from its body's centre, where it is visible
                anchor = data.xipos[model.jnt_bodyid[j]]
            ends = project(np.stack([anchor - 0.25 * size * axis, anchor + 0.25 * size * axis]))
            colour = "red" if revolute else "blue"
            ax.annotate("", xy=ends[1], xytext=ends[0],
                        arrowprops=dict(arrowstyle="-|>", color=colour, lw=2.2, mutation_scale=14))
            ax.text(*ends[1], name, color=colour, fontsize=7)
        ax.set_xlim(0, resolution)
        ax.set_ylim(resolution, 0)
        ax.set_axis_off()
        ax.set_title("closed" if fraction == 0 else f"opened to {fraction:.0%} of each range", fontsize=9)
    fig.suptitle(title or "object", fontsize=11)
    return save_figure(fig, out_path)
