"""The grasp benchmark: is the scorer's top-1 grasp better than a random proposal on the same part?

For each object: render clouds, model them with the shipped articulation network, propose grasps on every
estimated part that matches a true part, and simulate *every* sampled proposal (a grasp + a pull along the true
joint, `grasp.trials`), so the scorer's choice and a random choice are compared on the same trials:
- top1_success: the label of the highest-scoring proposal of each (cloud, part);
- random_success: the expected label of a uniformly random proposal of the same (cloud, part) (its mean label);
- roc_auc: of the scores against the labels, over every simulated proposal.
Percent 0-100 in the JSON (`{"per_category": {...}, "average": {...}, "commit", "device", "seed"}`) and markdown.
"""

from __future__ import annotations

import datetime
import json
import time
from pathlib import Path

import numpy as np

from gamma_jax.grasp.dataset import GraspDataConfig, inputs_from_arrays, label_object
from gamma_jax.grasp.scorer import evaluate_scores, score


def group_metrics(scores: np.ndarray, labels: np.ndarray, groups: np.ndarray) -> dict:
    """top1 / random success (percent) over groups of proposals, and ROC AUC over all (None for one class)."""
    top1, random = [], []
    for g in np.unique(groups):
        rows = np.nonzero(groups == g)[0]
        top1.append(float(labels[rows[np.argmax(scores[rows])]]))
        random.append(float(labels[rows].mean()))
    auc = evaluate_scores(scores, labels)["roc_auc"]
    return {"top1_success": 100.0 * float(np.mean(top1)), "random_success": 100.0 * float(np.mean(random)),
            "roc_auc": auc, "n_parts": len(top1), "n_trials": int(len(labels))}


def figure_name(index: int, name: str) -> str:
    """The PNG's file name for the index-th object named `name` (a split's object name, or a folder as given on the
    command line: its last component, with anything but letters, digits, '-' and '_' made '_')."""
    stem = "".join(c if c.isalnum() or c in "-_" else "_" for c in Path(str(name)).name) or "object"
    return f"{index:03d}_{stem}.png"


def run_grasp_benchmark(objects, predictor, scorer, render_config, config: GraspDataConfig, *, seed: int,
                        engine_name: str = "native", cache_dir=None, progress: bool = True,
                        figures_dir=None, max_figures: int = 6) -> dict:
    """`objects`: (name, category, ArticulatedObject) triples. Returns the benchmark dict (see module doc). With
    `figures_dir`, the first `max_figures` objects' first simulated part gets a PNG: its simulated proposals coloured
    by score, the top-1 drawn as a hand, the proposals that succeeded in simulation listed in the title."""
    from tqdm import tqdm

    from gamma_jax.objects.mjcf import convert
    from gamma_jax.provenance import device_description, git_commit
    from gamma_jax.sim.gripper import build_gripper_scene
    from gamma_jax.sim.rollout import make_rollout
    import tempfile

    scorer_config, params = scorer
    per_object = []
    started = time.perf_counter()
    trials = 0
    figures: list[Path] = []
    with tempfile.TemporaryDirectory() as work:
        for index, (name, category, obj) in enumerate(tqdm(objects, desc="grasp benchmark", unit="obj",
                                                            disable=not progress, dynamic_ncols=True)):
            result = convert(obj, Path(work) / f"{index:04d}", cache_dir=cache_dir)
            gscene = build_gripper_scene(result.xml_path, config.gripper)
            engine = make_rollout(gscene, engine_name)
            examples = [] if figures_dir is not None and len(figures) < max_figures else None
            try:
                arrays = label_object(gscene, engine, predictor, render_config, seed + index,
                                      2 * gscene.scene.radius, config, examples=examples)
            finally:
                getattr(engine, "close", lambda: None)()
            if not arrays:
                continue
            scores = np.asarray(score(scorer_config, params, inputs_from_arrays(arrays)))
            if examples:
                figures.append(plot_example(Path(figures_dir) / figure_name(index, name), examples[0], scores,
                                            arrays, f"{name} ({category})", config))
            trials += len(scores)
            per_object.append({"name": name, "category": category, "scores": scores,
                               "labels": arrays["success"].astype(np.float64),
                               "groups": arrays["cloud"] * 1000 + arrays["part"]})
    seconds = time.perf_counter() - started
    per_category = {}
    for category in sorted({o["category"] for o in per_object}):
        rows = [o for o in per_object if o["category"] == category]
        per_category[category] = _merge(rows)
    return {"per_category": per_category, "average": _merge(per_object) if per_object else {},
            "objects": len(objects), "objects_with_trials": len(per_object), "trials": trials,
            "seconds": seconds, "trials_per_s": trials / max(seconds, 1e-9), "seed": seed,
            "commit": git_commit(), "device": device_description(), "engine": engine_name,
            "date": datetime.date.today().isoformat(), "figures": [f.name for f in figures]}


