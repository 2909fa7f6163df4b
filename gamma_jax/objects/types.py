"""The articulated-object model every stage reads: links made of geometry pieces, joints with oriented axes.

Conventions (see DESIGN.md): world Z up, floor at z = 0, the object's front faces -X. All poses are 4x4 homogeneous
matrices. A link's `pose` is its frame in the world at the rest configuration (every joint value 0); a piece's `pose`
is relative to its link. A joint's `axis` and `origin` are in the world frame at rest, and the axis is oriented so
that increasing the joint value opens the part (`lower` is the closed state, usually 0).
"""

from __future__ import annotations

import dataclasses
import math
import re
from typing import Literal

import numpy as np

from gamma_jax.types import JointType

PieceKind = Literal["box", "mesh", "sphere", "cylinder"]

# Semantic labels whose links are the articulated parts GAMMA models and evaluates. Everything else (knobs,
# buttons, wheels, trays, shelves) may still move in simulation but counts as static for labels and metrics.
MOVABLE_PART_LABELS = ("door", "drawer", "lid")

_NOT_A_PART = ("frame", "body", "handle", "knob", "button", "base", "hinge")

# meta.json `model_cat` -> our category names.
CATEGORY_ALIASES = {"storage_furniture": "cabinet", "storagefurniture": "cabinet", "washingmachine": "washing_machine"}
TRAINING_CATEGORIES = ("cabinet", "door", "microwave", "refrigerator")
UNSEEN_CATEGORIES = ("safe", "washing_machine", "table")
ALL_CATEGORIES = TRAINING_CATEGORIES + UNSEEN_CATEGORIES


def canonical_category(model_cat: str) -> str:
    """Map a PartNet-Mobility `model_cat` (e.g. StorageFurniture) to our category name (e.g. cabinet)."""
    snake = re.sub(r"(?<=[a-z0-9])(?=[A-Z])", "_", model_cat.strip()).lower()
    key = re.sub(r"[\s\-]+", "_", snake)
    return CATEGORY_ALIASES.get(key, key)


def movable_label_family(label: str) -> str | None:
    """'rotation_door' -> 'door', 'drawer' -> 'drawer', 'knob' -> None: the evaluated family of a semantic label."""
    tokens = label.lower().replace("-", "_").replace(" ", "_").split("_")
    if any(token in _NOT_A_PART for token in tokens):  # door_frame, drawer_handle, lid_knob: static or sub-parts
        return None
    for family in MOVABLE_PART_LABELS:
        if family in tokens:
            return family
    return None


@dataclasses.dataclass(frozen=True)
class Piece:
    """One geometry piece of a link: a primitive or a triangle mesh, placed by `pose` in the link frame.

    box: `size` = full extents (x, y, z). sphere: `size` = (radius,). cylinder: `size` = (radius, length), axis z.
    mesh: `vertices` (V, 3) float64 and `faces` (F, 3) int64 in the piece frame; `source` names the file it came from.
    """

    kind: PieceKind
    pose: np.ndarray
    size: tuple[float, ...] = ()
    vertices: np.ndarray | None = None
    faces: np.ndarray | None = None
    name: str = ""
    source: str = ""
    rgba: tuple[float, float, float, float] = (0.7, 0.7, 0.7, 1.0)

    def world_vertices(self, link_pose: np.ndarray) -> np.ndarray:
        """Vertices of the piece (box corners for primitives) in the world at rest."""
        local = self.local_vertices()
        tf = link_pose @ self.pose
        return local @ tf[:3, :3].T + tf[:3, 3]

    def local_vertices(self) -> np.ndarray:
        if self.kind == "mesh":
            return np.asarray(self.vertices, dtype=np.float64)
        if self.kind == "box":
            half = np.asarray(self.size, dtype=np.float64) / 2.0
            corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], np.float64)
            return corners * half
        if self.kind == "sphere":
            r = float(self.size[0])
            return np.array([[sx, sy, sz] for sx in (-r, r) for sy in (-r, r) for sz in (-r, r)], np.float64)
        r, length = float(self.size[0]), float(self.size[1])
        return np.array([[sx, sy, sz] for sx in (-r, r) for sy in (-r, r) for sz in (-length / 2, length / 2)])


@dataclasses.dataclass(frozen=True)
class Link:
    """A rigid part. `label` is its semantic label (door, drawer, lid, body, handle, knob, ...)."""

    name: str
    pose: np.ndarray
    pieces: tuple[Piece, ...] = ()
    label: str = "body"


