"""Does the seen-free-space test (`gamma_jax.grasp.visibility`) keep the grasps that work? Measured on grasp labels.

    gamma-jax data grasp --split validation --limit 16 --set grasp.proposals_per_part=32 --out out/labels_val
    python experiments/ablate_free_space.py --labels out/labels_val --out experiments/results/free_space

Label shards (validation objects only: this chooses a default) store each simulated proposal's swept-palm
occlusion (`palm_occlusion`) beside its outcome, with the free-space test off, so one labelling run measures every
threshold: the success rate per occlusion bin, and for each threshold the trials kept, their success rate against
the dropped ones', and the (cloud, part) pairs left with no valid grasp at all. Writes free_space.json and .md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
from pathlib import Path

import numpy as np

from gamma_jax.grasp.dataset import load_labels, part_groups
from gamma_jax.provenance import device_description, git_commit

BINS = (0.0, 0.05, 0.1, 0.2, 0.35, 0.5, 0.75, 1.0001)
THRESHOLDS = (0.05, 0.1, 0.2, 0.35, 0.5, 1.0)


def summarise(labels: dict) -> dict:
    occlusion, success = labels["palm_occlusion"], labels["success"].astype(bool)
    group = part_groups(labels)
    bins = []
    for lo, hi in zip(BINS[:-1], BINS[1:]):
        inside = (occlusion >= lo) & (occlusion < hi)
        bins.append({"low": lo, "high": min(hi, 1.0), "trials": int(inside.sum()),
                     "success": float(100 * success[inside].mean()) if inside.any() else None})
    rows = []
    for threshold in THRESHOLDS:
        kept = occlusion <= threshold
        pairs, pairs_left = np.unique(group), np.unique(group[kept])
        rows.append({"max_palm_occlusion": threshold, "kept_fraction": float(100 * kept.mean()),
                     "kept_success": float(100 * success[kept].mean()) if kept.any() else None,
                     "dropped_success": float(100 * success[~kept].mean()) if (~kept).any() else None,
                     "pairs": int(len(pairs)), "pairs_without_grasp": int(len(pairs) - len(pairs_left))})
    return {"trials": int(len(success)), "success": float(100 * success.mean()), "bins": bins, "thresholds": rows}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--labels", required=True, help="a grasp-label folder of validation objects")
    parser.add_argument("--out", required=True)
    args = parser.parse_args()
    labels = load_labels(args.labels)
    if "palm_occlusion" not in labels:
        sys.exit(f"{args.labels}: the shards have no palm_occlusion (labelled before it was stored); label again")
    report = {"date": datetime.date.today().isoformat(), "device": device_description(), "commit": git_commit(),
              "labels": args.labels, "objects": int(len(np.unique(labels["object"]))),
              "command": "python " + " ".join(["experiments/ablate_free_space.py", *sys.argv[1:]]),
              **summarise(labels)}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "free_space.json").write_text(json.dumps(report, indent=1) + "\n")
    lines = [f"# Seen-free-space test on grasp labels ({report['device']}, {report['date']})", "",
             f"Command: `{report['command']}`, commit `{report['commit']}`; {report['trials']} simulated proposals on "
             f"{report['objects']} objects, success {report['success']:.1f} %.", "",
             "| swept-palm occlusion | trials | success % |", "|---|---|---|"]
    fmt = lambda v: "-" if v is None else f"{v:.1f}"  # noqa: E731
    lines += [f"| [{b['low']:.2f}, {b['high']:.2f}) | {b['trials']} | {fmt(b['success'])} |" for b in report["bins"]]
    lines += ["", "| max_palm_occlusion | kept % | kept success % | dropped success % | (cloud, part) pairs left "
              "without a grasp |", "|---|---|---|---|---|"]
    lines += [f"| {r['max_palm_occlusion']:.2f} | {r['kept_fraction']:.1f} | {fmt(r['kept_success'])} | "
              f"{fmt(r['dropped_success'])} | {r['pairs_without_grasp']} of {r['pairs']} |" for r in report["thresholds"]]
    (out / "free_space.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
