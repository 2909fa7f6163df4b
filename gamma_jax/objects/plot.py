"""A PNG picture of a compiled object model: every geom as MuJoCo sees it, with joint axes drawn.

Drawn from the compiled `mujoco.MjModel` (not the source files), so the picture shows exactly what simulation and the
ray caster will see: boxes, spheres and convex hull meshes at a chosen joint configuration. matplotlib only, so it
works on headless machines without OpenGL.
"""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

_BOX_FACES = np.array(
    [[0, 1, 3, 2], [4, 6, 7, 5], [0, 4, 5, 1], [2, 3, 7, 6], [0, 2, 6, 4], [1, 5, 7, 3]], dtype=np.int64
)


def _box_corners(half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)
    return signs * half


def geom_polygons(model: mujoco.MjModel, data: mujoco.MjData, geom: int) -> list[np.ndarray]:
    """World-frame polygons (each (k, 3)) outlining one geom; boxes, spheres/ellipsoids (as boxes) and meshes."""
    rot = data.geom_xmat[geom].reshape(3, 3)
    pos = data.geom_xpos[geom]
    gtype = int(model.geom_type[geom])
    if gtype == int(mujoco.mjtGeom.mjGEOM_MESH):
        mesh = model.geom_dataid[geom]
        v0, nv = model.mesh_vertadr[mesh], model.mesh_vertnum[mesh]
        f0, nf = model.mesh_faceadr[mesh], model.mesh_facenum[mesh]
        verts = model.mesh_vert[v0 : v0 + nv].astype(np.float64) @ rot.T + pos
        faces = model.mesh_face[f0 : f0 + nf]
        return [verts[f] for f in faces]
    if gtype in (int(mujoco.mjtGeom.mjGEOM_BOX), int(mujoco.mjtGeom.mjGEOM_SPHERE), int(mujoco.mjtGeom.mjGEOM_ELLIPSOID)):
        size = model.geom_size[geom].copy()
        if gtype == int(mujoco.mjtGeom.mjGEOM_SPHERE):
            size[:] = size[0]
        corners = _box_corners(size) @ rot.T + pos
        return [corners[f] for f in _BOX_FACES]
    return []


def joint_configuration(model: mujoco.MjModel, fraction: float) -> np.ndarray:
    """qpos with every limited joint at `fraction` of its range (unlimited joints stay at 0)."""
    qpos = model.qpos0.copy()
    for j in range(model.njnt):
        if model.jnt_limited[j]:
            lo, hi = model.jnt_range[j]
            qpos[model.jnt_qposadr[j]] = lo + fraction * (hi - lo)
    return qpos


def plot_model(
    model: mujoco.MjModel,
    out_path: str | Path,
    *,
    open_fraction: float = 0.5,
    movable_joints: tuple[str, ...] | None = None,
    title: str = "",
) -> Path:
    """Write a PNG of `model` with limited joints opened to `open_fraction` and each joint axis drawn as an arrow.

    Axes of `movable_joints` (names; default all) are drawn in red (revolute) or blue (prismatic) through their
    anchor at the drawn configuration; bodies are coloured per link.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    data = mujoco.MjData(model)
    data.qpos[:] = joint_configuration(model, open_fraction)
    mujoco.mj_forward(model, data)

    fig = plt.figure(figsize=(7, 7), dpi=110)
    ax = fig.add_subplot(projection="3d")
    palette = plt.get_cmap("tab10")
    all_points = []
    for geom in range(model.ngeom):
        polys = geom_polygons(model, data, geom)
        if not polys:
            continue
        body = model.geom_bodyid[geom]
        colour = (0.75, 0.75, 0.72) if body <= 1 else palette((body - 2) % 10)
        ax.add_collection3d(
            Poly3DCollection(polys, facecolor=colour, edgecolor=(0, 0, 0, 0.15), linewidth=0.2, alpha=0.55)
        )
        all_points.append(np.concatenate(polys, axis=0))
    if not all_points:
        raise ValueError("model has no drawable geoms")
    points = np.concatenate(all_points, axis=0)
    lo, hi = points.min(axis=0), points.max(axis=0)
    span = float(np.max(hi - lo))
    for j in range(model.njnt):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) or f"joint{j}"
        if movable_joints is not None and name not in movable_joints:
            continue
        anchor, axis = data.xanchor[j], data.xaxis[j]
        revolute = int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_HINGE)
        colour = "red" if revolute else "blue"
        start = anchor - 0.35 * span * axis if revolute else anchor
        vec = (0.7 if revolute else 0.4) * span * axis
        ax.quiver(*start, *vec, color=colour, linewidth=2.5, arrow_length_ratio=0.12)
        ax.scatter(*anchor, color=colour, s=25)
        ax.text(*(start + vec), name, color=colour, fontsize=8)
    centre = (lo + hi) / 2
    for setter, c in zip((ax.set_xlim, ax.set_ylim, ax.set_zlim), centre):
        setter(c - 0.6 * span, c + 0.6 * span)
    ax.set_xlabel("x (front is -x)")
    ax.set_ylabel("y")
    ax.set_zlabel("z")
    ax.view_init(elev=25, azim=-150)
    ax.set_title(title or "object", fontsize=10)
    out_path = Path(out_path)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(out_path)
    plt.close(fig)
    return out_path
