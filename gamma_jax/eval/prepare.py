"""Preparing manipulation trials: render -> estimate -> the manipulated part -> proposals -> scores -> the chosen grasp
or push, for every drawn trial of one object as a batch.

Each stage runs once for the whole batch where it batches: one renderer call (`data.generate.render_samples`, each
trial's camera from its own key), one network call, one device clustering call with `InferConfig.clusterer` "jax",
one sampler program for every trial's proposals, normals included, with `ProposalConfig.device_batch` (the gpu
preset; cloud by cloud with host normals otherwise, the CPU's faster way: `grasp.batch.propose_clouds`) and one
scorer program for every pull trial's grasps (`grasp.batch.grasp_scores_batch`); each batch is padded to
`manip.batching.padded_size` rows, so that objects with different trial counts share a few compiled shapes. The host
does the rest: the clustering (with the default clusterers), each trial's part choice, the push prior and the
choice. Trial for trial this is what preparing one trial alone gives (`prepare_trial_details` is a batch of one).
"""

from __future__ import annotations

import dataclasses

import jax
import numpy as np

from gamma_jax.grasp import affordance
from gamma_jax.grasp.batch import grasp_scores_batch, propose_clouds
from gamma_jax.grasp.proposals import ProposalError, resolve_part_mask
from gamma_jax.grasp.types import ProposalKind, take
from gamma_jax.manip.batching import padded_size
from gamma_jax.manip.execute import tip_offset
from gamma_jax.manip.tasks import Task
from gamma_jax.sim.gripper import GripperScene
from gamma_jax.types import JointType


@dataclasses.dataclass(frozen=True)
class PreparedTrial:
    """One trial as `prepare_trial_details` left it: the record (`prepare_trial`'s dict) and what led to it, for
    figures (`gamma_jax.demo`). Fields past `record` are None where the trial failed before reaching them."""

    record: dict
    arrays: dict | None = None  # render_scene's arrays of the trial's one cloud (camera frame, labels, pose)
    estimate: object = None  # the ArticulationEstimate of that cloud
    part: object = None  # the PartEstimate manipulated (the oracle's true part for variant "oracle")
    proposals: object = None  # every proposal on it (grasp.types.Proposals)
    scores: np.ndarray | None = None  # (K,) their scores (None: the random "no-affordance" choice)
    index: int | None = None  # the chosen proposal


@dataclasses.dataclass
class _Trial:
    """A trial on its way through the stages; `done` is set once it failed or was chosen."""

    task: Task
    setup: object
    key: jax.Array
    rng: np.random.Generator
    arrays: dict
    outputs: object
    gscene: GripperScene
    record: dict = dataclasses.field(default_factory=dict)
    estimate: object = None
    part: object = None
    proposals: object = None
    scores: np.ndarray | None = None
    done: PreparedTrial | None = None

    @property
    def points(self) -> np.ndarray:
        return np.asarray(self.arrays["points"][0], np.float32)

    def fail(self, failure: str) -> None:
        self.done = PreparedTrial({**self.record, "failure": failure}, self.arrays, self.estimate, self.part,
                                  self.proposals, self.scores)


def _to_world(rotation_wc, position_w, point=None, vector=None):
    """A camera-frame point (or vector) in the world frame of a world-from-camera pose."""
    if point is not None:
        return np.asarray(point, np.float64) @ rotation_wc.T + position_w
    return np.asarray(vector, np.float64) @ rotation_wc.T


def prepare_trial(task: Task, setup, gscene: GripperScene, predictor, scorer, render_config, key, variant: str,
                  config, rng: np.random.Generator, infer_config=None) -> dict:
    """Render, estimate, propose and choose for one drawn trial: everything `execute` needs, or a failure reason.
    `config`: the ManipBenchConfig."""
    return prepare_trial_details(task, setup, gscene, predictor, scorer, render_config, key, variant, config, rng,
                                 infer_config).record


def prepare_trial_details(task: Task, setup, gscene: GripperScene, predictor, scorer, render_config, key,
                          variant: str, config, rng: np.random.Generator, infer_config=None,
                          stage_fn=None) -> PreparedTrial:
    """`prepare_trial` keeping the cloud, the estimate, the proposals and their scores beside the record.
    `stage_fn(name)`, when given, is called as each stage begins: "render", "estimate", "proposals", "scores"."""
    return prepare_trials([(task, setup, key, rng)], gscene, predictor, scorer, render_config, variant, config,
                          infer_config, stage_fn)[0]


def prepare_trials(trials, gscene: GripperScene, predictor, scorer, render_config, variant: str, config,
                   infer_config=None, stage_fn=None) -> list[PreparedTrial]:
    """`prepare_trial_details` for many drawn trials of one object, each stage batched (module docstring):
    `trials` holds (task, setup, key, rng) tuples; `stage_fn` is called once as each stage begins."""
    return prepare_groups([(trials, gscene)], predictor, scorer, render_config, variant, config, infer_config,
                          stage_fn)[0]


