"""ArticulatedObject -> MJCF (via mujoco.MjSpec) with convex collision geometry that MuJoCo and MJX both accept.

Model layout:
- worldbody -> the root link's body, fixed to the world (no joint: the object already stands on the floor) ->
  one body per link, nested under its joint's parent link, placed by the links' rest poses (relative to the
  parent link). A link without a joint is welded to the root (with a note).
- One hinge (revolute) or slide (prismatic) joint per Joint, named as the Joint, at the joint origin with the
  axis in the child body's frame; limited to [lower, upper] (radians / object units; `compiler.degree = False`)
  where both exist, unlimited otherwise; damping and frictionloss from the Joint, armature `params.armature`.
  A range that excludes 0 (e.g. [0.2, 1.0]) gets `ref` = `Joint.start_value`, the nearer limit, and its body is
  placed at that value, so qpos0 lies in the range and a joint value means what it means in the ArticulatedObject.
- Geoms named f"{link}__g{i}" (so a ray-cast geom id maps back to its link, see `geom_link`): boxes and spheres
  stay primitives; cylinders become 16-sided prism meshes (mjx.ray skips cylinders); mesh pieces become the convex
  hulls of `hulls.piece_hulls` (<= 64 vertices each, `maxhullvert` 64 as a second guard), written to
  `meshes/<object>__<geom>.obj` beside the XML (several objects can share one output folder). Every geom has the
  piece's rgba and the one material (mjx.ray fails under jit without a material).
- The links of the parts GAMMA models (doors, drawers, lids) are recorded in a <text name="movable_links"> element
  (`movable_links(model)`); under `MjSpec.attach` with a prefix, look the text up by its prefixed name.
- Mass: each link gets `density x volume` of its geometry, clipped to [min_link_mass, max_link_mass] (PartNet
  objects are ~2 units across, not metres, and thin CAD panels have tiny hull volumes); geom densities are scaled
  per link so MuJoCo's inertia from geoms gives that mass. A link without geometry gets a small explicit inertia.
  `compiler.boundmass/boundinertia` are a last guard against near-singular bodies.
- Contacts: friction (0.8, 0.02, 0.001), margin 0 (MJX has no mesh margins). The object never collides with
  itself: every pair of its bodies is an <exclude> (joint limits, not contacts, stop doors and drawers; closed
  parts touch their frame at rest and would otherwise jam). Everything else added later (gripper, floor) collides
  with every object geom through the default contype/conaffinity 1/1.
- Options: timestep 0.002, implicitfast integrator (MJX supports it; stable with joint damping).

The XML is written by `spec.to_xml()`, which keeps 6 significant digits: poses, axes and ranges read back from the
reloaded model (`summary()`, `joint_frames`) match the ArticulatedObject to ~1e-6 relative, not bit for bit.
The summary's `coacd.seconds` adds up per-mesh times (meshes run in parallel threads); `seconds` is wall time.
"""

from __future__ import annotations

import dataclasses
import os
import re
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import mujoco
import numpy as np

from gamma_jax.objects.hull_cache import HullStats
from gamma_jax.objects.hull_geometry import MAX_HULL_VERTICES, Hull, convex_hull, hull_volume
from gamma_jax.objects.hulls import HullParams, piece_hulls
from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece
from gamma_jax.types import MOVING_TYPES, JointType

MATERIAL_NAME = "gamma_object"
GEOM_SEPARATOR = "__g"
CYLINDER_SIDES = 16


class ConversionError(ValueError):
    """An ArticulatedObject that can't become a valid MuJoCo model; the message names object, link and piece."""


@dataclasses.dataclass(frozen=True)
class ConversionParams:
    """Physical and geometric settings of the converted model (masses in kg, lengths in the object's units)."""

    density: float = 400.0
    min_link_mass: float = 0.05
    max_link_mass: float = 15.0
    armature: float = 0.01
    friction: tuple[float, float, float] = (0.8, 0.02, 0.001)
    timestep: float = 0.002
    detail_fraction: float = 0.06
    hulls: HullParams = HullParams()


