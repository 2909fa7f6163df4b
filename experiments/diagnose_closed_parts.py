"""How often the network finds a part, by how far the part is open: the closed-drawer gap of Table II, measured.

    python experiments/diagnose_closed_parts.py --limit 12 --out experiments/results/diagnose_closed_parts

Table II's pull-drawer trials mostly fail in perception: the protocol starts a pull at q0 ~ U[lower, upper - Delta],
so most drawers are nearly closed, and no estimated part overlaps them. This renders each movable part of the first
`--limit` objects of the **validation** split with that part set at fractions of its range (0 = closed, at its lower
limit) and the other joints drawn uniformly, `--views` cameras each, and reports per joint type and fraction:
`found` (an estimated part with IoU >= 0.5 with it, the AP50 match), the mean best IoU, and `movable recall` (the
share of its points the network segments as movable). Writes closed_parts.json, closed_parts.md and closed_parts.png
(config, seed, commit, device). Each missed part (no IoU >= 0.5) is also given its cause (`miss_cause`), from the
estimated part that overlaps it most: `unmarked` (the network segments under half of its points as movable),
`merged` (that part covers half of it or more but is mostly another part's points: two parts in one), `fragmented`
(half of it or more is movable, but no estimated part holds half of it: split up or dropped as noise) or `merged and
fragmented`.
"""

from __future__ import annotations

import argparse
import dataclasses
import datetime
import json
import sys
import tempfile
from pathlib import Path

import jax
import numpy as np
from tqdm import tqdm

from gamma_jax.data.config import get_config
from gamma_jax.data.generate import object_key, render_scene
from gamma_jax.data.prepare import converted_objects
from gamma_jax.data.splits import split_objects
from gamma_jax.eval.metrics import iou_matrix
from gamma_jax.infer import InferConfig, estimate_articulation
from gamma_jax.infer.predict import load_predictor
from gamma_jax.provenance import device_description, git_commit
from gamma_jax.sim.scene import build_scene, sample_states
from gamma_jax.types import JointType

FRACTIONS = (0.0, 0.02, 0.05, 0.1, 0.25, 0.5, 1.0)


def part_states(key, scene, part: int, fractions) -> np.ndarray:
    """(F, nq): the other joints uniform in their ranges, `part`'s joint at each fraction of its range."""
    states = np.array(sample_states(key, scene, len(fractions)), np.float64)
    adr = scene.model.jnt_qposadr[scene.part_joints[part]]
    low, high = scene.state_low[adr], scene.state_high[adr]
    states[:, adr] = low + np.asarray(fractions) * (high - low)
    return states


def score_clouds(arrays, part: int, predictor, infer_config) -> list[dict]:
    """Per cloud: best IoU of an estimated part with the target, and the target's movable recall."""
    rows = []
    for c in range(arrays["points"].shape[0]):
        points = np.asarray(arrays["points"][c], np.float32)
        target = np.asarray(arrays["instance"][c]) == part + 1
        if target.sum() < 20:
            rows.append({"visible": False})
            continue
        outputs = predictor(points, up=np.asarray(arrays["camera_rotation"][c])[2])
        estimate = estimate_articulation(points, outputs, config=infer_config)
        movable = np.argmax(np.asarray(outputs.seg_logits), axis=-1) > 0
        masks = np.zeros((0, len(points)), bool) if estimate.is_empty else estimate.part_masks()
        iou = iou_matrix(masks, target[None])[:, 0] if len(masks) else np.zeros(0)
        row = {"visible": True, "best_iou": float(iou.max(initial=0.0)), "movable_recall": float(movable[target].mean()),
               "in_no_part": float((~masks.any(axis=0))[target].mean()) if len(masks) else 1.0}
        if len(masks):
            best = masks[int(np.argmax(iou))]
            row["precision"] = float(target[best].mean()) if best.any() else 0.0
            row["coverage"] = float(best[target].mean())
        rows.append({**row, "miss_cause": miss_cause(row)})
    return rows


def miss_cause(row: dict) -> str:
    """Why a part was not found ("" when it was): see the module docstring."""
    if row["best_iou"] >= 0.5:
        return ""
    if row["movable_recall"] < 0.5:
        return "unmarked"
    merged, fragmented = row.get("precision", 1.0) < 0.5, row.get("coverage", 0.0) < 0.5
    return "merged and fragmented" if merged and fragmented else "merged" if merged else "fragmented"


CAUSES = ("unmarked", "merged", "fragmented", "merged and fragmented")


