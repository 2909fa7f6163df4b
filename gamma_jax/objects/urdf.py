"""Safe URDF parsing into plain frozen records: links with geometry pieces, joints with origins, axes and limits.

Only what articulated furniture needs is read: <link> with <visual>/<collision> (origin, mesh / box / sphere /
cylinder, visual material colour) and <joint> (type, parent, child, origin, axis, limit, dynamics). Files with a
DOCTYPE or ENTITY declaration are refused before parsing (no entity expansion, no external references), so the
standard library's ElementTree is safe to use. Every problem raises ObjectFormatError naming the file and element.
kinematic_tree checks the link tree; resolve_mesh_file finds the file a <mesh filename> means.

Liberal where real files are messy. Read as meant, silently: a byte-order mark, UTF-16, blank lines before the
XML declaration, joint types in any case, the axis and limit of a fixed joint or the limit of a continuous one
(ignored, even if garbage). Repaired with a note: a missing <axis> (URDF default 1 0 0), `None` axis components
(seen in PartNet-Mobility 103252), non-unit axes, a <limit> with only effort/velocity (unlimited) or with one
bound missing (URDF default 0), limits in the wrong order (swapped), infinite or huge limits (>= 1e6) and
revolute ranges of a full turn or more (unlimited). NaN or non-numeric values are errors.
"""

from __future__ import annotations

import dataclasses
import heapq
import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from gamma_jax.objects.types import pose_from, rpy_matrix

JOINT_TYPES = ("revolute", "continuous", "prismatic", "fixed")
HUGE_LIMIT = 1e6  # a bound this large (or infinite) stands for "no limit"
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
    if data[:2] in (b"\xff\xfe", b"\xfe\xff"):  # UTF-16 with a byte-order mark: expat reads it
        data = data.decode("utf-16").encode("utf-8").replace(b'encoding="UTF-16"', b'encoding="UTF-8"', 1)
        data = data.replace(b"encoding='UTF-16'", b"encoding='UTF-8'", 1)
    if b"\x00" in data:
        raise ObjectFormatError(f"{path}: not a UTF-8 XML file (NUL bytes)")
    body = data[3:] if data.startswith(b"\xef\xbb\xbf") else data
    late = re.match(rb"(\s+)<\?xml[^>]*\?>", body)
    if late:  # a declaration after blank lines is an XML error; drop it, keeping the line numbers
        data = late.group(1) + body[late.end():]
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
    """Read a URDF file into a UrdfModel; the tree is checked by kinematic_tree."""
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
    kind = (element.get("type") or "").strip().lower()
    if kind in UNSUPPORTED_JOINT_TYPES:
        raise ObjectFormatError(f"{where}: unsupported joint type {kind!r} (revolute, continuous, prismatic, fixed)")
    if kind not in JOINT_TYPES:
        raise ObjectFormatError(f"{where}: unknown joint type {element.get('type')!r} (revolute, continuous, "
                                "prismatic, fixed)")
    ends = {}
    for end in ("parent", "child"):
        tag = element.find(end)
        if tag is None or not (tag.get("link") or "").strip():
            raise ObjectFormatError(f"{where}: no <{end} link=...>")
        ends[end] = tag.get("link").strip()
    if kind == "fixed":  # axis and limits of a fixed joint mean nothing: not read
        axis, (lower, upper) = np.array([1.0, 0.0, 0.0]), (None, None)
    else:
        axis = _axis(element.find("axis"), where, notes)
        lower, upper = _limits(element, kind, where, notes)
    damping, friction = _dynamics(element, where, notes)
    if element.find("mimic") is not None:
        notes.append(f"{where}: <mimic> ignored (the joint moves on its own)")
    return UrdfJoint(name, kind, ends["parent"], ends["child"], origin_pose(element, where), axis, lower, upper,
                     damping, friction)


def _axis(axis_tag: ET.Element | None, where: str, notes: list[str]) -> np.ndarray:
    """Unit axis of a movable joint: URDF default 1 0 0 when absent, `None` components read as 0 (both noted)."""
    if axis_tag is None:
        notes.append(f"{where}: no <axis>, URDF default '1 0 0' used")
        return np.array([1.0, 0.0, 0.0])
    text = axis_tag.get("xyz")
    tokens = (text or "").split()
    if "None" in tokens:
        notes.append(f"{where}: axis {text!r}: 'None' read as 0")
        text = " ".join("0" if t == "None" else t for t in tokens)
    axis = np.asarray(floats(text, 3, f"{where} <axis xyz>", (1.0, 0.0, 0.0)), dtype=np.float64)
    if not np.all(np.isfinite(axis)):
        raise ObjectFormatError(f"{where}: axis is not finite: {axis_tag.get('xyz')!r}")
    norm = float(np.linalg.norm(axis))
    if norm < 1e-12:
        raise ObjectFormatError(f"{where}: axis is zero: {axis_tag.get('xyz')!r}")
    if abs(norm - 1.0) > 1e-6:
        notes.append(f"{where}: axis {axis_tag.get('xyz')!r} normalised (length {norm:.6g})")
    return axis / norm