@dataclasses.dataclass(frozen=True)
class ConversionResult:
    """The written MJCF, its compiled model, and what the conversion did."""

    name: str
    category: str
    source: str
    xml_path: Path
    model: mujoco.MjModel = dataclasses.field(compare=False, repr=False)
    n_hulls: int
    n_primitives: int
    coacd: HullStats
    notes: tuple[str, ...]
    seconds: float = 0.0

    def summary(self) -> dict:
        """JSON-able description; joint axes/origins/ranges are read back from the compiled model at qpos0."""
        joints = joint_frames(self.model)
        movable = set(movable_links(self.model))
        return {
            "name": self.name, "category": self.category, "source": self.source, "xml": str(self.xml_path),
            "movable_parts": [j for j in joints if j["link"] in movable],
            "other_joints": [j for j in joints if j["link"] not in movable],
            "n_bodies": int(self.model.nbody - 1), "n_geoms": int(self.model.ngeom),
            "n_hulls": self.n_hulls, "n_primitives": self.n_primitives, "coacd": self.coacd.as_dict(),
            "seconds": round(self.seconds, 3), "notes": list(self.notes),
        }


def joint_frames(model: mujoco.MjModel) -> list[dict]:
    """Every joint as {link, joint, type, axis, origin, range}: world axis and anchor at qpos0, range or None."""
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return [{"link": mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.jnt_bodyid[j]),
             "joint": mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j),
             "type": _joint_label(int(model.jnt_type[j])),
             "axis": [float(x) for x in data.xaxis[j]], "origin": [float(x) for x in data.xanchor[j]],
             "range": [float(x) for x in model.jnt_range[j]] if model.jnt_limited[j] else None}
            for j in range(model.njnt)]


def _joint_label(mj_type: int) -> str:
    """'revolute' / 'prismatic' for hinges and slides, MuJoCo's own name (mjJNT_FREE, ...) for the others."""
    try:
        return JointType.from_mujoco(mj_type).label
    except ValueError:
        return mujoco.mjtJoint(mj_type).name


def movable_links(model: mujoco.MjModel) -> tuple[str, ...]:
    """Links of the parts GAMMA models (doors, drawers, lids), as recorded in the converted model's text
    element `movable_links`."""
    return tuple(_user_text(model, "movable_links").split())


def _user_text(model: mujoco.MjModel, name: str) -> str:
    tid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TEXT, name)
    if tid < 0:
        return ""
    start = model.text_adr[tid]
    return model.text_data[start:start + model.text_size[tid] - 1].decode()


def geom_link(model: mujoco.MjModel, geom_id: int) -> str:
    """The link a converted geom belongs to (from its name f"{link}__g{i}")."""
    name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, geom_id) or ""
    return name.rsplit(GEOM_SEPARATOR, 1)[0]


def load_converted(xml_path: str | os.PathLike) -> mujoco.MjModel:
    """Compile a converted MJCF file (meshes resolved relative to it)."""
    try:
        return mujoco.MjModel.from_xml_path(str(xml_path))
    except ValueError as error:
        raise ConversionError(f"{xml_path}: MuJoCo can't load it: {error}") from None


