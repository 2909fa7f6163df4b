"""Geometry and joint building blocks for procedural objects.

Everything is built in world coordinates at rest (metres, Z up, front facing -X) and only turned into link-relative
pieces at the end (`assemble`). Parts are laid out in a `Frame`: a local (u, v, s) basis made of signed world axes,
u pointing into the object (away from the viewer), so a local box is still a world axis-aligned box. Round or bevelled
pieces are convex hull meshes (closed, outward-wound triangles), never cylinders: the ray caster skips those.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import ConvexHull

from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece, pose_from
from gamma_jax.types import JointType

# Materials (rgba). Only the look of the check figures and the MJCF depend on them.
WOOD = (0.72, 0.56, 0.38, 1.0)
WOOD_DARK = (0.45, 0.32, 0.22, 1.0)
PAINT = (0.92, 0.91, 0.88, 1.0)
APPLIANCE = (0.93, 0.93, 0.94, 1.0)
STEEL = (0.70, 0.72, 0.75, 1.0)
METAL = (0.55, 0.56, 0.58, 1.0)
DARK = (0.15, 0.15, 0.17, 1.0)
GLASS = (0.25, 0.32, 0.38, 1.0)
SAFE_GREY = (0.33, 0.35, 0.37, 1.0)

X, Y, Z = np.eye(3)


class GeometryError(ValueError):
    """A procedural piece came out degenerate (zero size, flat hull): a bug in a category generator."""


def box_piece(lo, hi, name: str, rgba=WOOD) -> Piece:
    """World axis-aligned box spanning the corners `lo` and `hi` (any order per axis)."""
    a, b = np.asarray(lo, np.float64), np.asarray(hi, np.float64)
    low, high = np.minimum(a, b), np.maximum(a, b)
    size = high - low
    if np.any(size < 1e-5):
        raise GeometryError(f"box {name!r} is degenerate: size {size.round(6).tolist()}")
    return Piece(kind="box", pose=pose_from(translation=(low + high) / 2), size=tuple(float(s) for s in size),
                 name=name, rgba=rgba)


def hull_piece(points, name: str, rgba=WOOD) -> Piece:
    """Convex hull of world `points` as a closed, outward-wound mesh piece centred on its centroid."""
    pts = np.asarray(points, np.float64)
    try:
        hull = ConvexHull(pts)
    except Exception as error:  # qhull raises its own error type on flat input
        raise GeometryError(f"mesh {name!r}: no 3-D convex hull of {len(pts)} points ({error})") from None
    used = np.unique(hull.simplices)
    remap = -np.ones(len(pts), np.int64)
    remap[used] = np.arange(len(used))
    vertices = pts[used]
    centre = vertices.mean(axis=0)
    faces = remap[hull.simplices]
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normals = np.cross(b - a, c - a)
    inward = np.einsum("ij,ij->i", normals, a - centre) < 0
    faces[inward] = faces[inward][:, ::-1]
    return Piece(kind="mesh", pose=pose_from(translation=centre), vertices=vertices - centre,
                 faces=faces.astype(np.int64), name=name, rgba=rgba)


def regular_polygon(radius: float, sides: int, phase: float = 0.0) -> np.ndarray:
    """(sides, 2) vertices of a regular polygon centred on the origin."""
    angles = phase + np.arange(sides) * 2 * np.pi / sides
    return radius * np.stack([np.cos(angles), np.sin(angles)], axis=1)


@dataclasses.dataclass(frozen=True)
class Frame:
    """A local (u, v, s) layout frame: `origin` plus three signed world axes; u points into the object."""

    origin: tuple[float, float, float]
    u: tuple[float, float, float]
    v: tuple[float, float, float]
    s: tuple[float, float, float]

    def world(self, uvs) -> np.ndarray:
        """Local (..., 3) (u, v, s) coordinates -> world coordinates."""
        local = np.asarray(uvs, np.float64)
        basis = np.array([self.u, self.v, self.s], np.float64)
        return np.asarray(self.origin, np.float64) + local @ basis

    def local(self, xyz) -> np.ndarray:
        """World (..., 3) coordinates -> local (u, v, s)."""
        basis = np.array([self.u, self.v, self.s], np.float64)
        return (np.asarray(xyz, np.float64) - np.asarray(self.origin, np.float64)) @ basis.T

    def box(self, u, v, s, name: str, rgba=WOOD) -> Piece:
        """Box spanning the local ranges u=(u0, u1), v=(v0, v1), s=(s0, s1)."""
        return box_piece(self.world((u[0], v[0], s[0])), self.world((u[1], v[1], s[1])), name, rgba)

    def hull(self, uvs, name: str, rgba=WOOD) -> Piece:
        return hull_piece(self.world(uvs), name, rgba)

    def prism(self, polygon_vs, u, name: str, rgba=WOOD, front_scale: float = 1.0) -> Piece:
        """Convex polygon in the (v, s) plane extruded over u=(u0, u1); the u0 face scaled by `front_scale`
        about the polygon's centroid (a chamfered or domed front when < 1)."""
        poly = np.asarray(polygon_vs, np.float64)
        centre = poly.mean(axis=0)
        front = centre + (poly - centre) * front_scale
        pts = [(u[0], a, b) for a, b in front] + [(u[1], a, b) for a, b in poly]
        return self.hull(pts, name, rgba)


