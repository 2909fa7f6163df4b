"""Affordance labels from simulated grasp trials, one resumable shard per training object.

For each object of a split (training objects only: the labels teach the scorer): draw joint states, render
labelled partial clouds (`data.generate.render_scene`), run the shipped articulation network and the clustering
(the scorer sees the modeling stage's estimates, as at test time), match each estimated part to a true part
(IoU >= `min_iou`), sample grasp proposals on the estimated part (`grasp.proposals.propose`), move them into the
world frame and simulate each (`grasp.trials.run_trials`: grasp + a pull along the true joint). A shard stores the
scorer inputs (`ScorerInputs` fields, prefixed `x_`) and the labels; `load_labels` concatenates shards.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import time
from pathlib import Path

import jax
import numpy as np

from gamma_jax.grasp.affordance import scorer_inputs
from gamma_jax.grasp.features import ScorerInputs
from gamma_jax.grasp.proposals import ProposalConfig, ProposalError, propose
from gamma_jax.grasp.trials import PoseJitter, TrialConfig, commanded_displacement, jitter_poses, run_trials
from gamma_jax.grasp.types import ProposalKind, take
from gamma_jax.sim.gripper import GripperConfig, GripperScene
from gamma_jax.types import JointType

FIELDS = tuple(f.name for f in dataclasses.fields(ScorerInputs))


@dataclasses.dataclass(frozen=True)
class GraspDataConfig:
    """How many states, views and proposals an object gets, and the pieces of the trial."""

    states: int = 2
    views: int = 2
    proposals_per_part: int = 24
    min_part_points: int = 100
    min_iou: float = 0.5
    seed: int = 0
    trial: TrialConfig = TrialConfig()
    proposal: ProposalConfig = ProposalConfig()
    gripper: GripperConfig = GripperConfig.cpu()

    def __post_init__(self):
        for name in ("states", "views", "proposals_per_part"):
            if getattr(self, name) < 1:
                raise ValueError(f"GraspDataConfig.{name} must be >= 1, got {getattr(self, name)}")

    @classmethod
    def cpu(cls) -> "GraspDataConfig":
        return cls()

    @classmethod
    def gpu(cls) -> "GraspDataConfig":
        return cls(states=4, views=3, proposals_per_part=64, gripper=GripperConfig.gpu())


def part_states(gscene: GripperScene, rng: np.random.Generator, count: int, headroom: np.ndarray) -> np.ndarray:
    """(count, nq) states: each movable part uniform in [lower, upper - headroom] (room for the pull), the hand
    and every other joint at qpos0."""
    model, scene = gscene.model, gscene.scene
    states = np.tile(model.qpos0, (count, 1))
    adr = model.jnt_qposadr[scene.part_joints]
    low, high = scene.state_low[adr], np.maximum(scene.state_high[adr] - headroom, scene.state_low[adr])
    states[:, adr] = rng.uniform(low, high, size=(count, len(adr)))
    return states


def to_world(points_c: np.ndarray, rotation_wc: np.ndarray, position_w: np.ndarray) -> np.ndarray:
    return points_c @ rotation_wc.T + position_w


def label_object(gscene: GripperScene, engine, predictor, render_config, seed: int, diagonal: float,
                 config: GraspDataConfig, *, infer_config=None, examples: list | None = None,
                 jitter: PoseJitter | None = None) -> dict[str, np.ndarray]:
    """Every trial of one object: {x_<ScorerInputs field>: ..., success, held, moved, displacement, palm_occlusion,
    part, cloud, true_type, contact_part (the true part under each proposal's first contact point, -1: the body;
    another part than `part` means the estimate merged it), contact_vote_ratio (how far the contact point's predicted
    centroid p + o lies from its segment's median vote, over the segment points' median such distance: large on the
    minority half of a merged segment)}.

    `seed` decides the states, cameras and proposals (with `config.seed`). When `examples` is a list, the first
    simulated (cloud, part)'s geometry is appended to it (points, the simulated proposals in trial order, the part
    mask, the camera pose) for figures. With `jitter`, every trial is run again `jitter.repeats` times from perturbed
    poses (their own random stream: the other outputs are unchanged) into `success_jitter` (B, repeats)."""
    from gamma_jax.data.generate import render_scene
    from gamma_jax.eval.metrics import iou_matrix
    from gamma_jax.infer import InferConfig, estimate_articulation

    infer_config = infer_config or InferConfig()
    rng = np.random.default_rng([int(seed) % 2**63, config.seed])
    key = jax.random.fold_in(jax.random.key(int(seed) % 2**31), config.seed)
    jitter_rng = np.random.default_rng([int(seed) % 2**63, config.seed, 1])
    headroom = np.array([commanded_displacement(t, diagonal, config.trial) for t in gscene.scene.part_type])
    states = part_states(gscene, rng, config.states, headroom)
    arrays = render_scene(gscene.scene, key, config.states, config.views, render_config, joint_states=states)
    rows: list[dict] = []
    for sample in range(arrays["points"].shape[0]):
        points = np.asarray(arrays["points"][sample], np.float32)
        rotation_wc, position_w = arrays["camera_rotation"][sample], arrays["camera_position"][sample]
        up = rotation_wc[2]
        outputs = predictor(points, up=up)
        estimate = estimate_articulation(points, outputs, config=infer_config)
        if estimate.is_empty:
            continue
        instance = np.asarray(arrays["instance"][sample])
        truths = [k for k in range(gscene.scene.num_parts) if (instance == k + 1).sum() >= config.min_part_points]
        if not truths:
            continue
        iou = iou_matrix(estimate.part_masks(), np.stack([instance == k + 1 for k in truths]))
        for column, k in enumerate(truths):
            best = int(np.argmax(iou[:, column]))
            if iou[best, column] < config.min_iou:
                continue
            part = estimate.parts[best]
            try:
                proposals = propose(jax.random.fold_in(key, 1000 * sample + k), points, config.proposal,
                                    part=part.point_indices)
            except ProposalError:
                continue
            keep = np.nonzero(np.asarray(proposals.valid) & (np.asarray(proposals.kind) == ProposalKind.GRASP))[0]
            if keep.size == 0:
                continue
            keep = rng.permutation(keep)[:config.proposals_per_part]
            chosen = take(proposals, keep)
            rot_w = np.einsum("ij,kjl->kil", rotation_wc, np.asarray(chosen.rotation))
            tip = to_world(np.asarray(chosen.fingertip), rotation_wc, position_w)
            tcp = tip - (config.gripper.finger_length - config.gripper.tcp_depth) * rot_w[:, :, 2]
            joint_type = int(arrays["part_type"][sample][k])
            displacement = commanded_displacement(joint_type, diagonal, config.trial)
            labels, _ = run_trials(gscene, engine, arrays["qpos"][sample], k, joint_type,
                                   arrays["part_axis_world"][sample][k], arrays["part_origin_world"][sample][k],
                                   tcp, rot_w, np.asarray(chosen.width), displacement, config.trial)
            repeats = {}
            if jitter is not None:
                runs = [run_trials(gscene, engine, arrays["qpos"][sample], k, joint_type,
                                   arrays["part_axis_world"][sample][k], arrays["part_origin_world"][sample][k],
                                   *jitter_poses(jitter_rng, tcp, rot_w, jitter), np.asarray(chosen.width),
                                   displacement, config.trial)[0].success for _ in range(jitter.repeats)]
                repeats = {"success_jitter": np.stack(runs, axis=1)}
            inputs = scorer_inputs(points, outputs, part, chosen, up, predictor.net_config.input_frame,
                                   config.proposal)
            occlusion = np.asarray(inputs.local)[:, -1]  # the swept palm's occlusion (grasp.local's last column)
            if examples is not None and not rows:
                mask = np.zeros(len(points), bool)
                mask[np.asarray(part.point_indices)] = True
                examples.append({"cloud": sample, "part": k, "points": points, "proposals": chosen, "part_mask": mask,
                                 "camera_rotation": rotation_wc, "camera_position": position_w})
            rows.append({**{f"x_{name}": np.asarray(getattr(inputs, name)) for name in FIELDS},
                         "success": labels.success, "held": labels.held, "moved": labels.moved,
                         "displacement": labels.displacement.astype(np.float32),
                         "palm_occlusion": occlusion.astype(np.float32),
                         "part": np.full(len(keep), k, np.int32), "cloud": np.full(len(keep), sample, np.int32),
                         "true_type": np.full(len(keep), joint_type, np.int32),
                         "contact_part": (instance[np.asarray(chosen.contact_index)[:, 0]] - 1).astype(np.int32),
                         "contact_vote_ratio": contact_vote_ratio(points, outputs, part.point_indices,
                                                                  np.asarray(chosen.contact_index)[:, 0]),
                         **repeats})
    if not rows:
        return {}
    return {key: np.concatenate([row[key] for row in rows]) for key in rows[0]}


def contact_vote_ratio(points: np.ndarray, outputs, part_indices, contacts) -> np.ndarray:
    """(K,) distance of each contact point's centroid vote p + o from the median vote of its segment, over the median
    such distance of the segment's points (float32; about 1 on a single part, large on a merged neighbour)."""
    votes = np.asarray(points, np.float64) + np.asarray(outputs.offset, np.float64).reshape(len(points), 3)
    centre = np.median(votes[np.asarray(part_indices)], axis=0)
    scale = np.median(np.linalg.norm(votes[np.asarray(part_indices)] - centre, axis=1)) + 1e-9
    return (np.linalg.norm(votes[np.asarray(contacts)] - centre, axis=1) / scale).astype(np.float32)