def convert(obj: ArticulatedObject, out_dir: str | os.PathLike, *, cache_dir: str | os.PathLike | None = None,
            params: ConversionParams = ConversionParams(), workers: int | None = None) -> ConversionResult:
    """Write `out_dir/<name>.xml` and `out_dir/meshes/*.obj` for `obj`, reload and return the compiled model.

    Mesh pieces are decomposed on `workers` threads (default: one per CPU); CoACD results are cached in
    `cache_dir` (default `hull_cache.default_cache_dir()`). Raises ConversionError for unusable input.
    """
    start = time.perf_counter()
    out_dir = Path(out_dir)
    parents, order = _check_structure(obj)
    hull_params = dataclasses.replace(params.hulls, detail_size=params.detail_fraction * _diagonal(obj))
    notes: list[str] = []
    stats = HullStats()
    tasks = [(link, index, piece) for link in obj.links for index, piece in enumerate(link.pieces)]
    with ThreadPoolExecutor(max_workers=max(1, workers or os.cpu_count() or 1)) as pool:  # CoACD drops the GIL
        done = list(pool.map(lambda t: _piece_geoms(obj, *t, hull_params, cache_dir), tasks))
    link_geoms: dict[str, list[_Geom]] = {link.name: [] for link in obj.links}
    for (link, _, _), (new, piece_notes, piece_stats) in zip(tasks, done):
        link_geoms[link.name] += new
        notes += piece_notes
        stats = stats.plus(piece_stats)
    if not any(link_geoms.values()):
        raise ConversionError(f"object {obj.name!r}: no usable geometry (every piece was dropped)")

    spec = _new_spec(obj, params)
    spec.modelfiledir = str(out_dir.resolve())
    mesh_dir = out_dir / "meshes"
    mesh_dir.mkdir(parents=True, exist_ok=True)
    bodies = {}
    for link in (obj.link(name) for name in order):
        parent = parents.get(link.name)
        if parent is None:
            body = spec.worldbody.add_body(name=link.name, pos=link.pose[:3, 3], quat=_quat(link.pose[:3, :3]))
        else:
            joint = obj.joint_of(link.name)
            placed = link.pose if joint is None else joint.motion(joint.start_value) @ link.pose  # body at qpos0
            relative = np.linalg.inv(obj.link(parent).pose) @ placed
            body = bodies[parent].add_body(name=link.name, pos=relative[:3, 3], quat=_quat(relative[:3, :3]))
            if joint is None:
                notes.append(f"object {obj.name!r}: link {link.name!r} has no joint, welded to {parent!r}")
            else:
                _add_joint(body, joint, link, params)
        bodies[link.name] = body
        _add_link_geoms(spec, body, link, link_geoms[link.name], mesh_dir, params, notes, obj.name)
    names = [link.name for link in obj.links]
    for i, first in enumerate(names):
        for second in names[i + 1:]:
            spec.add_exclude(bodyname1=first, bodyname2=second)
    movable = " ".join(obj.link(j.child).name for j in obj.movable_parts())
    spec.add_text(name="movable_links", data=movable or " ")

    xml_path = out_dir / f"{_safe(obj.name)}.xml"
    try:
        spec.compile()
        xml = spec.to_xml()
    except ValueError as error:
        raise ConversionError(f"object {obj.name!r}: MuJoCo refused the model: {error}") from None
    tmp = xml_path.with_suffix(".xml.tmp")
    tmp.write_text(xml)
    os.replace(tmp, xml_path)
    model = load_converted(xml_path)
    n_hulls = sum(g.hull is not None for geoms in link_geoms.values() for g in geoms)
    return ConversionResult(obj.name, obj.category, obj.source, xml_path, model, n_hulls,
                            sum(len(g) for g in link_geoms.values()) - n_hulls, stats, tuple(notes),
                            time.perf_counter() - start)


@dataclasses.dataclass(frozen=True)
class _Geom:
    """One geom to add: a primitive (`kind` box/sphere with `size`) or a convex `hull`, at `pose` in the link."""

    kind: str
    pose: np.ndarray
    rgba: tuple
    volume: float
    size: tuple = ()
    hull: Hull | None = None


def _diagonal(obj: ArticulatedObject) -> float:
    """Bounding-box diagonal over the pieces that have finite geometry (the others fail later, with names)."""
    points = []
    for link in obj.links:
        for piece in link.pieces:
            try:
                corners = piece.world_vertices(link.pose)
            except (TypeError, ValueError, IndexError):
                continue
            if corners.size and np.isfinite(corners).all():
                points.append(corners.reshape(-1, 3))
    if not points:
        raise ConversionError(f"object {obj.name!r}: has no geometry")
    stacked = np.concatenate(points)
    return float(np.linalg.norm(stacked.max(axis=0) - stacked.min(axis=0)))


