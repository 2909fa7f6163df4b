"""Reports of the modeling benchmark: results JSON (with config, seed, git commit, device), markdown tables (ours,
and Table I of the paper beside ours), and a PNG of one prediction.

Our origin error beside the paper's is `origin_err_norm`: the paper's "cm" are hundredths of objects rescaled to a
bounding-box diagonal of 2 (see DESIGN.md, Scale). Our objects differ from the paper's: compare with that caveat.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path
from typing import Mapping

import numpy as np

from gamma_jax.assignment import solve_host
from gamma_jax.eval.metrics import average_metrics, iou_matrix, true_parts
from gamma_jax.infer.types import ArticulationEstimate
from gamma_jax.plotting import frame_cloud_axes, save_figure, view_frame
from gamma_jax.provenance import device_description, git_commit

# GAMMA's Table I (DESIGN.md): AP75 %, type accuracy %, axis error deg, origin error "cm" (normalised objects).
PAPER_GAMMA = {
    "unseen-instances": {
        "cabinet": (80.9, 98.9, 9.48, 15.63), "door": (97.1, 100.0, 2.27, 10.72),
        "microwave": (100.0, 100.0, 0.87, 2.62), "refrigerator": (98.3, 100.0, 6.99, 1.69),
        "average": (94.1, 99.7, 4.90, 7.66),
    },
    "unseen-categories": {
        "safe": (100.0, 100.0, 3.75, 1.36), "washing_machine": (90.2, 100.0, 7.77, 4.54),
        "table": (50.5, 82.0, 15.04, 18.69), "average": (80.2, 94.0, 8.85, 8.20),
    },
}
PAPER_KEYS = ("ap75", "type_acc", "axis_err_deg", "origin_err_norm")
COLUMNS = (("ap75", "AP75 %"), ("matched_iou75", "matched IoU>0.75 %"), ("type_acc", "type acc %"),
           ("axis_err_deg", "axis err deg"), ("sign_acc", "sign acc %"), ("origin_err_cm", "origin err cm (as sim.)"),
           ("origin_err_norm", "origin err (paper conv.)"), ("n_samples", "views"), ("n_parts", "parts"))


def _jsonable(value):
    """Configs and numpy values as JSON-ready values; NaN/inf become None."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return _jsonable(dataclasses.asdict(value))
    if isinstance(value, Mapping):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return _jsonable(value.tolist())
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return repr(value)


def results_record(results: Mapping, *, config, seed: int | None, commit: str | None = None,
                   device: str | None = None) -> dict:
    """The results dict with provenance: config (a dataclass or mapping), seed, git commit and device."""
    return {**_jsonable(results), "config": _jsonable(config), "seed": seed,
            "commit": commit if commit is not None else git_commit(),
            "device": device if device is not None else device_description()}


def write_results_json(results: Mapping, path: str | Path, *, config, seed: int | None, commit: str | None = None,
                       device: str | None = None) -> Path:
    """Write `results_record(...)` as strict JSON (no NaN) to `path`."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    record = results_record(results, config=config, seed=seed, commit=commit, device=device)
    path.write_text(json.dumps(record, indent=2, allow_nan=False) + "\n")
    return path


def _cell(value, digits: int = 2) -> str:
    if value is None:
        return "—"
    if isinstance(value, (int, np.integer)):
        return str(int(value))
    return f"{float(value):.{digits}f}"


def results_markdown(results: Mapping, title: str = "Articulation modeling") -> str:
    """Markdown table of every category and the average, all metric columns."""
    lines = [f"### {title}", "", "| category | " + " | ".join(label for _, label in COLUMNS) + " |",
             "|---" * (len(COLUMNS) + 1) + "|"]
    rows = list(results["per_category"].items()) + [("**average**", results["average"])]
    for name, metrics in rows:
        lines.append(f"| {name} | " + " | ".join(_cell(metrics.get(key)) for key, _ in COLUMNS) + " |")
    timing = results.get("timing", {})
    if timing:
        lines += ["", f"{results.get('n_clouds', 0)} clouds; network {_cell(timing.get('network_s_per_cloud'), 4)} "
                  f"s/cloud, clustering {_cell(timing.get('clustering_s_per_cloud'), 4)} s/cloud."]
    return "\n".join(lines) + "\n"


def table_one_markdown(results: Mapping, split: str) -> str:
    """Table I style: ours beside the paper's GAMMA for the categories of `split` ('unseen-instances' or
    'unseen-categories'). Our average is recomputed over that split's categories present in `results`."""
    if split not in PAPER_GAMMA:
        raise ValueError(f"unknown split {split!r}; expected one of {tuple(PAPER_GAMMA)}")
    paper = PAPER_GAMMA[split]
    ours_all = results["per_category"]
    present = {name: ours_all[name] for name in paper if name in ours_all}
    header = ("| category | AP75 % ours | matched IoU>0.75 % ours | AP75 % paper | type acc % ours | paper "
              "| axis err deg ours | paper | origin err ours (diag-2 x 100) | paper \"cm\" |")
    lines = [f"### Table I ({split}): ours vs GAMMA (paper)", "", header, "|---" * 10 + "|"]
    for name, reference in paper.items():
        ours = average_metrics(present) if name == "average" else ours_all.get(name, {})
        ref = dict(zip(PAPER_KEYS, reference))
        label = "**average**" if name == "average" else name
        lines.append(f"| {label} | {_cell(ours.get('ap75'), 1)} | {_cell(ours.get('matched_iou75'), 1)} | "
                     f"{ref['ap75']:.1f} | {_cell(ours.get('type_acc'), 1)} | {ref['type_acc']:.1f} | "
                     f"{_cell(ours.get('axis_err_deg'))} | {ref['axis_err_deg']:.2f} | "
                     f"{_cell(ours.get('origin_err_norm'))} | {ref['origin_err_norm']:.2f} |")
    lines += ["", "Paper: GAMMA on PartNet-Mobility objects; ours: our objects and renders, so compare with that "
              "caveat. Origin errors are distances between axis lines of revolute joints, objects rescaled to a "
              "bounding-box diagonal of 2, times 100."]
    return "\n".join(lines) + "\n"