@dataclasses.dataclass(frozen=True)
class Joint:
    """A revolute or prismatic joint between two links, in the world frame at rest.

    `type` is a JointType (a name or code is parsed, `JointType.parse`). `lower`/`upper` are None for unlimited (URDF `continuous`) joints. `damping` (N s/m or N m s/rad) and
    `friction` (dry friction loss) make parts behave like furniture in simulation.
    """

    name: str
    type: JointType
    parent: str
    child: str
    axis: np.ndarray
    origin: np.ndarray
    lower: float | None = 0.0
    upper: float | None = None
    damping: float = 1.0
    friction: float = 0.05

    def __post_init__(self):
        try:
            object.__setattr__(self, "type", JointType.parse(self.type))
        except ValueError as error:
            raise ValueError(f"joint {self.name!r}: {error}") from None

    @property
    def limited(self) -> bool:
        return self.lower is not None and self.upper is not None

    @property
    def start_value(self) -> float:
        """The in-range value nearest the rest pose 0: 0 unless the range excludes it (PartNet has e.g. [0.2, 1.0]),
        then the nearer limit. A converted model starts there (MJCF `ref`, so qpos0 lies inside the range)."""
        return float(min(max(0.0, self.lower), self.upper)) if self.limited else 0.0

    def motion(self, value: float) -> np.ndarray:
        """4x4 world motion of the child link from rest at joint `value`: a turn about, or slide along, the axis."""
        axis = np.asarray(self.axis, dtype=np.float64) / np.linalg.norm(self.axis)
        motion = np.eye(4)
        if self.type == JointType.PRISMATIC:
            motion[:3, 3] = value * axis
            return motion
        k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
        motion[:3, :3] = np.eye(3) + math.sin(value) * k + (1 - math.cos(value)) * (k @ k)
        motion[:3, 3] = self.origin - motion[:3, :3] @ np.asarray(self.origin, dtype=np.float64)
        return motion


@dataclasses.dataclass(frozen=True)
class ArticulatedObject:
    """Links (the first is the root, fixed to the world) and the movable joints between them."""

    name: str
    category: str
    links: tuple[Link, ...]
    joints: tuple[Joint, ...]
    source: str = ""
    scale: float = 1.0

    def link(self, name: str) -> Link:
        for link in self.links:
            if link.name == name:
                return link
        raise KeyError(f"object {self.name!r} has no link {name!r}")

    def joint_of(self, child: str) -> Joint | None:
        for joint in self.joints:
            if joint.child == child:
                return joint
        return None

    @property
    def root(self) -> Link:
        return self.links[0]

    def movable_parts(self) -> tuple[Joint, ...]:
        """Joints GAMMA models: revolute/prismatic joints whose child is a door, drawer or lid."""
        return tuple(j for j in self.joints if movable_label_family(self.link(j.child).label) is not None)

    def bounds(self) -> np.ndarray:
        """(2, 3) axis-aligned bounding box of every piece at rest, in the world."""
        points = [p.world_vertices(link.pose) for link in self.links for p in link.pieces]
        if not points:
            raise ValueError(f"object {self.name!r} has no geometry")
        stacked = np.concatenate(points, axis=0)
        return np.stack([stacked.min(axis=0), stacked.max(axis=0)])

    def diagonal(self) -> float:
        lo, hi = self.bounds()
        return float(np.linalg.norm(hi - lo))

    def transformed(self, transform: np.ndarray, scale: float = 1.0) -> ArticulatedObject:
        """The same object under a rigid `transform` applied after a uniform `scale` about the world origin."""
        if not (math.isfinite(scale) and scale > 0):
            raise ValueError(f"scale must be a positive finite number, got {scale!r}")
        scaled = np.diag([scale, scale, scale, 1.0])
        full = transform @ scaled

        def move_pose(pose: np.ndarray) -> np.ndarray:
            out = full @ pose
            out[:3, :3] = transform[:3, :3] @ pose[:3, :3]
            return out

        def scale_piece(piece: Piece) -> Piece:
            pose = piece.pose.copy()
            pose[:3, 3] *= scale
            if piece.kind == "mesh":
                return dataclasses.replace(piece, pose=pose, vertices=piece.vertices * scale)
            return dataclasses.replace(piece, pose=pose, size=tuple(float(s) * scale for s in piece.size))

        links = tuple(
            dataclasses.replace(l, pose=move_pose(l.pose), pieces=tuple(scale_piece(p) for p in l.pieces))
            for l in self.links
        )
        joints = []
        for j in self.joints:
            prismatic = j.type == JointType.PRISMATIC
            joints.append(
                dataclasses.replace(
                    j,
                    axis=transform[:3, :3] @ j.axis,
                    origin=full[:3, :3] @ j.origin + full[:3, 3],
                    lower=None if j.lower is None else (j.lower * scale if prismatic else j.lower),
                    upper=None if j.upper is None else (j.upper * scale if prismatic else j.upper),
                )
            )
        return dataclasses.replace(self, links=links, joints=tuple(joints), scale=self.scale * scale)

    def on_floor(self) -> ArticulatedObject:
        """Translate so the bounding box is centred on x = y = 0 and its bottom sits at z = 0."""
        lo, hi = self.bounds()
        shift = np.eye(4)
        shift[:3, 3] = [-(lo[0] + hi[0]) / 2, -(lo[1] + hi[1]) / 2, -lo[2]]
        return self.transformed(shift)


def pose_from(rotation: np.ndarray | None = None, translation=(0.0, 0.0, 0.0)) -> np.ndarray:
    """A 4x4 pose from a 3x3 rotation (identity if None) and a translation."""
    pose = np.eye(4)
    if rotation is not None:
        pose[:3, :3] = rotation
    pose[:3, 3] = np.asarray(translation, dtype=np.float64)
    return pose


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: R = Rz(yaw) @ Ry(pitch) @ Rx(roll)."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch), math.cos(yaw),
                              math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def matrix_rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """Inverse of `rpy_matrix` (any of the equivalent triples at gimbal lock)."""
    r = np.asarray(rotation, dtype=np.float64)
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1 - 1e-9:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    return roll, pitch, yaw


# PartNet-Mobility root joint: Y-up files stand Z-up and face -X after this rotation.
PARTNET_ROOT_RPY = (math.pi / 2, 0.0, -math.pi / 2)
