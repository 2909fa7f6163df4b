"""The project's one vocabulary of joint types: a leaf module every stage imports, importing nothing of ours.

`JointType` codes are the segmentation classes of the network (0 static, 1 revolute, 2 prismatic), the codes the
kinematics functions take, and the `joint_type` fields of every result. Text forms (URDF's `revolute`, `prismatic`,
`continuous`) and MuJoCo's `mjtJoint` are converted here and nowhere else.
"""

from __future__ import annotations

import enum

__all__ = ["JointType", "NUM_CLASSES", "MOVING_TYPES"]


class JointType(enum.IntEnum):
    """A part's joint type, equal to its segmentation class."""

    STATIC = 0
    REVOLUTE = 1
    PRISMATIC = 2

    @classmethod
    def parse(cls, value: "JointType | int | str") -> "JointType":
        """A JointType from itself, its code, or its name ('revolute', 'PRISMATIC'; URDF 'continuous' is revolute).

        Raises ValueError naming the value when it is none of those.
        """
        if isinstance(value, JointType):
            return value
        if isinstance(value, str):
            name = value.strip().lower()
            if name == "continuous":
                return cls.REVOLUTE
            try:
                return cls[name.upper()]
            except KeyError:
                raise ValueError(f"unknown joint type {value!r}: expected one of "
                                 f"{[t.name.lower() for t in cls]} (or 'continuous')") from None
        try:
            return cls(int(value))
        except (ValueError, TypeError):
            raise ValueError(f"unknown joint type code {value!r}: expected one of {[int(t) for t in cls]}") from None

    @classmethod
    def from_mujoco(cls, mj_type: int) -> "JointType":
        """The JointType of a MuJoCo joint type (`mjtJoint`): hinge -> REVOLUTE, slide -> PRISMATIC."""
        import mujoco

        if int(mj_type) == int(mujoco.mjtJoint.mjJNT_HINGE):
            return cls.REVOLUTE
        if int(mj_type) == int(mujoco.mjtJoint.mjJNT_SLIDE):
            return cls.PRISMATIC
        raise ValueError(f"MuJoCo joint type {int(mj_type)} is neither a hinge nor a slide")

    def to_mujoco(self) -> "int":
        """MuJoCo's `mjtJoint` for this type (STATIC has none)."""
        import mujoco

        if self is JointType.REVOLUTE:
            return mujoco.mjtJoint.mjJNT_HINGE
        if self is JointType.PRISMATIC:
            return mujoco.mjtJoint.mjJNT_SLIDE
        raise ValueError("a static part has no MuJoCo joint")

    @property
    def label(self) -> str:
        """The lower-case name: 'static', 'revolute', 'prismatic' (URDF's spelling for the moving types)."""
        return self.name.lower()


NUM_CLASSES = len(JointType)
MOVING_TYPES = (JointType.REVOLUTE, JointType.PRISMATIC)