def prepare_groups(groups, predictor, scorer, render_config, variant: str, config, infer_config=None,
                   stage_fn=None) -> list[list[PreparedTrial]]:
    """`prepare_trials` for several objects at once: `groups` holds (trials, gscene) pairs. Each object's clouds are
    rendered in one call of its own scene; from the network on, every stage runs once over all the objects' trials
    (their clouds have the render's point count), so that a group of objects costs one network call, one sampler
    program and one scorer program. Returns each object's PreparedTrials, in order."""
    from gamma_jax.data.generate import render_samples, view_keys

    stage = stage_fn or (lambda name: None)
    stage("render")
    staged, sizes = [], []
    for trials, gscene in groups:
        sizes.append(len(trials))
        if not trials:
            continue
        keys = jax.numpy.concatenate([view_keys(key, 1) for _, _, key, _ in trials])
        rendered = render_samples(gscene.scene, keys, np.stack([setup.object_qpos for _, setup, _, _ in trials]),
                                  render_config)
        staged += [_Trial(task, setup, key, rng, {name: value[i:i + 1] for name, value in rendered.items()}, None,
                          gscene) for i, (task, setup, key, rng) in enumerate(trials)]
    stage("estimate")
    if staged:
        _estimate(staged, predictor, infer_config, variant, config)
    stage("proposals")
    _propose(staged, config)
    stage("scores")
    _score(staged, scorer, predictor.net_config.input_frame, variant, config)
    for trial in staged:
        if trial.done is None:
            _choose_proposal(trial, config)
    done, first = [], 0
    for size in sizes:
        done.append([trial.done for trial in staged[first:first + size]])
        first += size
    return done


def _estimate(staged: list[_Trial], predictor, infer_config, variant: str, config) -> None:
    """The network on every trial's cloud in one call (padded to `padded_size`), the clustering (one device call with
    the "jax" clusterer), and each trial's part."""
    count, size = len(staged), padded_size(len(staged))
    points = np.stack([trial.points for trial in staged])
    ups = np.stack([np.asarray(trial.arrays["camera_rotation"][0], np.float64)[2] for trial in staged])
    pad = lambda x: np.concatenate([x, np.repeat(x[-1:], size - count, axis=0)])  # noqa: E731
    outputs = predictor(pad(points), up=pad(ups))
    estimates = [None] * count
    if infer_config is not None and infer_config.clusterer == "jax":  # the batch's clustering in one device call
        from gamma_jax.infer import estimate_batch

        estimates = estimate_batch(pad(points), outputs, config=infer_config)[:count]
    for i, (trial, estimate) in enumerate(zip(staged, estimates)):
        trial.outputs = jax.tree.map(lambda value, i=i: value[i], outputs)
        _choose_part(trial, variant, config, infer_config, estimate)


def _choose_part(trial: _Trial, variant: str, config, infer_config, estimate) -> None:
    """The estimated part that overlaps the trial's target part most (the true part for "oracle"), or its failure."""
    from gamma_jax.eval.metrics import iou_matrix
    from gamma_jax.infer import InferConfig, estimate_articulation
    from gamma_jax.infer.estimate import PartEstimate

    arrays, setup, task = trial.arrays, trial.setup, trial.task
    rotation_wc, position_w = arrays["camera_rotation"][0], arrays["camera_position"][0]
    true_axis, true_origin = arrays["part_axis_world"][0][setup.part], arrays["part_origin_world"][0][setup.part]
    trial.record = {"task": task.name, "part": setup.part, "delta": setup.delta, "start": setup.start,
                    "goal": setup.goal, "true_axis": true_axis, "true_origin": true_origin}
    target = np.asarray(arrays["instance"][0]) == setup.part + 1
    if target.sum() < 20:
        return trial.fail("target part not visible")
    trial.estimate = estimate if estimate is not None else estimate_articulation(
        trial.points, trial.outputs, config=infer_config or InferConfig())
    if variant == "oracle":
        trial.part = PartEstimate(joint_type=int(task.joint_type), axis=rotation_wc.T @ true_axis,
                                  origin=rotation_wc.T @ (true_origin - position_w),
                                  point_indices=np.nonzero(target)[0], confidence=1.0, type_vote=1.0,
                                  feature=np.asarray(trial.outputs.point_features)[target].mean(axis=0))
        return None
    if trial.estimate.is_empty:
        return trial.fail(f"no part estimated ({trial.estimate.message})")
    iou = iou_matrix(trial.estimate.part_masks(), target[None])[:, 0]
    best = int(np.argmax(iou))
    if iou[best] < config.min_iou:
        return trial.fail(f"no estimated part overlaps the target (best IoU {iou[best]:.2f})")
    trial.part = trial.estimate.parts[best]
    return None


