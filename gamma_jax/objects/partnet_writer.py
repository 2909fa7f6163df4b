"""Write an ArticulatedObject as a PartNet-Mobility folder that load_partnet reads back to the same object.

Layout, as in the real dataset: mobility.urdf (an empty world link "base", a root fixed joint with
rpy="1.5708 0 -1.5708", every link frame expressed in the Y-up object frame), textured_objs/original-<k>.obj for
mesh pieces (box / sphere / cylinder pieces stay URDF primitives), semantics.txt ("link kind label" with kind
hinge / slider / heavy / static), meta.json (model_cat, anno_id) and mobility_v2.json (jointData in the object
frame, hinge limits in degrees). Each URDF link frame sits on its joint's axis (joint.origin) with the object
frame's orientation, so link poses may differ after a round trip while geometry and joints are preserved.
Links without a joint are written as fixed to the root. Unlimited revolute joints become `continuous`; a
prismatic joint with a missing limit is written without <limit> (read back as unlimited). Piece colours go into
the visuals' <material>. The folder is assembled under a temporary name beside the target and renamed into place,
so a failure never leaves a complete-looking half folder. The object is written at its current pose and scale;
the reader puts it back on the floor.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import uuid
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from gamma_jax.objects.obj_io import obj_text
from gamma_jax.objects.types import PARTNET_ROOT_RPY, ArticulatedObject, Joint, Piece, matrix_rpy, pose_from, rpy_matrix
from gamma_jax.types import MOVING_TYPES, JointType

__all__ = ["model_cat_for", "write_partnet"]

_MODEL_CATS = {"cabinet": "StorageFurniture", "washing_machine": "WashingMachine"}
_PRIMITIVE_ATTRS = {"box": ("size",), "sphere": ("radius",), "cylinder": ("radius", "length")}


def model_cat_for(category: str) -> str:
    """Our category -> PartNet-Mobility model_cat: cabinet -> StorageFurniture, microwave -> Microwave."""
    return _MODEL_CATS.get(category, "".join(word.capitalize() for word in category.split("_")))


def write_partnet(obj: ArticulatedObject, folder: str | os.PathLike, *, model_id: str | None = None) -> Path:
    """Write `obj` as a PartNet-Mobility folder (replacing an existing object folder there) and return its path."""
    _validate(obj)
    model_id = str(model_id if model_id is not None else obj.name)
    folder = Path(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    staging = folder.parent / f".{folder.name}.partial-{uuid.uuid4().hex[:12]}"
    staging.mkdir()
    try:
        _write_into(obj, staging, model_id)
        _move_into_place(staging, folder)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return folder


def _write_into(obj: ArticulatedObject, out: Path, model_id: str) -> None:
    (out / "textured_objs").mkdir()
    frames, parents = _link_frames(obj)
    robot, parts = _urdf(obj, model_id, frames, parents, out)
    ET.indent(robot, space="\t")
    (out / "mobility.urdf").write_bytes(ET.tostring(robot, encoding="utf-8", xml_declaration=True) + b"\n")
    semantics = "".join(f"{link.name} {_semantic_kind(obj, link.name)} {link.label}\n" for link in obj.links)
    (out / "semantics.txt").write_text(semantics, encoding="utf-8")
    meta = {"model_id": model_id, "anno_id": model_id, "model_cat": model_cat_for(obj.category), "version": "2",
            "source": "gamma_jax"}
    (out / "meta.json").write_text(json.dumps(meta, indent=1) + "\n", encoding="utf-8")
    entries = _mobility_entries(obj, parents, parts)
    (out / "mobility_v2.json").write_text(json.dumps(entries) + "\n", encoding="utf-8")


def _link_frames(obj: ArticulatedObject) -> tuple[dict[str, np.ndarray], dict[str, str | None]]:
    """Each link's URDF frame in the world (object-frame orientation, origin on its joint axis) and URDF parent."""
    object_frame = pose_from(rpy_matrix(*PARTNET_ROOT_RPY))
    frames, parents = {}, {}
    for link in obj.links:
        joint = obj.joint_of(link.name)
        frames[link.name] = object_frame if joint is None else pose_from(object_frame[:3, :3], joint.origin)
        is_root = link.name == obj.root.name
        parents[link.name] = None if is_root else (obj.root.name if joint is None else joint.parent)
    return frames, parents


