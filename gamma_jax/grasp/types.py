"""Grasp and push proposals as one typed pytree, with the few operations every consumer needs.

`Proposals` holds K hand poses in the frame of the cloud they were sampled on (the camera frame for rendered clouds).
The hand frame, stored as the columns of `rotation`:
- x, the closing axis: from contact 0 (the sampled, seen contact) toward contact 1 (the far contact);
- y, the lateral axis, `z x x` (right-handed), along the pads' width;
- z, the approach axis, pointing from the hand toward the object (the hand moves along +z to reach the grasp).
`position` is the grasp centre: on the closing line through contact 0, halfway to contact 1 along x; the fingertips
lie `depth` beyond it along +z, the palm's face `finger_length - depth` behind it (see `ProposalConfig`). A push is
the closed hand (width 0) whose fingertips touch `position` (depth 0), approaching along the inward surface normal.
Lengths are in the cloud's units (metres, or PartNet-Mobility's normalised units, where SAPIEN-based work uses a
real-size Franka hand: the hand's dimensions are the same numbers in both).
"""

from __future__ import annotations

import enum
import functools
from typing import Sequence

import jax
import jax.numpy as jnp
from flax import struct


class ProposalKind(enum.IntEnum):
    """What a proposal asks of the hand: close on the part (grasp) or touch it with the closed fingers (push)."""

    GRASP = 0
    PUSH = 1


@struct.dataclass
class Proposals:
    """K proposals (leading axis K everywhere); rows with `valid` False are padding and carry no meaning."""

    position: jax.Array  # (K, 3) grasp centre (push: the touched point)
    rotation: jax.Array  # (K, 3, 3) columns (closing x, lateral y, approach z); cloud-from-hand
    width: jax.Array  # (K,) distance between the contacts along the closing axis (push: 0)
    depth: jax.Array  # (K,) fingertips beyond `position` along the approach axis (push: 0)
    contacts: jax.Array  # (K, 2, 3) contact 0 (seen, sampled) and contact 1 (far side); push: the touched point twice
    contact_index: jax.Array  # (K, 2) int32 indices of the contacts in the cloud the proposals were sampled on
    alignment: jax.Array  # (K, 2) cosines: closing axis vs inward normal at contact 0, vs outward normal at
    #                       contact 1 (push: approach vs inward normal, twice); >= cos(atan(mu)) is antipodal
    kind: jax.Array  # (K,) int32 ProposalKind
    valid: jax.Array  # (K,) bool

    @property
    def num(self) -> int:
        return int(self.position.shape[0])

    @property
    def closing(self) -> jax.Array:
        return self.rotation[..., :, 0]

    @property
    def lateral(self) -> jax.Array:
        return self.rotation[..., :, 1]

    @property
    def approach(self) -> jax.Array:
        return self.rotation[..., :, 2]

    @property
    def fingertip(self) -> jax.Array:
        """(K, 3) midpoint between the two fingertips."""
        return self.position + self.depth[..., None] * self.approach

    def tcp(self, tip_to_tcp: float) -> jax.Array:
        """(K, 3) where a hand whose TCP sits `tip_to_tcp` behind its fingertips must put it (`sim/gripper.py`:
        finger_length - tcp_depth = 0.009 m), so that its fingertips reach `depth` past the grasp centre."""
        return self.position + (self.depth[..., None] - tip_to_tcp) * self.approach


def take(proposals: Proposals, indices: jax.Array) -> Proposals:
    """The proposals at `indices` (any integer shape), in that order."""
    return jax.tree_util.tree_map(lambda x: x[indices], proposals)


def concatenate(parts: Sequence[Proposals]) -> Proposals:
    """All proposals of `parts` along K, in order."""
    if not parts:
        raise ValueError("concatenate needs at least one Proposals")
    return jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs, axis=0), *parts)


def transform(proposals: Proposals, rotation: jax.Array, translation: jax.Array) -> Proposals:
    """Proposals moved by the rigid transform `x -> rotation @ x + translation` (e.g. camera -> world with a
    `Cloud`'s `camera_rotation`, `camera_position`). Widths, depths and the hand frame's meaning are unchanged."""
    rotation = jnp.asarray(rotation, proposals.position.dtype)
    translation = jnp.asarray(translation, proposals.position.dtype)
    if rotation.shape != (3, 3) or translation.shape != (3,):
        raise ValueError(f"transform needs rotation (3, 3) and translation (3,), got {rotation.shape} and "
                         f"{translation.shape}")
    return _transform(proposals, rotation, translation)


@jax.jit
def _transform(proposals: Proposals, rotation, translation) -> Proposals:
    return proposals.replace(
        position=proposals.position @ rotation.T + translation,
        rotation=jnp.einsum("ij,kjl->kil", rotation, proposals.rotation),
        contacts=proposals.contacts @ rotation.T + translation,
    )


def top_k(proposals: Proposals, scores: jax.Array, k: int) -> tuple[Proposals, jax.Array]:
    """The k best valid proposals by `scores` (K,), best first, and their indices into `proposals`.

    Invalid proposals rank below every valid one; when fewer than k are valid the tail keeps `valid` False."""
    scores = jnp.asarray(scores)
    if scores.shape != (proposals.num,):
        raise ValueError(f"top_k needs one score per proposal ({proposals.num},), got {scores.shape}")
    if not 0 < k <= proposals.num:
        raise ValueError(f"top_k needs 0 < k <= {proposals.num}, got k={k}")
    return _top_k(proposals, scores, k)


@functools.partial(jax.jit, static_argnums=2)
def _top_k(proposals: Proposals, scores, k: int):
    ranked = jnp.where(proposals.valid, scores.astype(jnp.float32), -jnp.inf)
    _, indices = jax.lax.top_k(ranked, k)
    return take(proposals, indices), indices


def count_valid(proposals: Proposals, kind: ProposalKind | None = None) -> int:
    """How many proposals are valid (of one kind, if given)."""
    mask = proposals.valid if kind is None else proposals.valid & (proposals.kind == int(kind))
    return int(jnp.sum(mask))