def _propose(staged: list[_Trial], config) -> None:
    """Every pending trial's proposals on its part (`grasp.batch.propose_clouds`: one device program for the batch
    with `ProposalConfig.device_batch`, else cloud by cloud)."""
    pending, masks = [], []
    for trial in staged:
        if trial.done is not None:
            continue
        try:
            masks.append(resolve_part_mask(len(trial.points), trial.part.point_indices))
        except ProposalError as error:
            trial.fail(f"no proposals ({error})")
            continue
        pending.append(trial)
    if not pending:
        return
    proposals = propose_clouds([trial.key for trial in pending], np.stack([trial.points for trial in pending]),
                               np.stack(masks), config.proposal, padded_size(len(pending)))
    for trial, rows in zip(pending, proposals):
        trial.proposals = rows


def _score(staged: list[_Trial], scorer, input_frame: str, variant: str, config) -> None:
    """Scores of every pending trial's proposals: the trained scorer for grasps (one program for the batch), the
    push prior for pushes, none for "no-affordance" (its choice is random) or a missing scorer."""
    pending = [trial for trial in staged if trial.done is None]
    if variant == "no-affordance":
        return
    for trial in pending:
        if not trial.task.needs_grasp:
            part = trial.part
            trial.scores = affordance.push_prior(trial.proposals, part.joint_type, part.axis, part.origin,
                                                 trial.task.direction, config.push_lead_weight)
    grasps = [trial for trial in pending if trial.task.needs_grasp]
    if scorer is None or not grasps:
        return
    scores = grasp_scores_batch(scorer, np.stack([trial.points for trial in grasps]),
                                [trial.outputs for trial in grasps], [trial.part for trial in grasps],
                                [trial.proposals for trial in grasps],
                                np.stack([trial.arrays["camera_rotation"][0][2] for trial in grasps]), input_frame,
                                config.proposal, padded_size(len(grasps)))
    for trial, rows in zip(grasps, scores):
        trial.scores = rows


def approaches_from_behind(rotation, position, camera_position) -> bool:
    """Whether a hand at `rotation` (its approach the third column) moving onto `position` travels toward the camera:
    a push onto the seen surface's hidden side (world frame)."""
    approach = np.asarray(rotation, np.float64)[:, 2]
    return float(approach @ (np.asarray(camera_position, np.float64) - np.asarray(position, np.float64))) > 0.0


def _choose_proposal(trial: _Trial, config) -> None:
    """The best valid proposal of the task's kind (a random one without scores), as the hand pose `execute` takes."""
    task, part, proposals, scores = trial.task, trial.part, trial.proposals, trial.scores
    kind = ProposalKind.GRASP if task.needs_grasp else ProposalKind.PUSH
    valid = np.asarray(proposals.valid) & (np.asarray(proposals.kind) == kind)
    index = affordance.choose(scores, valid, trial.rng)
    if index is None:
        return trial.fail("no valid proposal")
    arrays, points = trial.arrays, trial.points
    rotation_wc, position_w = arrays["camera_rotation"][0], arrays["camera_position"][0]
    chosen = take(proposals, np.array([index]))
    # the true part under the chosen contact's cloud point (-1: the body): another part means the estimate merged it
    contact_part = int(np.asarray(arrays["instance"][0])[int(np.asarray(chosen.contact_index)[0, 0])]) - 1
    rotation = rotation_wc @ np.asarray(chosen.rotation[0], np.float64)
    if task.needs_grasp:
        tip = _to_world(rotation_wc, position_w, point=np.asarray(chosen.fingertip[0]))
        position = tip - tip_offset(trial.gscene) * rotation[:, 2]
    else:
        position = _to_world(rotation_wc, position_w, point=np.asarray(chosen.position[0]))
    goal = task.direction * trial.setup.delta
    if int(part.joint_type) != int(task.joint_type):  # carry Delta across the type mismatch through a lever arm
        part_points = _to_world(rotation_wc, position_w, point=points[part.point_indices])
        lever = float(np.max(np.linalg.norm(part_points - position, axis=1)))
        goal = goal * lever if int(part.joint_type) == JointType.PRISMATIC else goal / max(lever, 1e-3)
    record = {**trial.record, "failure": "", "object_qpos": trial.setup.object_qpos,
              "joint_type": int(part.joint_type), "axis": _to_world(rotation_wc, position_w, vector=part.axis),
              "origin": _to_world(rotation_wc, position_w, point=part.origin), "position": position,
              "rotation": rotation, "width": float(chosen.width[0]), "push": not task.needs_grasp, "goal_psi": goal,
              "contact_part": contact_part,
              "back_push": bool(not task.needs_grasp and approaches_from_behind(rotation, position, position_w)),
              "score": None if scores is None else float(np.asarray(scores)[index])}
    trial.done = PreparedTrial(record, arrays, trial.estimate, part, proposals, scores, index)
    return None