def _urdf(obj: ArticulatedObject, model_id: str, frames: dict, parents: dict,
          out: Path) -> tuple[ET.Element, dict[str, list[str]]]:
    """The <robot> element (mesh pieces written to out/textured_objs on the way) and each link's piece names."""
    world_link = _unique("base", {link.name for link in obj.links})
    robot = ET.Element("robot", name=f"partnet_{model_id}")
    ET.SubElement(robot, "link", name=world_link)
    mesh_count = piece_count = 0
    parts: dict[str, list[str]] = {}
    for link in obj.links:
        element = ET.SubElement(robot, "link", name=link.name)
        to_frame = np.linalg.inv(frames[link.name]) @ link.pose
        parts[link.name] = []
        for index, piece in enumerate(link.pieces):
            name = piece.name or f"{link.name}-{index}"
            filename = ""
            if piece.kind == "mesh":
                filename = f"textured_objs/original-{mesh_count}.obj"
                mesh_count += 1
                comment = f"gamma_jax piece {name!r} of link {link.name!r}"
                (out / filename).write_text(obj_text(piece.vertices, piece.faces, comment), encoding="utf-8")
            _add_piece(element, piece, to_frame @ piece.pose, name, filename, f"material_{piece_count}")
            parts[link.name].append(name)
            piece_count += 1
    joint_names = {j.name for j in obj.joints}
    root_frame = frames[obj.root.name]
    _add_joint(robot, _unique("joint_root", joint_names), "fixed", world_link, obj.root.name, root_frame, None)
    for link in obj.links[1:]:
        joint = obj.joint_of(link.name)
        relative = np.linalg.inv(frames[parents[link.name]]) @ frames[link.name]
        if joint is None:
            _add_joint(robot, _unique(f"fixed_{link.name}", joint_names), "fixed", parents[link.name], link.name,
                       relative, None)
        else:
            kind = "continuous" if joint.type == JointType.REVOLUTE and not joint.limited else joint.type.label
            _add_joint(robot, joint.name, kind, joint.parent, link.name, relative, joint)
    return robot, parts


def _mobility_entries(obj: ArticulatedObject, parents: dict, parts: dict[str, list[str]]) -> list[dict]:
    """mobility_v2.json: one entry per link (id = index in obj.links), joint data in the Y-up object frame."""
    to_object = rpy_matrix(*PARTNET_ROOT_RPY).T
    index_of = {link.name: i for i, link in enumerate(obj.links)}
    entries, part_id = [], 0
    for link in obj.links:
        joint = obj.joint_of(link.name)
        parent = parents[link.name]
        entry_parts = [{"id": part_id + k, "name": name, "children": []} for k, name in enumerate(parts[link.name])]
        part_id += len(entry_parts)
        entries.append({"id": index_of[link.name], "parent": -1 if parent is None else index_of[parent],
                        "joint": _semantic_kind(obj, link.name), "name": link.label, "link_name": link.name,
                        "parts": entry_parts, "jointData": {} if joint is None else _joint_data(joint, to_object)})
    return entries


def _add_piece(link: ET.Element, piece: Piece, pose: np.ndarray, name: str, filename: str, material: str) -> None:
    for tag in ("visual", "collision"):
        element = ET.SubElement(link, tag, name=name) if tag == "visual" else ET.SubElement(link, tag)
        ET.SubElement(element, "origin", xyz=_numbers(pose[:3, 3]), rpy=_numbers(matrix_rpy(pose[:3, :3])))
        geometry = ET.SubElement(element, "geometry")
        if piece.kind == "mesh":
            ET.SubElement(geometry, "mesh", filename=filename)
        else:
            sizes = [piece.size] if piece.kind == "box" else [[s] for s in piece.size]
            attrs = dict(zip(_PRIMITIVE_ATTRS[piece.kind], (_numbers(s) for s in sizes)))
            ET.SubElement(geometry, piece.kind, **attrs)
        if tag == "visual":
            ET.SubElement(ET.SubElement(element, "material", name=material), "color", rgba=_numbers(piece.rgba))


def _add_joint(robot: ET.Element, name: str, kind: str, parent: str, child: str, origin: np.ndarray,
               joint: Joint | None) -> None:
    element = ET.SubElement(robot, "joint", name=name, type=kind)
    ET.SubElement(element, "origin", xyz=_numbers(origin[:3, 3]), rpy=_numbers(matrix_rpy(origin[:3, :3])))
    if joint is not None:
        child_rotation = rpy_matrix(*PARTNET_ROOT_RPY)  # every link frame has the object frame's orientation
        axis = child_rotation.T @ (joint.axis / np.linalg.norm(joint.axis))
        ET.SubElement(element, "axis", xyz=_numbers(axis))
    ET.SubElement(element, "parent", link=parent)
    ET.SubElement(element, "child", link=child)
    if joint is not None and kind != "continuous" and joint.limited:
        ET.SubElement(element, "limit", lower=_numbers([joint.lower]), upper=_numbers([joint.upper]))
    if joint is not None:
        ET.SubElement(element, "dynamics", damping=_numbers([joint.damping]), friction=_numbers([joint.friction]))


def _joint_data(joint: Joint, to_object: np.ndarray) -> dict:
    direction = to_object @ (joint.axis / np.linalg.norm(joint.axis))
    axis = {"origin": (to_object @ joint.origin).tolist(), "direction": direction.tolist()}
    if not joint.limited:
        revolute = joint.type == JointType.REVOLUTE
        return {"axis": axis, "limit": {"a": -360.0 if revolute else 0.0, "b": 360.0 if revolute else 0.0,
                                        "noLimit": True}}
    convert = math.degrees if joint.type == JointType.REVOLUTE else float
    return {"axis": axis, "limit": {"a": convert(joint.lower), "b": convert(joint.upper), "noLimit": False}}


