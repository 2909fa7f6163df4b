"""Safe URDF parsing into plain frozen records: links with geometry pieces, joints with origins, axes and limits.

Only what articulated furniture needs is read: <link> with <visual>/<collision> (origin, mesh / box / sphere /
cylinder, visual material colour) and <joint> (type, parent, child, origin, axis, limit, dynamics). Files with a
DOCTYPE or ENTITY declaration are refused before parsing (no entity expansion, no external references), so the
standard library's ElementTree is safe to use. Every problem raises ObjectFormatError naming the file and element.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from gamma_jax.objects.types import pose_from, rpy_matrix

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
UNSUPPORTED_JOINT_TYPES = ("floating", "planar")
_DECLARATION = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


class ObjectFormatError(ValueError):
    """An object folder (URDF, meshes, semantics, meta) that cannot be read; the message names file and element."""


@dataclasses.dataclass(frozen=True)
class UrdfGeometry:
    """One <visual> or <collision>: `pose` in the link frame, and a mesh file (with scale) or a primitive size."""

    kind: str  # "mesh" | "box" | "sphere" | "cylinder"
    pose: np.ndarray
    size: tuple[float, ...] = ()
    filename: str = ""
    mesh_scale: tuple[float, float, float] = (1.0, 1.0, 1.0)
    name: str = ""
    rgba: tuple[float, float, float, float] | None = None

    def key(self) -> tuple:
        """Identity for de-duplication: same file (or primitive), same scale, same origin."""
        return (self.kind, self.filename, self.size, self.mesh_scale, np.round(self.pose, 9).tobytes())


@dataclasses.dataclass(frozen=True)
class UrdfLink:
    name: str
    visuals: tuple[UrdfGeometry, ...]
    collisions: tuple[UrdfGeometry, ...]


@dataclasses.dataclass(frozen=True)
class UrdfJoint:
    """`axis` is unit length in the child frame; `lower`/`upper` are None when the URDF gives no <limit>."""

    name: str
    type: str
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray
    lower: float | None
    upper: float | None
    damping: float | None = None
    friction: float | None = None


@dataclasses.dataclass(frozen=True)
class UrdfModel:
    path: str
    name: str
    links: tuple[UrdfLink, ...]
    joints: tuple[UrdfJoint, ...]
    notes: tuple[str, ...] = ()

    def link(self, name: str) -> UrdfLink:
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(name)


def read_xml(path: str | os.PathLike) -> ET.Element:
    """Parse an XML file after refusing DOCTYPE/ENTITY declarations; errors name the file and line."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise ObjectFormatError(f"{path}: file not found") from None
    except OSError as exc:
        raise ObjectFormatError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if b"\x00" in data:
        raise ObjectFormatError(f"{path}: not a UTF-8 XML file (NUL bytes)")
    found = _DECLARATION.search(data)
    if found:
        line = data.count(b"\n", 0, found.start()) + 1
        kind = found.group(1).decode().upper()
        raise ObjectFormatError(f"{path}: line {line}: <!{kind}> declarations are not accepted (unsafe XML)")
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        line, column = exc.position
        reason = str(exc).split(":")[0]
        raise ObjectFormatError(f"{path}: malformed XML at line {line}, column {column}: {reason}") from None


def floats(text: str | None, count: int | tuple[int, ...], where: str, default=None) -> tuple[float, ...]:
    """Parse a whitespace-separated attribute of `count` finite numbers (any of several counts if a tuple)."""
    if text is None:
        if default is None:
            raise ObjectFormatError(f"{where}: missing value")
        return tuple(default)
    counts = (count,) if isinstance(count, int) else count
    try:
        values = tuple(float(t) for t in text.split())
    except ValueError:
        raise ObjectFormatError(f"{where}: {text!r} is not a list of numbers") from None
    if len(values) not in counts:
        raise ObjectFormatError(f"{where}: expected {' or '.join(map(str, counts))} numbers, got {text!r}")
    return values


