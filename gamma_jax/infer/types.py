"""Result types of articulation inference: one `PartEstimate` per movable part found, grouped in an
`ArticulationEstimate` for one cloud. Host-side numpy (whichever clusterer made them), frozen, JSON round-trippable.

An estimate may be empty (no parts); its `message` then says why (empty cloud, nothing predicted moving, DBSCAN
found no cluster), so a caller never has to catch an exception to learn that a cloud holds no articulation.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np

from gamma_jax.types import JointType


@dataclasses.dataclass(frozen=True, eq=False)
class PartEstimate:
    """One movable part: its joint (type, oriented unit axis, a point on the axis) and the points it owns.

    Lengths are in the units of the cloud given to inference (metres, camera frame). `confidence` in [0, 1] ranks
    parts for average precision (see `gamma_jax.infer.cluster` for its definition); `type_vote` is the fraction of
    the part's points whose predicted class is `joint_type`; `feature` is the mean per-point network feature over
    the part's points (None when no features were given), the articulation feature of the affordance scorer.
    """

    joint_type: JointType
    axis: np.ndarray  # (3,) unit, oriented so that increasing the joint value opens the part
    origin: np.ndarray  # (3,) a point on the axis (revolute); a point on the sliding line (prismatic)
    point_indices: np.ndarray  # (M,) int indices into the cloud
    confidence: float
    type_vote: float
    feature: np.ndarray | None = None  # (F,)

    @property
    def joint_name(self) -> str:
        """'revolute' or 'prismatic' ('static' for a part voted static, which inference never returns)."""
        return JointType(self.joint_type).label

    @property
    def num_points(self) -> int:
        return int(len(self.point_indices))

    def to_dict(self) -> dict:
        return {
            "joint_type": int(self.joint_type),
            "joint_name": self.joint_name,
            "axis": [float(x) for x in self.axis],
            "origin": [float(x) for x in self.origin],
            "point_indices": [int(i) for i in self.point_indices],
            "confidence": float(self.confidence),
            "type_vote": float(self.type_vote),
            "feature": None if self.feature is None else [float(x) for x in self.feature],
        }

    @classmethod
    def from_dict(cls, data: dict) -> "PartEstimate":
        feature = data.get("feature")
        return cls(
            joint_type=JointType.parse(int(data["joint_type"])),
            axis=np.asarray(data["axis"], np.float64),
            origin=np.asarray(data["origin"], np.float64),
            point_indices=np.asarray(data["point_indices"], np.int64),
            confidence=float(data["confidence"]),
            type_vote=float(data["type_vote"]),
            feature=None if feature is None else np.asarray(feature, np.float64),
        )


@dataclasses.dataclass(frozen=True, eq=False)
class ArticulationEstimate:
    """All parts found in one cloud, the per-point class prediction (N,), and a message when nothing was found."""

    parts: tuple[PartEstimate, ...]
    point_class: np.ndarray  # (N,) argmax class per point: 0 static, 1 revolute, 2 prismatic
    message: str = ""

    @property
    def num_points(self) -> int:
        return int(len(self.point_class))

    @property
    def is_empty(self) -> bool:
        return not self.parts

    def instance_labels(self) -> np.ndarray:
        """(N,) predicted part id per point: k + 1 for a point of `parts[k]`, 0 for points in no part."""
        labels = np.zeros(self.num_points, np.int64)
        for k, part in enumerate(self.parts):
            labels[part.point_indices] = k + 1
        return labels

    def part_masks(self) -> np.ndarray:
        """(P, N) bool: mask of each part's points."""
        masks = np.zeros((len(self.parts), self.num_points), bool)
        for k, part in enumerate(self.parts):
            masks[k, part.point_indices] = True
        return masks

    def to_dict(self) -> dict:
        return {
            "parts": [part.to_dict() for part in self.parts],
            "point_class": [int(c) for c in self.point_class],
            "message": self.message,
        }

    @classmethod
    def from_dict(cls, data: dict) -> "ArticulationEstimate":
        return cls(
            parts=tuple(PartEstimate.from_dict(p) for p in data["parts"]),
            point_class=np.asarray(data["point_class"], np.int64),
            message=str(data.get("message", "")),
        )

    def to_json(self, **dumps_kwargs) -> str:
        return json.dumps(self.to_dict(), **dumps_kwargs)

    @classmethod
    def from_json(cls, text: str) -> "ArticulationEstimate":
        return cls.from_dict(json.loads(text))


def empty_estimate(point_class: np.ndarray, message: str) -> ArticulationEstimate:
    """A well-formed estimate with no parts, explaining why in `message`."""
    return ArticulationEstimate(parts=(), point_class=np.asarray(point_class, np.int64).reshape(-1), message=message)