def _check_structure(obj: ArticulatedObject) -> tuple[dict[str, str], list[str]]:
    """({child link: parent link}, link names parents first), checking names, joints, poses and cycles."""
    if not obj.links:
        raise ConversionError(f"object {obj.name!r}: has no links")
    names = [link.name for link in obj.links]
    if len(set(names)) != len(names):
        repeated = sorted({n for n in names if names.count(n) > 1})
        raise ConversionError(f"object {obj.name!r}: duplicate link names {repeated}")
    for link in obj.links:
        if np.asarray(link.pose).shape != (4, 4) or not np.isfinite(link.pose).all():
            raise ConversionError(f"object {obj.name!r}, link {link.name!r}: pose is not a finite 4x4 matrix")
    parents = {}
    for joint in obj.joints:
        where = f"object {obj.name!r}, joint {joint.name!r}"
        for end in (joint.parent, joint.child):
            if end not in names:
                raise ConversionError(f"{where}: refers to missing link {end!r}")
        if joint.child == obj.root.name:
            raise ConversionError(f"{where}: the root link {joint.child!r} can't be a joint's child")
        if joint.child in parents:
            raise ConversionError(f"{where}: link {joint.child!r} already has a parent joint")
        axis = np.asarray(joint.axis, dtype=np.float64)
        if axis.shape != (3,) or not np.isfinite(axis).all() or np.linalg.norm(axis) < 1e-9:
            raise ConversionError(f"{where}: axis {joint.axis!r} is not a finite non-zero 3-vector")
        if not np.isfinite(np.asarray(joint.origin, dtype=np.float64)).all():
            raise ConversionError(f"{where}: origin {joint.origin!r} is not finite")
        if joint.type not in MOVING_TYPES:
            raise ConversionError(f"{where}: type {joint.type.label!r} is neither revolute nor prismatic")
        if joint.limited and not joint.lower <= joint.upper:
            raise ConversionError(f"{where}: lower {joint.lower} > upper {joint.upper}")
        parents[joint.child] = joint.parent
    for name in names[1:]:
        parents.setdefault(name, obj.root.name)
    depth = {}
    for name in names:
        chain, node = [], name
        while node != obj.root.name and node not in depth:
            if node in chain:
                raise ConversionError(f"object {obj.name!r}: links {sorted(chain)} form a cycle")
            chain.append(node)
            node = parents[node]
        base = depth.get(node, 0)
        for i, link in enumerate(reversed(chain)):
            depth[link] = base + i + 1
    return parents, sorted(names, key=lambda n: depth.get(n, 0))


def _piece_geoms(obj, link: Link, index: int, piece: Piece, hull_params: HullParams, cache_dir):
    where = f"object {obj.name!r}, link {link.name!r}, piece {piece.name or index!r}"
    pose = np.asarray(piece.pose, dtype=np.float64)
    if pose.shape != (4, 4) or not np.isfinite(pose).all():
        raise ConversionError(f"{where}: pose is not a finite 4x4 matrix")
    size = tuple(float(s) for s in piece.size)
    if piece.kind in ("box", "sphere", "cylinder"):
        expected = {"box": 3, "sphere": 1, "cylinder": 2}[piece.kind]
        if len(size) != expected or not all(np.isfinite(size)) or min(size) <= 0:
            raise ConversionError(f"{where}: {piece.kind} size {piece.size!r} needs {expected} positive numbers")
    if piece.kind == "box":
        return [_Geom("box", pose, piece.rgba, float(np.prod(size)), size=tuple(s / 2 for s in size))], [], HullStats()
    if piece.kind == "sphere":
        return [_Geom("sphere", pose, piece.rgba, 4 / 3 * np.pi * size[0] ** 3, size=size)], [], HullStats()
    if piece.kind == "cylinder":
        hull = _prism(*size)
        note = f"{where}: cylinder as a {CYLINDER_SIDES}-sided prism mesh (mjx.ray skips cylinders)"
        return [_Geom("mesh", pose, piece.rgba, hull_volume(hull), hull=hull)], [note], HullStats()
    if piece.kind != "mesh":
        raise ConversionError(f"{where}: unknown piece kind {piece.kind!r}")
    if piece.vertices is None or piece.faces is None:
        raise ConversionError(f"{where}: mesh piece without vertices or faces")
    try:
        result = piece_hulls(piece.vertices, piece.faces, label=where, params=hull_params, cache_dir=cache_dir)
    except ValueError as error:
        raise ConversionError(str(error)) from None
    geoms = [_Geom("mesh", pose, piece.rgba, hull_volume(h), hull=h) for h in result.hulls]
    return geoms, list(result.notes), result.stats