def origin_pose(element: ET.Element | None, where: str) -> np.ndarray:
    """4x4 pose of an <origin xyz rpy> child of `element` (identity when absent)."""
    origin = None if element is None else element.find("origin")
    if origin is None:
        return np.eye(4)
    xyz = floats(origin.get("xyz"), 3, f"{where} <origin xyz>", (0.0, 0.0, 0.0))
    rpy = floats(origin.get("rpy"), 3, f"{where} <origin rpy>", (0.0, 0.0, 0.0))
    if not all(math.isfinite(v) for v in xyz + rpy):
        raise ObjectFormatError(f"{where} <origin>: values must be finite, got xyz={xyz} rpy={rpy}")
    return pose_from(rpy_matrix(*rpy), xyz)


def parse_urdf(path: str | os.PathLike) -> UrdfModel:
    """Read a URDF file into a UrdfModel; structural checks of the tree are left to the caller."""
    path = Path(path)
    root = read_xml(path)
    if root.tag != "robot":
        raise ObjectFormatError(f"{path}: root element is <{root.tag}>, expected <robot>")
    notes: list[str] = []
    colours = {m.get("name"): _colour(m, f"{path}: material") for m in root.findall("material")}
    links = tuple(_parse_link(el, path, colours) for el in root.findall("link"))
    joints = tuple(_parse_joint(el, path, notes) for el in root.findall("joint"))
    for kind, items in (("link", links), ("joint", joints)):
        seen: set[str] = set()
        for item in items:
            if item.name in seen:
                raise ObjectFormatError(f"{path}: {kind} {item.name!r}: defined twice")
            seen.add(item.name)
    return UrdfModel(str(path), root.get("name", ""), links, joints, tuple(notes))


def _parse_link(element: ET.Element, path: Path, colours: dict) -> UrdfLink:
    name = element.get("name")
    if not name:
        raise ObjectFormatError(f"{path}: <link> without a name")
    where = f"{path}: link {name!r}"
    visuals = tuple(g for v in element.findall("visual") if (g := _parse_geometry(v, where, colours)) is not None)
    collisions = tuple(g for c in element.findall("collision") if (g := _parse_geometry(c, where, colours)) is not None)
    return UrdfLink(name, visuals, collisions)


def _parse_geometry(element: ET.Element, where: str, colours: dict) -> UrdfGeometry | None:
    tag = f"{where} <{element.tag}{' ' + repr(element.get('name')) if element.get('name') else ''}>"
    geometry = element.find("geometry")
    if geometry is None or len(geometry) == 0:
        return None
    shape = geometry[0]
    pose = origin_pose(element, tag)
    common = dict(pose=pose, name=element.get("name", ""), rgba=_material(element, tag, colours))
    if shape.tag == "mesh":
        filename = shape.get("filename")
        if not filename:
            raise ObjectFormatError(f"{tag} <mesh>: no filename")
        scale = floats(shape.get("scale"), (1, 3), f"{tag} <mesh scale>", (1.0, 1.0, 1.0))
        scale = scale * 3 if len(scale) == 1 else scale
        if not all(math.isfinite(s) and s != 0 for s in scale):
            raise ObjectFormatError(f"{tag} <mesh scale>: must be finite and non-zero, got {scale}")
        return UrdfGeometry("mesh", filename=filename, mesh_scale=scale, **common)
    attrs = {"box": (("size", 3),), "sphere": (("radius", 1),), "cylinder": (("radius", 1), ("length", 1))}
    if shape.tag not in attrs:
        raise ObjectFormatError(f"{tag}: unsupported geometry <{shape.tag}> (mesh, box, sphere, cylinder)")
    size: tuple[float, ...] = ()
    for attr, count in attrs[shape.tag]:
        size += floats(shape.get(attr), count, f"{tag} <{shape.tag} {attr}>")
    if not all(math.isfinite(s) and s > 0 for s in size):
        raise ObjectFormatError(f"{tag} <{shape.tag}>: sizes must be positive and finite, got {size}")
    return UrdfGeometry(shape.tag, size=size, **common)


def _material(element: ET.Element, where: str, colours: dict) -> tuple[float, float, float, float] | None:
    material = element.find("material")
    if material is None:
        return None
    if material.find("color") is not None:
        return _colour(material, where)
    return colours.get(material.get("name"))