def _semantic_kind(obj: ArticulatedObject, link_name: str) -> str:
    if link_name == obj.root.name:
        return "heavy"
    joint = obj.joint_of(link_name)
    return "static" if joint is None else ("hinge" if joint.type == JointType.REVOLUTE else "slider")


def _numbers(values) -> str:
    """Exact decimal text (17 digits); round-off below 1e-14 (e.g. rpy 4e-16) is written as 0."""
    return " ".join(f"{(float(v) if abs(float(v)) > 1e-14 else 0.0):.17g}" for v in values)


def _unique(name: str, taken: set[str]) -> str:
    candidate, k = name, 0
    while candidate in taken:
        k += 1
        candidate = f"{name}_{k}"
    taken.add(candidate)
    return candidate


def _move_into_place(staging: Path, folder: Path) -> None:
    """Rename the finished folder into place; an existing object folder (or empty folder) there is replaced."""
    if not (folder.exists() or folder.is_symlink()):
        staging.rename(folder)
        return
    replaceable = folder.is_dir() and ((folder / "mobility.urdf").exists() or not any(folder.iterdir()))
    if not replaceable:
        raise FileExistsError(f"{folder}: exists and is not an object folder, not replaced")
    old = folder.parent / f".{folder.name}.old-{uuid.uuid4().hex[:12]}"
    folder.rename(old)
    staging.rename(folder)
    shutil.rmtree(old, ignore_errors=True)


def _validate(obj: ArticulatedObject) -> None:
    """Refuse objects the layout cannot express, with a ValueError naming the link or joint."""
    if not obj.links:
        raise ValueError(f"object {obj.name!r} has no links")
    names = [link.name for link in obj.links]
    for link in obj.links:
        if not link.name or any(c.isspace() for c in link.name) or names.count(link.name) > 1:
            raise ValueError(f"link {link.name!r}: names must be unique, non-empty and without whitespace")
        if not link.label or any(c.isspace() for c in link.label):
            raise ValueError(f"link {link.name!r}: label {link.label!r} must be non-empty and without whitespace")
        for piece in link.pieces:
            _validate_piece(link.name, piece)
    children: dict[str, str] = {}
    for joint in obj.joints:
        where = f"joint {joint.name!r}"
        if joint.type not in MOVING_TYPES:
            raise ValueError(f"{where}: type {joint.type.label!r} is not revolute or prismatic")
        if joint.parent not in names or joint.child not in names:
            raise ValueError(f"{where}: links {joint.parent!r} -> {joint.child!r} are not both in the object")
        if joint.child == obj.root.name or joint.child in children:
            raise ValueError(f"{where}: link {joint.child!r} is the root or already has a joint")
        children[joint.child] = joint.parent
        axis, origin = np.asarray(joint.axis, np.float64), np.asarray(joint.origin, np.float64)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) < 1e-12:
            raise ValueError(f"{where}: axis {joint.axis!r} must be a finite non-zero 3-vector")
        if origin.shape != (3,) or not np.all(np.isfinite(origin)):
            raise ValueError(f"{where}: origin {joint.origin!r} must be a finite 3-vector")
        limits = [v for v in (joint.lower, joint.upper) if v is not None]
        if not all(math.isfinite(v) for v in limits) or (joint.limited and joint.lower > joint.upper):
            raise ValueError(f"{where}: limits [{joint.lower}, {joint.upper}] must be finite with lower <= upper")
    for name in names:
        seen = {name}
        while name in children:
            name = children[name]
            if name in seen:
                raise ValueError(f"joints form a cycle through link {name!r}")
            seen.add(name)


def _validate_piece(link: str, piece: Piece) -> None:
    where = f"link {link!r} piece {piece.name!r}"
    if piece.kind == "mesh":
        vertices = np.asarray(piece.vertices) if piece.vertices is not None else np.zeros((0, 3))
        faces = np.asarray(piece.faces) if piece.faces is not None else np.zeros((0, 3))
        if vertices.ndim != 2 or vertices.shape[1] != 3 or faces.ndim != 2 or faces.shape[1] != 3 or not len(faces):
            raise ValueError(f"{where}: a mesh needs (V, 3) vertices and at least one (F, 3) face")
    elif piece.kind in _PRIMITIVE_ATTRS:
        if len(piece.size) != {"box": 3, "sphere": 1, "cylinder": 2}[piece.kind] or min(piece.size) <= 0:
            raise ValueError(f"{where}: {piece.kind} size {piece.size!r} is invalid")
    else:
        raise ValueError(f"{where}: unknown piece kind {piece.kind!r}")