def _prism(radius: float, length: float) -> Hull:
    angles = np.arange(CYLINDER_SIDES) * 2 * np.pi / CYLINDER_SIDES
    ring = np.stack([radius * np.cos(angles), radius * np.sin(angles)], axis=1)
    points = np.concatenate([np.c_[ring, np.full(CYLINDER_SIDES, -length / 2)],
                             np.c_[ring, np.full(CYLINDER_SIDES, length / 2)]])
    return convex_hull(points)


def _new_spec(obj: ArticulatedObject, params: ConversionParams) -> mujoco.MjSpec:
    spec = mujoco.MjSpec()
    spec.modelname = _safe(obj.name)
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    spec.compiler.boundmass = 1e-3
    spec.compiler.boundinertia = 1e-7
    spec.option.timestep = params.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.add_material(name=MATERIAL_NAME, rgba=[1.0, 1.0, 1.0, 1.0])
    return spec


def _add_joint(body, joint: Joint, link: Link, params: ConversionParams) -> None:
    inverse = np.linalg.inv(link.pose)
    axis = np.asarray(joint.axis, dtype=np.float64)
    axis_local = inverse[:3, :3] @ (axis / np.linalg.norm(axis))
    origin_local = inverse[:3, :3] @ np.asarray(joint.origin, dtype=np.float64) + inverse[:3, 3]
    added = body.add_joint(name=joint.name, type=joint.type.to_mujoco(), axis=axis_local, pos=origin_local,
                           damping=float(joint.damping), frictionloss=float(joint.friction),
                           armature=params.armature)
    if joint.limited:
        added.limited = mujoco.mjtLimited.mjLIMITED_TRUE
        added.range = [float(joint.lower), float(joint.upper)]
        if joint.start_value != 0.0:  # the range excludes 0: start at (and place the body at) the nearer limit
            added.ref = joint.start_value
    else:
        added.limited = mujoco.mjtLimited.mjLIMITED_FALSE


def _add_link_geoms(spec, body, link: Link, geoms: list[_Geom], mesh_dir: Path, params: ConversionParams,
                    notes: list[str], obj_name: str) -> None:
    volume = sum(g.volume for g in geoms)
    if not geoms or volume <= 0:
        body.mass = params.min_link_mass
        body.inertia = [1e-4 * params.min_link_mass] * 3
        body.explicitinertial = True
        notes.append(f"object {obj_name!r}: link {link.name!r} has no collision geometry, given mass "
                     f"{params.min_link_mass} kg")
        return
    mass = float(np.clip(params.density * volume, params.min_link_mass, params.max_link_mass))
    density = mass / volume
    for i, g in enumerate(geoms):
        name = f"{link.name}{GEOM_SEPARATOR}{i}"
        common = dict(name=name, pos=g.pose[:3, 3], quat=_quat(g.pose[:3, :3]), rgba=list(g.rgba),
                      material=MATERIAL_NAME, density=density, friction=list(params.friction))
        if g.hull is None:
            gtype = mujoco.mjtGeom.mjGEOM_BOX if g.kind == "box" else mujoco.mjtGeom.mjGEOM_SPHERE
            size = list(g.size) + [0.0] * (3 - len(g.size))
            body.add_geom(type=gtype, size=size, **common)
            continue
        filename = f"{_safe(obj_name)}__{_safe(name)}.obj"  # one meshes/ folder can serve many objects
        _write_obj(mesh_dir / filename, g.hull)
        mesh = spec.add_mesh(name=name, file=f"{mesh_dir.name}/{filename}")
        mesh.maxhullvert = MAX_HULL_VERTICES
        mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_CONVEX
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=name, **common)


def _write_obj(path: Path, hull: Hull) -> None:
    lines = [f"v {x:.10g} {y:.10g} {z:.10g}" for x, y, z in hull.vertices]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in hull.faces]
    tmp = path.with_suffix(".obj.tmp")
    tmp.write_text("\n".join(lines) + "\n")
    os.replace(tmp, path)


def _quat(rotation: np.ndarray) -> np.ndarray:
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=np.float64).reshape(-1))
    return quat


def _safe(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", name) or "object"
