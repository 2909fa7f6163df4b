"""Read a PartNet-Mobility object folder (mobility.urdf, semantics.txt, meta.json, textured_objs/) into an
ArticulatedObject in the world convention: Z up, front facing -X, centred on x = y = 0, bottom on the floor z = 0.

Rules, in the order they are applied:
- Frames: every URDF link's world pose is found by walking the tree from the root (child = parent @ joint origin,
  all joints at 0), so the root fixed joint's rpy (1.5708 0 -1.5708 in PartNet files: Y-up -> Z-up, front -> -X)
  is honoured, not assumed.
- Geometry: a link's <collision> pieces are its geometry (its <visual> pieces if it has none); identical pieces
  (same file or primitive, same scale, same origin) are kept once. Mesh files must lie inside the folder. An empty
  mesh is skipped with a note when the link has other geometry, otherwise it is an error.
- Fixed joints: a link on a fixed joint is merged into its parent (pieces re-expressed in the parent's frame; their
  names are prefixed with the merged link's semantic label, e.g. "handle/handle-3"); the parent keeps its label.
  The URDF root and everything fixed to it become the root link, named and labelled after the root's first fixed
  child when the root itself is empty and unlabelled (PartNet's "base"), so 46236's root is "link_2".
- Joints: revolute, prismatic, continuous (-> revolute, unlimited); floating/planar are refused. Axes are normalised
  and given in the world frame at rest, origins are the child frame's world position. No <limit> on a revolute or
  prismatic joint means unlimited (note). Orientation: the closed state is the limit nearest 0 (value 0 is the
  meshes' rest pose); when that is the upper limit (e.g. [-1.57, 0]) the axis and range are negated ([0, 1.57]),
  so opening always increases the value. <dynamics> damping/friction are used when given; <mimic> is ignored.
- Labels come from semantics.txt ("link_name joint_kind label"); a movable or root link missing there is "body".
- Scale: native by default; `scale` multiplies, `target_diagonal` sets the bounding-box diagonal. Finally the
  object is put on the floor (ArticulatedObject.on_floor).
Non-fatal repairs are collected as notes (load_partnet_with_notes); anything unreadable raises ObjectFormatError.
"""

from __future__ import annotations

import dataclasses
import heapq
import json
import math
import os
from pathlib import Path

import numpy as np

from gamma_jax.objects.obj_io import MeshFormatError, TriangleMesh, read_obj
from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece, canonical_category
from gamma_jax.objects.urdf import ObjectFormatError, UrdfGeometry, UrdfJoint, UrdfModel, parse_urdf

__all__ = ["ObjectFormatError", "load_partnet", "load_partnet_with_notes"]

_SEMANTIC_KINDS = {"hinge": ("revolute", "continuous"), "slider": ("prismatic",)}


def load_partnet(folder: str | os.PathLike, *, scale: float | None = None,
                 target_diagonal: float | None = None) -> ArticulatedObject:
    """Load a PartNet-Mobility folder as an ArticulatedObject on the floor (see the module docstring)."""
    return load_partnet_with_notes(folder, scale=scale, target_diagonal=target_diagonal)[0]


def load_partnet_with_notes(folder: str | os.PathLike, *, scale: float | None = None,
                            target_diagonal: float | None = None) -> tuple[ArticulatedObject, tuple[str, ...]]:
    """Like load_partnet, also returning the notes on every non-fatal repair (normalised axes, skipped pieces, ...)."""
    if scale is not None and target_diagonal is not None:
        raise ValueError("pass either scale or target_diagonal, not both")
    if target_diagonal is not None and not (math.isfinite(target_diagonal) and target_diagonal > 0):
        raise ValueError(f"target_diagonal must be a positive finite number, got {target_diagonal!r}")
    folder = Path(folder)
    if not folder.is_dir():
        raise ObjectFormatError(f"{folder}: not a folder")
    model = parse_urdf(folder / "mobility.urdf")
    notes = list(model.notes)
    semantics = _read_semantics(folder / "semantics.txt", notes)
    name, category = _read_meta(folder, notes)
    root, parent_joint, order = _kinematic_tree(model)
    world = _world_poses(root, parent_joint, order)
    head = _group_heads(model, root, parent_joint, order, semantics)
    links, joints, raw_axes = _assemble(model, order, head, world, _link_pieces(folder, model, notes), semantics,
                                        folder, notes)
    for listed in semantics:
        if listed not in world:
            notes.append(f"{folder / 'semantics.txt'}: link {listed!r} is not in mobility.urdf, ignored")
    _cross_check_mobility(folder / "mobility_v2.json", raw_axes, world, world[links[0].name], notes)

    obj = ArticulatedObject(name, category, tuple(links), tuple(joints), source=str(folder))
    if not any(link.pieces for link in obj.links):
        raise ObjectFormatError(f"{model.path}: no link has any geometry")
    if scale is not None:
        obj = obj.transformed(np.eye(4), scale)
    elif target_diagonal is not None:
        if not obj.diagonal() > 0:
            raise ObjectFormatError(f"{model.path}: all geometry is a single point, cannot rescale")
        obj = obj.transformed(np.eye(4), target_diagonal / obj.diagonal())
    return obj.on_floor(), tuple(notes)