def _colour(material: ET.Element, where: str) -> tuple[float, float, float, float] | None:
    colour = material.find("color")
    if colour is None:
        return None
    rgba = floats(colour.get("rgba"), 4, f"{where} <color rgba>", (0.7, 0.7, 0.7, 1.0))
    return tuple(min(1.0, max(0.0, c)) for c in rgba) if all(math.isfinite(c) for c in rgba) else None


def _parse_joint(element: ET.Element, path: Path, notes: list[str]) -> UrdfJoint:
    name = element.get("name")
    if not name:
        raise ObjectFormatError(f"{path}: <joint> without a name")
    where = f"{path}: joint {name!r}"
    kind = element.get("type")
    if kind in UNSUPPORTED_JOINT_TYPES:
        raise ObjectFormatError(f"{where}: unsupported joint type {kind!r} (revolute, continuous, prismatic, fixed)")
    if kind not in JOINT_TYPES:
        raise ObjectFormatError(f"{where}: unknown joint type {kind!r} (revolute, continuous, prismatic, fixed)")
    ends = {}
    for end in ("parent", "child"):
        tag = element.find(end)
        if tag is None or not tag.get("link"):
            raise ObjectFormatError(f"{where}: no <{end} link=...>")
        ends[end] = tag.get("link")
    axis_tag = element.find("axis")
    raw_axis = floats(None if axis_tag is None else axis_tag.get("xyz"), 3, f"{where} <axis xyz>", (1.0, 0.0, 0.0))
    axis = np.asarray(raw_axis, dtype=np.float64)
    norm = float(np.linalg.norm(axis))
    if kind != "fixed":
        if not np.all(np.isfinite(axis)):
            raise ObjectFormatError(f"{where}: axis is not finite: {axis_tag.get('xyz')!r}")
        if norm < 1e-12:
            raise ObjectFormatError(f"{where}: axis is zero: {axis_tag.get('xyz')!r}")
        if abs(norm - 1.0) > 1e-6:
            notes.append(f"{where}: axis {axis_tag.get('xyz')!r} normalised (length {norm:.6g})")
    axis = axis / norm if (np.isfinite(norm) and norm > 1e-12) else np.array([1.0, 0.0, 0.0])
    lower, upper = _limits(element, kind, where, notes)
    damping, friction = _dynamics(element, where, notes)
    if element.find("mimic") is not None:
        notes.append(f"{where}: <mimic> ignored (the joint moves on its own)")
    return UrdfJoint(name, kind, ends["parent"], ends["child"], origin_pose(element, where), axis, lower, upper,
                     damping, friction)


def _limits(element: ET.Element, kind: str, where: str, notes: list[str]) -> tuple[float | None, float | None]:
    """URDF limits (lower/upper default to 0 as in the URDF spec); no <limit> on revolute/prismatic = unlimited."""
    if kind in ("fixed", "continuous"):
        return None, None
    limit = element.find("limit")
    if limit is None:
        notes.append(f"{where}: {kind} joint without <limit>, treated as unlimited")
        return None, None
    lower = floats(limit.get("lower"), 1, f"{where} <limit lower>", (0.0,))[0]
    upper = floats(limit.get("upper"), 1, f"{where} <limit upper>", (0.0,))[0]
    if not (math.isfinite(lower) and math.isfinite(upper)):
        raise ObjectFormatError(f"{where} <limit>: limits must be finite, got [{lower}, {upper}]")
    if lower > upper:
        raise ObjectFormatError(f"{where} <limit>: lower {lower} exceeds upper {upper}")
    if lower == upper:
        notes.append(f"{where} <limit>: empty range [{lower}, {upper}], the part cannot move")
    return lower, upper


def _dynamics(element: ET.Element, where: str, notes: list[str]) -> tuple[float | None, float | None]:
    dynamics = element.find("dynamics")
    if dynamics is None:
        return None, None
    values = []
    for attr in ("damping", "friction"):
        text = dynamics.get(attr)
        value = None if text is None else floats(text, 1, f"{where} <dynamics {attr}>")[0]
        if value is not None and not (math.isfinite(value) and value >= 0):
            notes.append(f"{where} <dynamics {attr}>: {text!r} ignored (must be finite and >= 0)")
            value = None
        values.append(value)
    return values[0], values[1]