def plot_example(path: Path, example: dict, scores: np.ndarray, arrays: dict, name: str,
                 config: GraspDataConfig) -> Path:
    """The PNG of one (cloud, part): its simulated proposals coloured by the scorer, the top-1 as a hand."""
    from gamma_jax.grasp.plot import plot_proposals

    rows = np.nonzero((arrays["cloud"] == example["cloud"]) & (arrays["part"] == example["part"]))[0]
    part_scores, success = scores[rows], arrays["success"][rows].astype(bool)
    top = int(np.argmax(part_scores))
    title = (f"{name}: {len(rows)} simulated grasps, {int(success.sum())} succeed; top-1 #{top} "
             f"(score {part_scores[top]:.2f}) {'succeeds' if success[top] else 'fails'}; random {success.mean():.0%}")
    return plot_proposals(path, example["points"], example["proposals"], part_scores, part=example["part_mask"],
                          chosen=top, hand=config.proposal, camera_rotation=example["camera_rotation"],
                          camera_position=example["camera_position"], title=title)


def _merge(rows: list[dict]) -> dict:
    offset = 0
    scores, labels, groups = [], [], []
    for k, row in enumerate(rows):
        scores.append(row["scores"])
        labels.append(row["labels"])
        groups.append(row["groups"] + 10 ** 7 * k)
        offset += len(row["scores"])
    return group_metrics(np.concatenate(scores), np.concatenate(labels), np.concatenate(groups))


def write_grasp_report(results: dict, out_json: str | Path, command: str = "") -> Path:
    """results -> FILE.json and FILE.md (per-category table)."""
    out_json = Path(out_json)
    out_json.parent.mkdir(parents=True, exist_ok=True)
    results = {**results, "command": command}
    out_json.write_text(json.dumps(results, indent=1) + "\n")
    lines = [f"# Grasp benchmark ({results['device']}, {results['date']})", "",
             f"Command: `{command}`  ", f"Commit `{results['commit']}`, seed {results['seed']}, engine "
             f"{results['engine']}: {results['trials']} simulated grasps on {results['objects_with_trials']} of "
             f"{results['objects']} objects, {results['trials_per_s']:.1f} trials/s end to end.", "",
             *([f"Figures (proposals coloured by score, top-1 as a hand): {', '.join(results['figures'])}", ""]
               if results.get("figures") else []),
             "| category | top-1 success % | random proposal % | ROC AUC | parts | trials |", "|---|---|---|---|---|---|"]
    for name, m in [*results["per_category"].items(), ("average", results["average"])]:
        if not m:
            continue
        auc = "-" if m["roc_auc"] is None else f"{m['roc_auc']:.3f}"
        lines.append(f"| {name} | {m['top1_success']:.1f} | {m['random_success']:.1f} | {auc} | {m['n_parts']} | "
                     f"{m['n_trials']} |")
    out_json.with_suffix(".md").write_text("\n".join(lines) + "\n")
    return out_json
