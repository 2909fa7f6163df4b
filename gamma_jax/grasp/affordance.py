"""The affordance at work: scorer inputs for a part's proposals, scores, and the choice of the grasp or push to use.

Grasps (pull tasks) are ranked by the trained part-aware scorer (`grasp.scorer`). Pushes are ranked by a physics
prior, because the scorer learns from grasp trials only: a push should drive the part along its motion, so a
proposal scores the alignment of its approach with the direction the part moves when pushed (the motion tangent,
reversed for closing) times its lever arm (revolute: distance from the axis, relative to the part's largest; prismatic:
1). `choose` returns the index of the best valid proposal, or a uniformly random valid one (the paper's
"w/o affordance" ablation).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from gamma_jax.data.frames import input_rotation
from gamma_jax.data.normalize import cloud_frame
from gamma_jax.grasp.features import ScorerInputs, motion_tangent
from gamma_jax.types import JointType


def scorer_inputs(points: np.ndarray, outputs, part, proposals, up: np.ndarray, input_frame: str,
                  hand=None, local=None) -> ScorerInputs:
    """ScorerInputs of K proposals on one estimated `part` of a camera-frame cloud (levelled, scale-normalised;
    the local geometry in the hand frame, metres). `hand`: the ProposalConfig the proposals came from (default
    `ProposalConfig()`), for the hand's size and the free-space settings; `local`: their (K, LOCAL_WIDTH) local
    features when already computed (`grasp.batch.grasp_scores_batch` computes a batch's in one call)."""
    from gamma_jax.grasp.local import local_feature
    from gamma_jax.grasp.proposals import ProposalConfig

    hand = hand or ProposalConfig()
    mask = np.zeros(len(points), bool)
    mask[np.asarray(part.point_indices)] = True
    if local is None:
        local = local_feature(jnp.asarray(points, jnp.float32), jnp.ones(len(points), bool), jnp.asarray(mask),
                              jnp.zeros(3), jnp.asarray(proposals.position), jnp.asarray(proposals.rotation),
                              jnp.asarray(proposals.depth), jnp.asarray(proposals.alignment), hand)
    rotation = input_rotation(input_frame, up, ())  # input-from-camera
    centre, scale = (np.asarray(a, np.float64) for a in cloud_frame(points @ rotation.T))
    count = proposals.num

    def level_point(x):
        return (np.asarray(x, np.float64) @ rotation.T - centre) / scale

    part_points = points[part.point_indices]
    tile = lambda v: np.repeat(np.asarray(v, np.float32)[None], count, axis=0)  # noqa: E731
    return ScorerInputs(
        global_feature=tile(outputs.global_feature), part_feature=tile(part.feature),
        joint_type=np.full(count, int(part.joint_type), np.int32),
        axis=tile(rotation @ np.asarray(part.axis, np.float64)), origin=tile(level_point(part.origin)),
        part_centre=tile(level_point(part_points.mean(axis=0))),
        position=level_point(np.asarray(proposals.fingertip)).astype(np.float32),
        rotation=np.einsum("ij,kjl->kil", rotation, np.asarray(proposals.rotation)).astype(np.float32),
        width=np.asarray(proposals.width, np.float32), scale=np.full(count, float(scale), np.float32),
        local=np.asarray(local, np.float32))


def push_prior(proposals, joint_type: int, axis, origin, direction: int, lead_weight: float = 0.0) -> np.ndarray:
    """(K,) push scores in [0, 1]: approach alignment with the part's motion under `direction` times lever arm.

    A prismatic part has no lever arm, so every contact on its front ties; with `lead_weight` w > 0 its score is
    alignment x (1 - w + w x lead), lead in [0, 1] the contact's position against the push (1: the part's leading
    face, farthest upstream). A segment that merged an open drawer with a closed neighbour then pushes the open
    drawer's front, not the closed one (which cannot move in)."""
    if not 0.0 <= lead_weight <= 1.0:
        raise ValueError(f"push_prior: lead_weight must lie in [0, 1], got {lead_weight!r}")
    contact = np.asarray(proposals.position, np.float64)
    approach = np.asarray(proposals.rotation, np.float64)[:, :, 2]
    tangent = np.asarray(motion_tangent(np.full(len(contact), int(joint_type)), np.broadcast_to(axis, contact.shape),
                                        np.broadcast_to(origin, contact.shape), contact), np.float64)
    alignment = np.clip(np.sum(approach * tangent, -1) * np.sign(direction), 0.0, 1.0)
    if int(joint_type) != JointType.REVOLUTE:
        if lead_weight == 0.0 or len(contact) == 0:
            return alignment
        upstream = -np.sign(direction) * (contact @ (np.asarray(axis, np.float64) / np.linalg.norm(axis)))
        lead = (upstream - upstream.min()) / max(float(np.ptp(upstream)), 1e-9)
        return alignment * (1.0 - lead_weight + lead_weight * lead)
    unit = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    arm = contact - np.asarray(origin, np.float64)
    arm = np.linalg.norm(arm - (arm @ unit)[:, None] * unit, axis=1)
    return alignment * arm / max(float(arm.max()), 1e-9)


def grasp_scores(scorer, points, outputs, part, proposals, up, input_frame: str, hand=None) -> np.ndarray:
    """(K,) scorer outputs s in [0, 1] for the proposals; `scorer` = (ScorerConfig, params); `hand` as in
    `scorer_inputs`."""
    from gamma_jax.grasp.scorer import score_jit

    config, params = scorer
    inputs = scorer_inputs(points, outputs, part, proposals, up, input_frame, hand)
    return np.asarray(score_jit(config, params, jax.tree.map(np.asarray, inputs)))


def choose(scores: np.ndarray | None, valid: np.ndarray, rng: np.random.Generator) -> int | None:
    """Index of the highest-scoring valid proposal (uniformly random among the valid ones when `scores` is None);
    None when no proposal is valid."""
    candidates = np.nonzero(np.asarray(valid, bool))[0]
    if candidates.size == 0:
        return None
    if scores is None:
        return int(rng.choice(candidates))
    return int(candidates[np.argmax(np.asarray(scores)[candidates])])