def _assemble(model: UrdfModel, order: list[str], head: dict[str, str], world: dict[str, np.ndarray],
              local_pieces: dict[str, list[Piece]], semantics: dict, folder: Path,
              notes: list[str]) -> tuple[list[Link], list[Joint], dict[str, np.ndarray]]:
    """Links (one per group head, root first) with their members' pieces, the movable joints, and raw world axes."""
    root_head = head[order[0]]
    parent_joint = {j.child: j for j in model.joints}
    links, joints, raw_axes = [], [], {}
    for link_name in [root_head] + [n for n in order if head[n] == n != root_head]:
        label = semantics.get(link_name, ("", ""))[1]
        if not label:
            label = "body"
            notes.append(f"{folder / 'semantics.txt'}: link {link_name!r} not listed, labelled 'body'")
        pieces = []
        for member in (n for n in order if head[n] == link_name):
            relative = np.linalg.inv(world[link_name]) @ world[member]
            prefix = "" if member == link_name else semantics.get(member, ("", member))[1] + "/"
            pieces += [dataclasses.replace(p, pose=relative @ p.pose, name=prefix + p.name)
                       for p in local_pieces[member]]
        links.append(Link(link_name, world[link_name], tuple(pieces), label))
        urdf_joint = parent_joint.get(link_name)
        if urdf_joint is not None and link_name != root_head:
            joint, raw_axes[link_name] = _world_joint(urdf_joint, head[urdf_joint.parent], world[link_name],
                                                      f"{model.path}: joint {urdf_joint.name!r}", notes)
            joints.append(joint)
        _check_semantic_kind(folder, link_name, urdf_joint, semantics, link_name == root_head, notes)
    return links, joints, raw_axes


def _read_semantics(path: Path, notes: list[str]) -> dict[str, tuple[str, str]]:
    """semantics.txt -> {link_name: (joint_kind, label)}; a label with spaces is joined with '_'."""
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except FileNotFoundError:
        raise ObjectFormatError(f"{path}: file not found") from None
    except OSError as exc:
        raise ObjectFormatError(f"{path}: cannot read ({exc.strerror or exc})") from None
    entries: dict[str, tuple[str, str]] = {}
    for line_no, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts or parts[0].startswith("#"):
            continue
        if len(parts) < 3:
            raise ObjectFormatError(f"{path}: line {line_no}: expected 'link_name joint_kind label', got {line!r}")
        if parts[0] in entries:
            notes.append(f"{path}: line {line_no}: link {parts[0]!r} listed again, first entry kept")
            continue
        entries[parts[0]] = (parts[1], "_".join(parts[2:]))
    return entries


def _read_meta(folder: Path, notes: list[str]) -> tuple[str, str]:
    path = folder / "meta.json"
    if not path.exists():
        notes.append(f"{path}: not found, name from the folder, category 'unknown'")
        return folder.name, "unknown"
    try:
        meta = json.loads(path.read_text(encoding="utf-8", errors="replace"))
    except json.JSONDecodeError as exc:
        raise ObjectFormatError(f"{path}: malformed JSON at line {exc.lineno}: {exc.msg}") from None
    if not isinstance(meta, dict):
        raise ObjectFormatError(f"{path}: expected a JSON object, got {type(meta).__name__}")
    name = str(meta.get("anno_id") or folder.name)
    model_cat = meta.get("model_cat")
    if not isinstance(model_cat, str) or not model_cat.strip():
        notes.append(f"{path}: no model_cat, category 'unknown'")
        return name, "unknown"
    return name, canonical_category(model_cat)


def _kinematic_tree(model: UrdfModel) -> tuple[str, dict[str, UrdfJoint], list[str]]:
    """(root link, {child: joint}, links parents-first in document order); refuses dangling names, forests, cycles."""
    names = [link.name for link in model.links]
    if not names:
        raise ObjectFormatError(f"{model.path}: no <link>")
    parent_joint: dict[str, UrdfJoint] = {}
    children: dict[str, list[str]] = {n: [] for n in names}
    for joint in model.joints:
        for end in (joint.parent, joint.child):
            if end not in children:
                raise ObjectFormatError(f"{model.path}: joint {joint.name!r}: link {end!r} is not defined")
        if joint.child in parent_joint:
            raise ObjectFormatError(f"{model.path}: joint {joint.name!r}: link {joint.child!r} already has parent "
                                    f"joint {parent_joint[joint.child].name!r}")
        parent_joint[joint.child] = joint
        children[joint.parent].append(joint.child)
    roots = [n for n in names if n not in parent_joint]
    if len(roots) != 1:
        raise ObjectFormatError(f"{model.path}: expected one root link, found {roots or 'none (cycle)'}")
    position = {name: i for i, name in enumerate(names)}
    order, frontier = [], [(position[roots[0]], roots[0])]
    while frontier:  # parents before children, otherwise in document order
        _, name = heapq.heappop(frontier)
        order.append(name)
        for child in children[name]:
            heapq.heappush(frontier, (position[child], child))
    if len(order) != len(names):
        stray = sorted(set(names) - set(order))
        raise ObjectFormatError(f"{model.path}: links {stray} are not connected to the root (cycle)")
    return roots[0], parent_joint, order