def inputs_from_arrays(arrays: dict[str, np.ndarray]) -> ScorerInputs:
    """The ScorerInputs stored in a label shard (or concatenated shards)."""
    return ScorerInputs(**{name: arrays[f"x_{name}"] for name in FIELDS})


def write_labels(path: Path, arrays: dict[str, np.ndarray], meta: dict) -> Path:
    """Atomic npz (no pickles) of one object's trials plus its metadata."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as handle:
        np.savez_compressed(handle, **arrays, **{f"meta_{k}": np.asarray(v) for k, v in meta.items()})
    os.replace(tmp, path)
    return path


def read_labels(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """One label shard; ValueError naming the file when it is unreadable or lacks fields."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except Exception as error:  # zip, OSError, ValueError: all mean the shard is unusable
        raise ValueError(f"{path}: unreadable grasp-label shard ({type(error).__name__}: {error})") from None
    missing = [f"x_{name}" for name in FIELDS if f"x_{name}" not in arrays] + \
              [k for k in ("success",) if k not in arrays]
    if missing and "meta_empty" not in arrays:
        raise ValueError(f"{path}: grasp-label shard lacks {missing}")
    return arrays


def load_labels(folder: str | os.PathLike, limit: int | None = None) -> dict[str, np.ndarray]:
    """Every non-empty shard of `folder` (the first `limit` by object index) concatenated, with an `object` index
    per trial."""
    if limit is not None and limit <= 0:
        raise ValueError(f"{folder}: limit must be a positive number of shards, got {limit}")
    shards = sorted(Path(folder).glob("labels_*.npz"))[:limit]
    tables = [read_labels(path) for path in shards]
    tables = [(i, t) for i, t in enumerate(tables) if "success" in t]
    if not tables:
        raise ValueError(f"{folder}: no grasp-label shards with trials")
    # fields every shard has (shards written before a diagnostic field was added lack it)
    keys = [k for k in tables[0][1] if not k.startswith("meta_") and all(k in t for _, t in tables)]
    out = {k: np.concatenate([t[k] for _, t in tables]) for k in keys}
    out["object"] = np.concatenate([np.full(len(t["success"]), i, np.int32) for i, t in tables])
    return out


