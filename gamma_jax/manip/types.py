"""Pytrees of the manipulation stage: a joint estimate psi, a planned grasp-point trajectory, a refit's result.

All are `flax.struct.dataclass`es of arrays, so they pass through `jit`, `vmap` and `lax.scan`; a batch is the same
type with a leading axis on every field (`stack`, `unstack`). Lengths are in the units of the points given (metres
for procedural objects), joint values in radians (revolute) or lengths (prismatic).
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from gamma_jax.types import JointType

__all__ = ["JointEstimate", "Plan", "RefitResult", "stack", "unstack"]


def _vector3(name: str, value, *, nonzero: bool = False) -> np.ndarray:
    """`value` as a finite float32 (3,) host array; ValueError naming `name` otherwise."""
    array = np.asarray(value, np.float64)
    if array.shape != (3,):
        raise ValueError(f"JointEstimate.{name} must have shape (3,), got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"JointEstimate.{name} has NaN or infinite entries: {array.tolist()}")
    if nonzero and np.linalg.norm(array) <= 1e-9:
        raise ValueError(f"JointEstimate.{name} is the zero vector")
    return array.astype(np.float32)


@struct.dataclass
class JointEstimate:
    """psi = (type, axis u, origin q) of one joint; oriented so that increasing the joint value opens the part.

    `joint_type` is a `JointType` code (int32 scalar); `axis` a unit (3,); `origin` a point on the axis (revolute;
    ignored by a prismatic joint's motion).
    """

    joint_type: jax.Array  # () int32
    axis: jax.Array  # (3,) unit
    origin: jax.Array  # (3,)

    @classmethod
    def create(cls, joint_type: JointType | int | str, axis, origin) -> "JointEstimate":
        """A validated estimate from host values: the type parsed (`JointType.parse`), the axis normalised."""
        code = JointType.parse(joint_type)
        axis = _vector3("axis", axis, nonzero=True)
        return cls(joint_type=jnp.asarray(int(code), jnp.int32), axis=jnp.asarray(axis / np.linalg.norm(axis)),
                   origin=jnp.asarray(_vector3("origin", origin)))

    @classmethod
    def from_part(cls, part) -> "JointEstimate":
        """From anything with `joint_type`, `axis`, `origin` (an inference `PartEstimate`, an object `Joint`)."""
        return cls.create(part.joint_type, part.axis, part.origin)


@struct.dataclass
class Plan:
    """A planned grasp-point trajectory of L steps under `joint` (the psi it was planned with).

    Step l (0-based) is the joint at `displacements[l]` (absolute joint values, the last one the goal): the grasp
    point at `points[l]` and the hand at `rotations[l]` (world-from-hand; turned with a revolute part, unchanged for
    a prismatic one). The start pose itself is not a step: step 0 is the first waypoint to execute.
    """

    joint: JointEstimate
    points: jax.Array  # (L, 3)
    rotations: jax.Array  # (L, 3, 3)
    displacements: jax.Array  # (L,)

    @property
    def num_steps(self) -> int:
        return int(self.points.shape[-2])


@struct.dataclass
class RefitResult:
    """The refit of one trial: the new psi and what decided it.

    `loss` is the paper's Hungarian-matched mean distance (units of the points) of the kept fit, `initial_loss` that
    of the psi given; `loss_prior_type` / `loss_other_type` the final losses fitted with the given type and with the
    other moving type (inf when not tried or not possible); `switched` whether the type changed; `moved` whether the
    recorded points moved enough to refit at all (False: psi returned unchanged); `accepted` whether the refit was
    kept (moved, and it passed the held-out check when that is on; False: psi returned unchanged); `start` the
    fitted start of the grasp point's path; `loss_history` the loss of the given type's fit at each optimiser step.
    """

    joint: JointEstimate
    start: jax.Array  # (3,)
    loss: jax.Array  # ()
    initial_loss: jax.Array  # ()
    loss_prior_type: jax.Array  # ()
    loss_other_type: jax.Array  # ()
    switched: jax.Array  # () bool
    moved: jax.Array  # () bool
    accepted: jax.Array  # () bool
    loss_history: jax.Array  # (steps,)


def stack(trees: Sequence) -> object:
    """One batched pytree (leading axis) from a sequence of pytrees of the same structure."""
    if not trees:
        raise ValueError("stack needs at least one pytree")
    return jax.tree.map(lambda *leaves: jnp.stack(leaves), *trees)


def unstack(tree) -> list:
    """The list of pytrees along the leading axis of a batched pytree."""
    size = jax.tree.leaves(tree)[0].shape[0]
    return [jax.tree.map(lambda leaf, i=i: leaf[i], tree) for i in range(size)]