def front_frame(origin=(0.0, 0.0, 0.0)) -> Frame:
    """The object frame itself: u = +X (into the object), v = +Y, s = +Z."""
    return Frame(tuple(float(c) for c in origin), tuple(X), tuple(Y), tuple(Z))


def tapered_leg(centre_xy, side: float, taper: float, height: float, name: str, rgba=WOOD) -> Piece:
    """A square leg from the floor to `height`, `side` wide at the top and `taper` x side at the floor."""
    cx, cy = centre_xy
    pts = [(cx + a * side * k / 2, cy + b * side * k / 2, z) for k, z in ((1.0, height), (taper, 0.0))
           for a in (-1, 1) for b in (-1, 1)]
    return hull_piece(pts, name, rgba)


@dataclasses.dataclass(frozen=True)
class Part:
    """A movable link at rest in world coordinates and the joint that moves it."""

    name: str
    label: str
    pieces: tuple[Piece, ...]
    joint: Joint


def _unit(vector) -> np.ndarray:
    vec = np.asarray(vector, np.float64)
    norm = np.linalg.norm(vec)
    if norm < 1e-12:
        raise GeometryError(f"zero-length direction {vec.tolist()}")
    return vec / norm


def opening_axis(hinge_point, hinge_direction, part_centre, outward) -> np.ndarray:
    """Hinge direction signed so that a positive rotation moves the part's centre along `outward`.

    The sign is that of cross(r, n_out) . d with r from the hinge to the part's centre: the same rule whatever side
    the hinge is on (left/right doors, lids hinged at the back).
    """
    direction = _unit(hinge_direction)
    r = np.asarray(part_centre, np.float64) - np.asarray(hinge_point, np.float64)
    sign = float(np.dot(np.cross(r, _unit(outward)), direction))
    if abs(sign) < 1e-9:
        raise GeometryError("part centre lies on the hinge line: no opening direction")
    return direction * np.sign(sign)


def centroid(pieces) -> np.ndarray:
    """Mean of the pieces' world vertices (box corners, mesh vertices) at rest, weighted per piece."""
    return np.mean([p.world_vertices(np.eye(4)).mean(axis=0) for p in pieces], axis=0)


def revolute_part(name: str, label: str, pieces, hinge_point, hinge_direction, outward, upper: float, *,
                  damping: float, friction: float, parent: str = "body") -> Part:
    """A hinged part (door, lid) whose joint opens it toward `outward` for angles 0..upper."""
    pieces = tuple(pieces)
    axis = opening_axis(hinge_point, hinge_direction, centroid(pieces), outward)
    joint = Joint(name=f"joint_{name}", type=JointType.REVOLUTE, parent=parent, child=name, axis=axis,
                  origin=np.asarray(hinge_point, np.float64), lower=0.0, upper=float(upper),
                  damping=float(damping), friction=float(friction))
    return Part(name, label, pieces, joint)


def prismatic_part(name: str, label: str, pieces, origin, direction, upper: float, *, damping: float,
                   friction: float, parent: str = "body") -> Part:
    """A sliding part (drawer) that opens along `direction` for 0..upper metres."""
    joint = Joint(name=f"joint_{name}", type=JointType.PRISMATIC, parent=parent, child=name, axis=_unit(direction),
                  origin=np.asarray(origin, np.float64), lower=0.0, upper=float(upper),
                  damping=float(damping), friction=float(friction))
    return Part(name, label, tuple(pieces), joint)


def continuous_part(name: str, label: str, pieces, origin, direction, *, parent: str = "body") -> Part:
    """A freely turning part (dial, knob): revolute without limits, static for evaluation."""
    joint = Joint(name=f"joint_{name}", type=JointType.REVOLUTE, parent=parent, child=name, axis=_unit(direction),
                  origin=np.asarray(origin, np.float64), lower=None, upper=None, damping=0.02, friction=0.01)
    return Part(name, label, tuple(pieces), joint)


def _relative(piece: Piece, link_origin: np.ndarray) -> Piece:
    pose = piece.pose.copy()
    pose[:3, 3] -= link_origin
    return dataclasses.replace(piece, pose=pose)


def assemble(name: str, category: str, body_pieces, parts, source: str = "procedural") -> ArticulatedObject:
    """Body link plus one link per part (frame at its joint origin, world orientation), put on the floor."""
    parts = tuple(parts)
    links = [Link(name="body", pose=np.eye(4), pieces=tuple(body_pieces), label="body")]
    for part in parts:
        origin = np.asarray(part.joint.origin, np.float64)
        links.append(Link(name=part.name, pose=pose_from(translation=origin),
                          pieces=tuple(_relative(p, origin) for p in part.pieces), label=part.label))
    obj = ArticulatedObject(name=name, category=category, links=tuple(links),
                            joints=tuple(p.joint for p in parts), source=source)
    return obj.on_floor()