def part_groups(labels: dict[str, np.ndarray]) -> np.ndarray:
    """One id per (object, cloud, part) of loaded labels: the proposals of one part seen in one cloud."""
    return labels["object"] * 1_000_000 + labels["cloud"] * 1000 + labels["part"]


def generate_labels(data_config, split: str, out_dir: str | os.PathLike, config: GraspDataConfig, predictor, *,
                    engine_name: str = "native", limit: int | None = None, cache_dir=None,
                    progress: bool = True, shard: tuple[int, int] = (0, 1)) -> dict:
    """Label shards for the objects of `split` (training splits only), resuming: finished shards are kept.

    `shard=(k, n)` labels only the k-th of every n objects (of the first `limit`), so n processes can share one
    machine and one output folder (each shard file is one object's)."""
    from tqdm import tqdm

    from gamma_jax.data.splits import split_objects
    from gamma_jax.objects.mjcf import convert
    from gamma_jax.objects.procedural import generate
    from gamma_jax.sim.gripper import build_gripper_scene
    from gamma_jax.sim.rollout import make_rollout

    if split not in ("train", "validation"):
        raise ValueError(f"grasp labels are made on the train or validation split only, not {split!r}")
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob("*.tmp"):
        stale.unlink()
    index, count = shard
    if not (count >= 1 and 0 <= index < count):
        raise ValueError(f"shard {index}/{count}: expected 0 <= K < N (e.g. --shard 0/4)")
    objects = split_objects(data_config, split)[:limit][index::count]
    render = dataclasses.replace(data_config.render, num_points=predictor.net_config.num_points)
    trials = successes = 0
    start = time.perf_counter()
    bar = tqdm(objects, desc=f"grasp labels {split}", unit="obj", disable=not progress, dynamic_ncols=True)
    for spec in bar:
        path = out_dir / f"labels_{spec.index:05d}.npz"
        if path.exists():
            try:
                read_labels(path)
                continue
            except ValueError as error:
                print(f"gamma-jax data grasp: {error}; labelling it again", file=sys.stderr)
        obj = generate(spec.category, spec.seed, spec.variety)
        result = convert(obj, out_dir / "mjcf" / spec.name, cache_dir=cache_dir)
        gscene = build_gripper_scene(result.xml_path, config.gripper)
        engine = make_rollout(gscene, engine_name)
        try:
            arrays = label_object(gscene, engine, predictor, render, spec.seed, 2 * gscene.scene.radius, config)
        finally:
            getattr(engine, "close", lambda: None)()
        meta = {"object": spec.name, "category": spec.category, "split": split, "seed": np.int64(spec.seed),
                "empty": np.bool_(not arrays)}
        write_labels(path, arrays, meta)
        if arrays:
            trials += len(arrays["success"])
            successes += int(arrays["success"].sum())
        bar.set_postfix(trials=trials, success=f"{successes / max(trials, 1):.2f}")
    return {"split": split, "objects": len(objects), "trials": trials, "success_rate": successes / max(trials, 1),
            "seconds": time.perf_counter() - start}