def summarise(records: list[dict]) -> dict:
    table = {}
    for name in ("revolute", "prismatic"):
        for fraction in FRACTIONS:
            rows = [r for r in records if r["type"] == name and r["fraction"] == fraction and r["visible"]]
            if rows:
                table[f"{name} {fraction:g}"] = {
                    "type": name, "fraction": fraction, "clouds": len(rows),
                    "found": 100.0 * float(np.mean([r["best_iou"] >= 0.5 for r in rows])),
                    "best_iou": float(np.mean([r["best_iou"] for r in rows])),
                    "movable_recall": 100.0 * float(np.mean([r["movable_recall"] for r in rows])),
                    "missed_by_cause": {c: sum(r.get("miss_cause") == c for r in rows) for c in CAUSES}}
    return table


def plot(table: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.4))
    for name, style in (("revolute", "o-"), ("prismatic", "s-")):
        rows = [r for r in table.values() if r["type"] == name]
        axes[0].plot([r["fraction"] for r in rows], [r["found"] for r in rows], style, label=name)
        axes[1].plot([r["fraction"] for r in rows], [r["movable_recall"] for r in rows], style, label=name)
    for ax, label in zip(axes, ("found (IoU >= 0.5), %", "movable recall, %")):
        ax.set_xscale("symlog", linthresh=0.02)
        ax.set_xlabel("opening (fraction of the joint range)")
        ax.set_ylabel(label)
        ax.set_ylim(0, 102)
        ax.grid(alpha=0.3)
    axes[0].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--out", required=True)
    parser.add_argument("--checkpoint", default=None)
    parser.add_argument("--data-config", default="gpu", help="data preset whose validation split is used")
    parser.add_argument("--limit", type=int, default=12, help="first objects of the validation split")
    parser.add_argument("--views", type=int, default=2)
    parser.add_argument("--backend", default="native")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    predictor = load_predictor(args.checkpoint)
    data = get_config(args.data_config)
    render = dataclasses.replace(data.render, backend=args.backend, num_points=predictor.net_config.num_points)
    infer_config = InferConfig()
    specs = split_objects(data, "validation")[:args.limit]
    records = []
    with tempfile.TemporaryDirectory() as scratch:
        folders = [Path(scratch) / spec.name for spec in specs]
        for spec, xml_path in tqdm(converted_objects(specs, folders), total=len(specs), desc="objects", unit="obj"):
            scene = build_scene(xml_path)
            for part in range(scene.num_parts):
                key = jax.random.fold_in(object_key(spec.seed), 1000 + args.seed * 100 + part)
                states = part_states(key, scene, part, FRACTIONS)
                arrays = render_scene(scene, jax.random.fold_in(key, 1), len(FRACTIONS), args.views, render,
                                      joint_states=states)
                name = "revolute" if int(scene.part_type[part]) == JointType.REVOLUTE else "prismatic"
                for c, row in enumerate(score_clouds(arrays, part, predictor, infer_config)):
                    records.append({"object": spec.name, "category": spec.category, "part": part, "type": name,
                                    "fraction": FRACTIONS[c // args.views], **row})
    table = summarise(records)
    report = {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
              "checkpoint": predictor.source, "data_config": args.data_config, "split": "validation",
              "objects": len(specs), "views": args.views, "seed": args.seed, "backend": args.backend,
              "command": "python " + " ".join(["experiments/diagnose_closed_parts.py", *sys.argv[1:]]),
              "table": table, "records": records}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "closed_parts.json").write_text(json.dumps(report, indent=1) + "\n")
    plot(table, out / "closed_parts.png")
    lines = [f"# Parts found by opening ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`  ", f"Commit `{report['commit']}`, checkpoint `{report['checkpoint']}`; "
             f"{len(specs)} validation objects of `{args.data_config}`, {args.views} views a state, seed {args.seed}.",
             "", "| joint | opening (of range) | clouds | found (IoU >= 0.5) % | mean best IoU | movable recall % | "
             "missed: " + " / ".join(CAUSES) + " |", "|---|---|---|---|---|---|---|"]
    for r in table.values():
        lines.append(f"| {r['type']} | {r['fraction']:g} | {r['clouds']} | {r['found']:.1f} | {r['best_iou']:.2f} | "
                     f"{r['movable_recall']:.1f} | " + " / ".join(str(r["missed_by_cause"][c]) for c in CAUSES) + " |")
    (out / "closed_parts.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