PART_COLOURS = ((0.85, 0.15, 0.1), (0.1, 0.3, 0.9), (0.1, 0.65, 0.2), (0.9, 0.55, 0.0), (0.55, 0.2, 0.75),
                (0.0, 0.7, 0.75), (0.75, 0.45, 0.3), (0.9, 0.3, 0.6))
STATIC_COLOUR = (0.7, 0.7, 0.7)


def _draw_axis(ax, origin, axis, centre, length, **style):
    """A joint axis as a line segment through the point of the line nearest `centre` (all in plot frame)."""
    axis = axis / max(np.linalg.norm(axis), 1e-12)
    foot = origin + np.dot(centre - origin, axis) * axis
    ax.plot(*np.stack([foot - length * axis, foot + length * axis]).T, **style)
    ax.quiver(*foot, *(length * axis), color=style.get("color", "k"), linewidth=1.0, arrow_length_ratio=0.25,
              zorder=style.get("zorder", 10))


def _prediction_colours(estimate: ArticulationEstimate, truth) -> np.ndarray:
    """(P,) colour index per predicted part: its Hungarian-matched true part's index, else one after them all."""
    colour_of = len(truth.joint_type) + np.arange(len(estimate.parts))
    iou = iou_matrix(estimate.part_masks(), truth.masks)
    rows, cols = solve_host(iou, maximize=True)
    keep = iou[rows, cols] > 0
    colour_of[rows[keep]] = cols[keep]
    return colour_of


def plot_prediction(sample: Mapping, estimate: ArticulationEstimate, out_path: str | Path, title: str = "") -> Path:
    """PNG: left, points coloured by predicted part with predicted axes (solid, part colour) and true axes (dashed
    black); right, the ground-truth parts and axes. A predicted part takes the colour of the true part it matches
    (Hungarian on IoU). Drawn in the world frame, upright, from the object's front (the camera frame without a
    camera pose)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    to_point, to_direction, axis_labels, view = view_frame(sample.get("camera_rotation"),
                                                           sample.get("camera_position"))
    points = to_point(sample["points"])
    truth = true_parts(sample)
    colour_of = _prediction_colours(estimate, truth)
    span = float(np.max(points.max(0) - points.min(0))) if len(points) else 1.0
    fig = plt.figure(figsize=(12, 5.5), dpi=110)
    predicted_labels = np.concatenate([[0], colour_of + 1])[estimate.instance_labels()]
    true_labels = np.zeros(len(points), np.int64)
    for t, mask in enumerate(truth.masks):
        true_labels[mask] = t + 1
    panels = (("prediction", predicted_labels, [(p.axis, p.origin) for p in estimate.parts]),
              ("ground truth", true_labels, None))
    true_lines = list(zip(truth.axis, truth.origin, truth.masks))
    for column, (name, labels, predicted) in enumerate(panels):
        ax = fig.add_subplot(1, 2, column + 1, projection="3d")
        colours = np.array([STATIC_COLOUR if k == 0 else PART_COLOURS[(k - 1) % len(PART_COLOURS)] for k in labels])
        if len(points):
            ax.scatter(points[:, 0], points[:, 1], points[:, 2], c=colours.reshape(-1, 3), s=1.5, depthshade=False)
        for axis, origin, mask in true_lines:
            centre = points[mask].mean(axis=0)
            _draw_axis(ax, to_point(origin), to_direction(axis), centre, 0.4 * span, color="k", linestyle="--",
                       linewidth=2.0, zorder=10)
        for k, (axis, origin) in enumerate(predicted or []):
            centre = points[estimate.parts[k].point_indices].mean(axis=0)
            _draw_axis(ax, to_point(origin), to_direction(axis), centre, 0.4 * span,
                       color=PART_COLOURS[colour_of[k] % len(PART_COLOURS)], linewidth=2.5, zorder=11)
        if len(points):
            frame_cloud_axes(ax, (points.max(0) + points.min(0)) / 2, span, labels=axis_labels, **view)
        summary = (f"{len(estimate.parts)} parts" + (f" ({estimate.message})" if estimate.message else "")
                   if predicted is not None else f"{len(truth.joint_type)} parts")
        ax.set_title(f"{name}: {summary}", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    return save_figure(fig, out_path)