def _limits(element: ET.Element, kind: str, where: str, notes: list[str]) -> tuple[float | None, float | None]:
    """[lower, upper] of a revolute/prismatic joint, or (None, None) for unlimited; repairs are noted (module doc).
    A continuous joint is unlimited whatever its <limit> says."""
    limit = element.find("limit")
    if kind == "continuous":
        return None, None
    if limit is None:
        notes.append(f"{where}: {kind} joint without <limit>, treated as unlimited")
        return None, None
    texts = {side: limit.get(side) for side in ("lower", "upper")}
    if texts["lower"] is None and texts["upper"] is None:
        notes.append(f"{where} <limit>: no lower/upper (only effort/velocity), treated as unlimited")
        return None, None
    bounds = {}
    for side, text in texts.items():
        if text is None:
            notes.append(f"{where} <limit>: no {side}, URDF default 0 used")
        bounds[side] = floats(text, 1, f"{where} <limit {side}>", (0.0,))[0]
    lower, upper = bounds["lower"], bounds["upper"]
    if math.isnan(lower) or math.isnan(upper):
        raise ObjectFormatError(f"{where} <limit>: limits must be numbers, got [{lower}, {upper}]")
    if max(abs(lower), abs(upper)) >= HUGE_LIMIT:
        notes.append(f"{where} <limit>: [{lower:.6g}, {upper:.6g}] is unbounded, treated as unlimited")
        return None, None
    if lower > upper:
        notes.append(f"{where} <limit>: lower {lower:.6g} exceeds upper {upper:.6g}, swapped")
        lower, upper = upper, lower
    if kind == "revolute" and upper - lower >= 2 * math.pi - 1e-9:
        notes.append(f"{where} <limit>: range [{lower:.6g}, {upper:.6g}] is a full turn or more, treated as "
                     "unlimited")
        return None, None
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


def kinematic_tree(model: UrdfModel, notes: list[str]) -> tuple[str, dict[str, UrdfJoint], list[str]]:
    """(root link, {child: joint}, links parents-first in document order).

    Refuses joints to undefined links, a link with two parent joints, cycles and a second root with geometry or
    children; a stray link (no joint, no geometry) is dropped with a note.
    """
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
    if len(roots) > 1:
        stray = [n for n in roots if not children[n] and not (model.link(n).visuals or model.link(n).collisions)]
        if len(stray) < len(roots):
            for name in stray:
                notes.append(f"{model.path}: link {name!r} has no joint and no geometry, dropped")
            roots = [n for n in roots if n not in stray]
    if len(roots) != 1:
        raise ObjectFormatError(f"{model.path}: expected one root link, found {roots or 'none (cycle)'}")
    position = {name: i for i, name in enumerate(names)}
    order, frontier = [], [(position[roots[0]], roots[0])]
    while frontier:  # parents before children, otherwise in document order
        _, name = heapq.heappop(frontier)
        order.append(name)
        for child in children[name]:
            heapq.heappush(frontier, (position[child], child))
    reached = set(order)
    stray_cycle = sorted(n for n in names if n not in reached and n in parent_joint)
    if stray_cycle:
        raise ObjectFormatError(f"{model.path}: links {stray_cycle} are not connected to the root (cycle)")
    return roots[0], parent_joint, order


def resolve_mesh_file(folder: Path, filename: str, where: str, notes: list[str]) -> Path | None:
    """The file a <mesh filename> names inside `folder`, or None when there is none.

    Accepts `./`, `file://` and `package://<package>/` prefixes and Windows separators. A name that is not found
    as written is looked up again ignoring case, then by its base name in textured_objs/ and the folder (noted);
    a name that points outside the folder is refused unless that lookup finds the file inside. Missing files are
    not errors here: PartNet-Mobility URDFs name OBJ files that were never shipped, and SAPIEN skips them.
    """
    name = filename.strip().replace("\\", "/")
    if name.startswith("file://"):
        name = name[len("file://"):]
    elif name.startswith("package://"):
        name = name[len("package://"):].partition("/")[2]  # relative to the package root: the object folder
    elif "://" in name:
        raise ObjectFormatError(f"{where}: mesh {filename!r}: URI schemes are not supported")
    root = folder.resolve()
    full = (Path(name) if Path(name).is_absolute() else folder / name).resolve()
    inside = full.is_relative_to(root)
    if inside and full.is_file():
        return full
    search = ([full.parent] if inside else []) + [root / "textured_objs", root]
    found = _find_ignoring_case(search, Path(name).name)
    if found is not None:
        notes.append(f"{where}: mesh {filename!r} not found as written, {found.relative_to(root).as_posix()!r} "
                     "used")
        return found
    if not inside:
        raise ObjectFormatError(f"{where}: mesh {filename!r} lies outside the object folder {folder}")
    return None


def _find_ignoring_case(folders: list[Path], basename: str) -> Path | None:
    wanted = basename.lower()
    for candidate_folder in folders:
        if not wanted or not candidate_folder.is_dir():
            continue
        for entry in sorted(candidate_folder.iterdir()):
            if entry.name.lower() == wanted and entry.is_file():
                return entry.resolve()
    return None