def _world_poses(root: str, parent_joint: dict[str, UrdfJoint], order: list[str]) -> dict[str, np.ndarray]:
    world = {root: np.eye(4)}
    for name in order[1:]:
        joint = parent_joint[name]
        world[name] = world[joint.parent] @ joint.origin
    return world


def _group_heads(model: UrdfModel, root: str, parent_joint: dict[str, UrdfJoint], order: list[str],
                 semantics: dict) -> dict[str, str]:
    """Each link -> the link it is merged into (itself unless its parent joint is fixed)."""
    head: dict[str, str] = {}
    for name in order:
        joint = parent_joint.get(name)
        head[name] = name if joint is None or joint.type != "fixed" else head[joint.parent]
    root_link = model.link(root)
    root_head = root
    if not (root_link.visuals or root_link.collisions) and root not in semantics:
        fixed = [j.child for j in model.joints if j.parent == root and j.type == "fixed"]
        root_head = fixed[0] if fixed else root
    return {name: (root_head if h == root else h) for name, h in head.items()}


def _world_joint(urdf_joint: UrdfJoint, parent: str, child_pose: np.ndarray, where: str,
                 notes: list[str]) -> tuple[Joint, np.ndarray]:
    """The joint in the world frame at rest, oriented so that opening increases the value; also the raw axis."""
    axis = child_pose[:3, :3] @ urdf_joint.axis
    raw_axis = axis.copy()
    kind = "prismatic" if urdf_joint.type == "prismatic" else "revolute"
    lower, upper = urdf_joint.lower, urdf_joint.upper
    if lower is not None and upper is not None:
        if abs(upper) < abs(lower):
            axis, lower, upper = -axis, -upper, -lower
            notes.append(f"{where}: opens toward negative values, axis and range flipped to [{lower:.6g}, {upper:.6g}]")
        elif lower < 0 < upper:
            notes.append(f"{where}: range [{lower:.6g}, {upper:.6g}] straddles the rest pose 0")
    extra = {k: v for k, v in (("damping", urdf_joint.damping), ("friction", urdf_joint.friction)) if v is not None}
    joint = Joint(urdf_joint.name, kind, parent, urdf_joint.child, axis, child_pose[:3, 3].copy(), lower, upper,
                  **extra)
    return joint, raw_axis


def _check_semantic_kind(folder: Path, link: str, joint: UrdfJoint | None, semantics: dict, is_root: bool,
                         notes: list[str]) -> None:
    kind = semantics.get(link, ("", ""))[0]
    expected = _SEMANTIC_KINDS.get(kind)
    actual = "fixed" if (joint is None or is_root) else joint.type
    if (expected is not None and actual not in expected) or (expected is None and kind and actual != "fixed"):
        notes.append(f"{folder / 'semantics.txt'}: link {link!r} marked {kind!r} but its joint is {actual}")


def _link_pieces(folder: Path, model: UrdfModel, notes: list[str]) -> dict[str, list[Piece]]:
    """Each URDF link's pieces in its own frame: collisions (else visuals), de-duplicated, meshes loaded."""
    cache: dict[Path, TriangleMesh] = {}
    pieces = {}
    for link in model.links:
        where = f"{model.path}: link {link.name!r}"
        visual_by_key = {g.key(): g for g in link.visuals}
        geometry = list({g.key(): g for g in (link.collisions or link.visuals)}.values())
        if link.collisions:
            unused = set(visual_by_key) - {g.key() for g in geometry}
            if unused:
                notes.append(f"{where}: {len(unused)} visual piece(s) without a collision twin not used")
        loaded, empties = [], []
        for g in geometry:
            twin = visual_by_key.get(g.key(), g)
            g = dataclasses.replace(g, name=g.name or twin.name, rgba=g.rgba or twin.rgba)
            piece = _piece(folder, g, link.name, cache, where)
            if piece is None:
                empties.append(g)
            else:
                loaded.append(piece)
        for g in empties:
            path = _mesh_path(folder, g.filename, where)
            if not loaded:
                raise ObjectFormatError(f"{path}: link {link.name!r}: mesh has no faces and the link has no other "
                                        "geometry")
            notes.append(f"{path}: link {link.name!r}: mesh has no faces, piece skipped")
        pieces[link.name] = loaded
    return pieces


