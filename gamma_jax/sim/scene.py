"""A simulation scene: a converted object on a floor, with its movable parts indexed for labelling.

`build_scene(xml)` loads the converter's MJCF, adds a floor (geom group FLOOR_GROUP, so ray casts for object clouds
leave it out) and whatever `extras` add to the spec (the gripper of the manipulation stage), and compiles one model
that serves every joint state and view of the object. The `Scene` records, per movable part (door, drawer, lid), its
joint, body and type, and per geom the part it belongs to — the tables labels are derived from.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Callable, Sequence

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from gamma_jax.objects.mjcf import load_converted, movable_links
from gamma_jax.sim.labels import geom_part_table
from gamma_jax.types import JointType

FLOOR_GROUP = 4
OBJECT_GROUPS = (1, 1, 1, 1, 0, 0)  # geomgroup mask for object-only ray casts (groups 0-3)
SpecExtra = Callable[[mujoco.MjSpec], None]


class SceneError(ValueError):
    """A model that cannot serve as a rendering/manipulation scene; the message names the file."""


@dataclasses.dataclass(frozen=True)
class Scene:
    """A compiled scene and its part tables (numpy, static across states and views)."""

    model: mujoco.MjModel = dataclasses.field(repr=False)
    source: str
    part_links: tuple[str, ...]  # movable part k+1 is part_links[k]
    part_joints: np.ndarray  # (K,) joint id of each part
    part_type: np.ndarray  # (K,) 1 revolute, 2 prismatic
    geom_part: np.ndarray  # (ngeom,) 0 static/background, k movable part
    object_geom: np.ndarray  # (ngeom,) bool: geoms of the object (not floor, not extras)
    state_low: np.ndarray  # (nq,) lower end of each joint's sampling range
    state_high: np.ndarray  # (nq,) upper end
    centre: np.ndarray  # (3,) object bounding-box centre at rest
    radius: float  # half the bounding-box diagonal at rest

    @property
    def num_parts(self) -> int:
        return len(self.part_links)


def build_scene(xml_path: str | Path, *, floor: bool = True, extras: Sequence[SpecExtra] = ()) -> Scene:
    """Compile the converted object at `xml_path` into a scene (floor + `extras` applied to the MjSpec)."""
    xml_path = Path(xml_path)
    object_model = load_converted(xml_path)
    if object_model.ngeom == 0:
        raise SceneError(f"{xml_path}: the model has no geoms to render")
    spec = mujoco.MjSpec.from_file(str(xml_path))
    if floor:
        spec.worldbody.add_geom(
            name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 0.05], group=FLOOR_GROUP,
            rgba=[0.5, 0.5, 0.5, 1], material=spec.materials[0].name if spec.materials else "",
        )
    for extra in extras:
        extra(spec)
    model = spec.compile()

    # MuJoCo orders geoms by body (the floor, a worldbody geom, comes first): find the object's by name.
    names = {mujoco.mj_id2name(object_model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(object_model.ngeom)}
    object_geom = np.array([mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) in names
                            for g in range(model.ngeom)], dtype=bool)
    if None in names or object_geom.sum() != object_model.ngeom:
        raise SceneError(f"{xml_path}: object geoms must have unique names (as the converter writes them)")
    part_links = movable_links(object_model)
    part_bodies, part_joints, part_type = [], [], []
    for link in part_links:
        body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link)
        joints = [j for j in range(model.njnt) if model.jnt_bodyid[j] == body]
        if body < 0 or len(joints) != 1:
            raise SceneError(f"{xml_path}: movable link {link!r} must be one body with one joint")
        joint = joints[0]
        part_bodies.append(body)
        part_joints.append(joint)
        part_type.append(JointType.from_mujoco(model.jnt_type[joint]))
    geom_part = np.where(object_geom, geom_part_table(model, part_bodies), 0).astype(np.int32)

    low, high = _state_ranges(model)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lo, hi = _object_bounds(model, data, object_geom)
    return Scene(
        model=model, source=str(xml_path), part_links=tuple(part_links),
        part_joints=np.asarray(part_joints, dtype=np.int32), part_type=np.asarray(part_type, dtype=np.int32),
        geom_part=geom_part, object_geom=object_geom, state_low=low, state_high=high,
        centre=(lo + hi) / 2, radius=float(np.linalg.norm(hi - lo) / 2),
    )


def _state_ranges(model: mujoco.MjModel) -> tuple[np.ndarray, np.ndarray]:
    """Per-qpos sampling ranges: a limited hinge/slide samples its range; unlimited hinges a full turn;
    unlimited slides stay put; free/ball joints (extras such as a gripper) keep qpos0."""
    low, high = model.qpos0.copy(), model.qpos0.copy()
    for j in range(model.njnt):
        adr = model.jnt_qposadr[j]
        kind = int(model.jnt_type[j])
        if kind not in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)):
            continue
        if model.jnt_limited[j]:
            low[adr], high[adr] = model.jnt_range[j]
        elif kind == int(mujoco.mjtJoint.mjJNT_HINGE):
            low[adr], high[adr] = 0.0, 2 * np.pi
    return low, high


def _object_bounds(model, data, object_geom) -> tuple[np.ndarray, np.ndarray]:
    """Bounding box of the object's geoms at the current state, from their world AABBs."""
    lows, highs = [], []
    for g in np.nonzero(object_geom)[0]:
        centre = data.geom_xpos[g] + data.geom_xmat[g].reshape(3, 3) @ model.geom_aabb[g, :3]
        half = np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_aabb[g, 3:]
        lows.append(centre - half)
        highs.append(centre + half)
    return np.min(lows, axis=0), np.max(highs, axis=0)


