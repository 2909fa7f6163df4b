"""The scorer's inputs: the paper's three features, built from the modeling stage's outputs and a grasp proposal.

GAMMA scores a grasp by an MLP over `[f_gg, f_ap, f_gp]`:
- `f_gg`, the global geometric feature: the articulation network's backbone max-pool (`NetOutput.global_feature`);
- `f_ap`, the articulation-parameter feature: the part's estimated joint, described *relative to the grasp point*
  (type one-hot, axis, the moment arm from the axis to the grasp point and its length, the grasp point relative to
  the part's centre) plus the part's mean per-point network feature (`PartEstimate.feature`);
- `f_gp`, the grasp-pose feature: the hand's approach and closing axes, its opening, and how they sit against the
  joint's motion at the grasp point (cosines with the axis and with the tangent of the part's motion).
Ours adds a fourth, `f_lg`: the cloud around the pads in the hand's frame (`grasp.local`), what the fingers will
close on; a scorer with `ScorerConfig.local_width = 0` ignores it (the paper's three features).

Frame and units. Everything is expressed in the gravity-levelled cloud frame (the network's input frame, so "up" is
the same for every camera) with lengths divided by the cloud's scale (the authors' normalisation: the cloud's largest
extent), so a 0.5 m microwave and a diagonal-2 PartNet-Mobility one look alike; the opening stays in metres as well,
because the hand's size is absolute.
"""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

from gamma_jax import kinematics
from gamma_jax.grasp.local import LOCAL_WIDTH
from gamma_jax.types import NUM_CLASSES, JointType

ARTICULATION_GEOMETRY_WIDTH = NUM_CLASSES + 3 + 3 + 1 + 3  # one-hot, axis, moment arm, its length, centre offset
POSE_WIDTH = 3 + 3 + 2 + 4  # approach, closing, opening (normalised, metres), four cosines


@flax.struct.dataclass
class ScorerInputs:
    """One batch of (cloud, part, proposal) triples, in the levelled, scale-normalised frame (see module doc).

    Leading axis B everywhere. `rotation` columns are (closing axis, lateral axis, approach axis), the approach
    pointing from the hand toward the object, as `gamma_jax.grasp.types` documents for proposals.
    """

    global_feature: jax.Array  # (B, G)
    part_feature: jax.Array  # (B, F)
    joint_type: jax.Array  # (B,) int, JointType codes
    axis: jax.Array  # (B, 3) unit, oriented (opening = positive joint motion)
    origin: jax.Array  # (B, 3) a point on the axis
    part_centre: jax.Array  # (B, 3) mean of the part's points
    position: jax.Array  # (B, 3) grasp centre
    rotation: jax.Array  # (B, 3, 3) hand orientation
    width: jax.Array  # (B,) opening in metres
    scale: jax.Array  # (B,) the cloud's normalisation scale in metres (lengths above are already divided by it)
    local: jax.Array  # (B, LOCAL_WIDTH) the cloud around the pads in the hand frame, metres (`grasp.local`)


def motion_tangent(joint_type: jax.Array, axis: jax.Array, origin: jax.Array, point: jax.Array) -> jax.Array:
    """Unit direction a point of the part moves in when the joint opens: u x (p - q) for revolute, u for prismatic."""
    axis = kinematics.safe_normalize(axis)
    arm = point - origin
    revolute = kinematics.safe_normalize(jnp.cross(axis, arm))
    return jnp.where((joint_type == JointType.REVOLUTE)[..., None], revolute, axis)


def articulation_feature(inputs: ScorerInputs) -> jax.Array:
    """f_ap's geometric part (B, ARTICULATION_GEOMETRY_WIDTH) followed by the part's mean network feature."""
    axis = kinematics.safe_normalize(inputs.axis)
    arm = inputs.position - inputs.origin
    arm = arm - jnp.sum(arm * axis, -1, keepdims=True) * axis  # perpendicular from the axis line to the grasp
    revolute = (inputs.joint_type == JointType.REVOLUTE)[..., None]
    arm = jnp.where(revolute, arm, 0.0)  # a prismatic joint has no meaningful axis line
    one_hot = jax.nn.one_hot(inputs.joint_type, NUM_CLASSES)
    geometry = jnp.concatenate([one_hot, axis, arm, kinematics.safe_norm(arm)[..., None],
                                inputs.position - inputs.part_centre], axis=-1)
    return jnp.concatenate([geometry, inputs.part_feature], axis=-1)


def pose_feature(inputs: ScorerInputs) -> jax.Array:
    """f_gp's input (B, POSE_WIDTH): approach and closing axes, opening, and their cosines with axis and tangent."""
    closing, approach = inputs.rotation[..., :, 0], inputs.rotation[..., :, 2]
    axis = kinematics.safe_normalize(inputs.axis)
    tangent = motion_tangent(inputs.joint_type, axis, inputs.origin, inputs.position)
    cosines = jnp.stack([jnp.sum(approach * axis, -1), jnp.sum(closing * axis, -1),
                         jnp.sum(approach * tangent, -1), jnp.sum(closing * tangent, -1)], axis=-1)
    opening = jnp.stack([inputs.width / inputs.scale, inputs.width], axis=-1)
    return jnp.concatenate([approach, closing, opening, cosines], axis=-1)


def example_inputs(global_width: int, part_width: int) -> ScorerInputs:
    """One zero row shaped like a network's scorer inputs (for restoring or initialising a scorer)."""
    import numpy as np

    zeros = lambda *shape: np.zeros((1, *shape), np.float32)  # noqa: E731
    return ScorerInputs(global_feature=zeros(global_width), part_feature=zeros(part_width),
                        joint_type=np.ones(1, np.int32), axis=zeros(3), origin=zeros(3), part_centre=zeros(3),
                        position=zeros(3), rotation=zeros(3, 3), width=np.zeros(1, np.float32),
                        scale=np.ones(1, np.float32), local=zeros(LOCAL_WIDTH))


def check_inputs(inputs: ScorerInputs) -> None:
    """Raise ValueError naming the field when shapes disagree or values are not finite (call outside jit)."""
    import numpy as np

    batch = np.shape(inputs.joint_type)
    if len(batch) != 1:
        raise ValueError(f"ScorerInputs.joint_type must have shape (B,), got {batch}")
    expected = {"global_feature": 2, "part_feature": 2, "axis": 2, "origin": 2, "part_centre": 2, "position": 2,
                "rotation": 3, "width": 1, "scale": 1, "local": 2}
    for name, rank in expected.items():
        value = np.asarray(getattr(inputs, name))
        if value.ndim != rank or value.shape[0] != batch[0]:
            raise ValueError(f"ScorerInputs.{name} must have rank {rank} and batch {batch[0]}, got {value.shape}")
        if not np.all(np.isfinite(value)):
            raise ValueError(f"ScorerInputs.{name} has NaN or infinite values")
    if np.any(np.asarray(inputs.scale) <= 0):
        raise ValueError("ScorerInputs.scale must be positive")