def _piece(folder: Path, g: UrdfGeometry, link: str, cache: dict[Path, TriangleMesh], where: str) -> Piece | None:
    """A Piece in the link frame, or None for an empty mesh."""
    rgba = g.rgba if g.rgba is not None else Piece.rgba
    name = g.name or (Path(g.filename).stem if g.filename else g.kind)
    if g.kind != "mesh":
        return Piece(g.kind, g.pose, size=g.size, name=name, rgba=rgba)
    path = _mesh_path(folder, g.filename, where)
    if path not in cache:
        cache[path] = _read_mesh(path, link)
    mesh = cache[path]
    if mesh.empty:
        return None
    vertices = mesh.vertices * np.asarray(g.mesh_scale)
    faces = mesh.faces if np.prod(np.sign(g.mesh_scale)) > 0 else mesh.faces[:, ::-1].copy()  # mirrored: keep winding
    return Piece("mesh", g.pose, vertices=vertices, faces=faces, name=name, source=g.filename, rgba=rgba)


def _mesh_path(folder: Path, filename: str, where: str) -> Path:
    """The mesh file's resolved path; refuses URIs and anything outside the object folder."""
    filename = filename.replace("\\", "/")  # Windows-style separators occur in exported URDFs
    if filename.startswith("file://"):
        filename = filename[len("file://"):]
    elif "://" in filename:
        raise ObjectFormatError(f"{where}: mesh {filename!r}: URI schemes are not supported")
    full = Path(filename) if Path(filename).is_absolute() else folder / filename
    resolved = full.resolve()
    if not resolved.is_relative_to(folder.resolve()):
        raise ObjectFormatError(f"{where}: mesh {filename!r} lies outside the object folder {folder}")
    return resolved


def _read_mesh(path: Path, link: str) -> TriangleMesh:
    if not path.is_file():
        raise ObjectFormatError(f"{path}: link {link!r}: mesh file not found")
    try:
        if path.suffix.lower() == ".obj":
            return read_obj(path)
        if path.suffix.lower() in (".stl", ".ply"):
            return _read_with_trimesh(path)
    except MeshFormatError as exc:
        raise ObjectFormatError(f"{path}: link {link!r}: {exc.detail}") from None
    raise ObjectFormatError(f"{path}: link {link!r}: unsupported mesh format {path.suffix!r} (.obj, .stl, .ply)")


def _read_with_trimesh(path: Path) -> TriangleMesh:
    import trimesh

    try:
        mesh = trimesh.load(path, force="mesh", process=False)
        return TriangleMesh(np.asarray(mesh.vertices, np.float64).reshape(-1, 3),
                            np.asarray(mesh.faces, np.int64).reshape(-1, 3))
    except Exception as exc:  # trimesh's parsers raise anything on bad bytes
        raise MeshFormatError(f"cannot parse mesh ({type(exc).__name__}: {exc})", path) from None


def _cross_check_mobility(path: Path, raw_axes: dict[str, np.ndarray], world: dict[str, np.ndarray],
                          object_frame: np.ndarray, notes: list[str]) -> None:
    """Compare mobility_v2.json's joint axes (object frame) with the URDF's; disagreements become notes."""
    if not path.exists():
        return
    try:
        entries = json.loads(path.read_text(encoding="utf-8", errors="replace"))
        for entry in entries:
            link = str(entry.get("link_name") or f"link_{entry.get('id')}")
            axis_data = (entry.get("jointData") or {}).get("axis")
            if link not in raw_axes or not axis_data or entry.get("joint") not in _SEMANTIC_KINDS:
                continue
            direction = object_frame[:3, :3] @ np.asarray(axis_data["direction"], dtype=np.float64)
            direction /= np.linalg.norm(direction)
            cosine = float(direction @ raw_axes[link])
            if cosine < math.cos(math.radians(1.0)):
                notes.append(f"{path}: link {link!r}: axis differs from mobility.urdf (cosine {cosine:.4f})")
            if entry["joint"] == "hinge":
                point = object_frame[:3, :3] @ np.asarray(axis_data["origin"], dtype=np.float64) + object_frame[:3, 3]
                offset = point - world[link][:3, 3]
                distance = float(np.linalg.norm(offset - (offset @ raw_axes[link]) * raw_axes[link]))
                if distance > 1e-3:
                    notes.append(f"{path}: link {link!r}: hinge origin {distance:.4g} off the mobility.urdf axis")
    except (TypeError, ValueError, KeyError, AttributeError) as exc:
        notes.append(f"{path}: not cross-checked ({type(exc).__name__}: {exc})")