def sample_states(key: jax.Array, scene: Scene, count: int, closed_fraction: float = 0.0,
                  closed_span: float = 0.1) -> jax.Array:
    """(count, nq) joint states drawn uniformly within each joint's range (the paper's protocol). With
    `closed_fraction` > 0, each joint independently has that chance of being drawn from the bottom `closed_span` of
    its range instead (nearly closed: where the manipulation protocol starts most pulls, and where a part is hardest
    to see). `closed_fraction` 0 gives the paper's states, bit for bit."""
    if not 0.0 <= closed_fraction <= 1.0:
        raise ValueError(f"closed_fraction must lie in [0, 1], got {closed_fraction!r}")
    if not 0.0 < closed_span <= 1.0:
        raise ValueError(f"closed_span must lie in (0, 1], got {closed_span!r}")
    u = jax.random.uniform(key, (count, scene.model.nq))
    if closed_fraction > 0.0:
        k_pick, k_near = jax.random.split(jax.random.fold_in(key, 1))
        near = closed_span * jax.random.uniform(k_near, u.shape)
        u = jnp.where(jax.random.uniform(k_pick, u.shape) < closed_fraction, near, u)
    return jnp.asarray(scene.state_low) + u * jnp.asarray(scene.state_high - scene.state_low)


def check_states(scene: Scene, states: np.ndarray) -> None:
    """Raise SceneError if any given joint state lies outside the limits (beyond a 1e-6 tolerance)."""
    states = np.atleast_2d(np.asarray(states, dtype=np.float64))
    if states.shape[1] != scene.model.nq:
        raise SceneError(f"{scene.source}: states have {states.shape[1]} values, the model has nq={scene.model.nq}")
    for j in range(scene.model.njnt):
        if not scene.model.jnt_limited[j]:
            continue
        adr = scene.model.jnt_qposadr[j]
        lo, hi = scene.model.jnt_range[j]
        bad = (states[:, adr] < lo - 1e-6) | (states[:, adr] > hi + 1e-6)
        if bad.any():
            name = mujoco.mj_id2name(scene.model, mujoco.mjtObj.mjOBJ_JOINT, j)
            raise SceneError(f"{scene.source}: joint {name!r} state {states[bad, adr][0]:.4g} outside "
                             f"its limits [{lo:.4g}, {hi:.4g}]")
