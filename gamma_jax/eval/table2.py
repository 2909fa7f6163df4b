"""Table II: manipulation success of our variants on both test splits, the paper's rows beside them, and figures.

`collect(folder)` reads the `eval manipulation` records named `manip_<split>_<variant>.json` (as `make
eval-manipulation` writes them); `write_table2(records, out)` writes `table2.md` (the paper's layout: method rows,
unseen instances / unseen categories x push door, pull door, push drawer, pull drawer), `table2.json` and two PNGs:
the joint's axis error after each refit (mean over executed trials, per split and variant) and success per task beside
the paper's GAMMA. A task with no trials on a split is "absent", never 0 or 100. The paper's numbers are from
Yu et al. 2024, Table II (copied in DESIGN.md); their objects are real PartNet-Mobility CAD, ours procedural: compare
with that caveat.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

TASKS = ("push-door", "pull-door", "push-drawer", "pull-drawer")
SPLITS = ("unseen-instances", "unseen-categories")
VARIANTS = ("full", "no-affordance", "no-adaptation", "oracle")
VARIANT_NAMES = {"full": "ours: GAMMA (full)", "no-affordance": "ours: w/o affordance",
                 "no-adaptation": "ours: w/o adaptation", "oracle": "ours: oracle joint (upper bound)"}
PAPER = {  # success %, (push door, pull door, push drawer, pull drawer) per split
    "RL (TD3)": ((5.63, 1.20, 5.27, 3.76), (3.91, 0.79, 2.53, 3.08)),
    "Where2Act": ((31.59, 7.53, 30.58, 9.30), (34.52, 5.04, 22.69, 8.61)),
    "VAT-Mart": ((53.84, 14.79, 55.70, 41.08), (38.06, 12.94, 36.74, 29.07)),
    "GAMMA w/o affordance": ((51.79, 35.05, 54.46, 54.55), (59.26, 53.66, 46.20, 35.62)),
    "GAMMA w/o adaptation": ((69.62, 41.62, 61.29, 42.86), (87.41, 58.15, 63.49, 38.10)),
    "GAMMA": ((72.31, 48.06, 68.80, 57.60), (86.86, 63.89, 65.09, 42.11)),
}


def collect(folder: str | Path) -> dict[tuple[str, str], dict]:
    """{(split, variant): record} of every `manip_<split>_<variant>.json` in `folder`."""
    records = {}
    for split in SPLITS:
        for variant in VARIANTS:
            path = Path(folder) / f"manip_{split.replace('-', '_')}_{variant}.json"
            if path.exists():
                record = json.loads(path.read_text())
                if record.get("variant") != variant:
                    raise ValueError(f"{path}: records variant {record.get('variant')!r}, its name says {variant!r}")
                records[(split, variant)] = {**record, "path": str(path)}
    if not records:
        raise FileNotFoundError(f"no manip_<split>_<variant>.json records in {folder}")
    return records


def _cell(record: dict | None, task: str, key: str = "success_rate", fmt: str = "{:.1f}") -> str:
    if record is None:
        return "not run"
    metrics = record["per_task"].get(task)
    return "absent" if metrics is None else fmt.format(metrics[key]) + f" ({metrics['n_trials']})"


def refit_curve(record: dict) -> np.ndarray:
    """Mean axis error (deg) before the first segment and after each refit, over executed trials: (S + 1,)."""
    rows = [r["axis_err_per_refit"] for r in record["trials"] if r.get("axis_err_per_refit")]
    if not rows:
        return np.zeros(0)
    return np.mean(np.asarray(rows, np.float64), axis=0)


def table_rows(records: dict, key: str = "success_rate", fmt: str = "{:.1f}") -> list[str]:
    header = ("| method | " + " | ".join(f"{s.split('-')[1][:4]}. {t}" for s in SPLITS for t in TASKS) + " |")
    lines = [header, "|---" * (1 + len(SPLITS) * len(TASKS)) + "|"]
    if key == "success_rate":
        for method, (inst, cats) in PAPER.items():
            lines.append(f"| paper: {method} | " + " | ".join(f"{v:.1f}" for v in inst + cats) + " |")
    for variant in VARIANTS:
        if not any((s, variant) in records for s in SPLITS):
            continue
        cells = [_cell(records.get((s, variant)), t, key, fmt) for s in SPLITS for t in TASKS]
        lines.append(f"| {VARIANT_NAMES[variant]} | " + " | ".join(cells) + " |")
    return lines


def on_common_objects(records: dict) -> dict:
    """The records cut to the objects that every record of the same split ran (trial rows carry "object"), with
    their per-task rates recomputed: the rows of a time-boxed table then compare like with like."""
    from gamma_jax.eval.manipulation import summarise
    from gamma_jax.manip.tasks import parse_tasks

    out = {}
    for split in SPLITS:
        mine = {k: r for k, r in records.items() if k[0] == split}
        if not mine:
            continue
        common = set.intersection(*({t.get("object") for t in r["trials"]} for r in mine.values()))
        for key, record in mine.items():
            trials = [t for t in record["trials"] if t.get("object") in common]
            tasks = parse_tasks(",".join(record.get("tasks", TASKS)))
            out[key] = {**record, **summarise(trials, tasks), "trials": trials, "objects": len(common)}
    return out


def summary(records: dict) -> dict:
    """The JSON of Table II: per (split, variant) the per-task rates, refit errors, refit curve and provenance."""
    out = {}
    for (split, variant), record in records.items():
        out.setdefault(split, {})[variant] = {
            "per_task": record["per_task"], "per_category": record["per_category"], "refit": record["refit"],
            "axis_err_per_refit": refit_curve(record).round(3).tolist(), "n_trials": record["n_trials"],
            "objects": record["objects"], "trials_per_minute": record["trials_per_minute"],
            "physics_steps": record["physics_steps"], "seed": record["seed"], "commit": record["commit"],
            "device": record["device"], "command": record.get("command", ""), "record": record["path"]}
    return out


def write_table2(records: dict, out: str | Path, command: str = "") -> Path:
    """table2.md, table2.json, table2_refit.png and table2_success.png into folder `out`; returns the .md path."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    data = summary(records)
    commits = sorted({r["commit"] for r in records.values()})
    devices = sorted({r["device"] for r in records.values()})
    (out / "table2.json").write_text(json.dumps({"table2": data, "paper": PAPER, "command": command,
                                                   "commit": ", ".join(commits), "device": ", ".join(devices)},
                                                  indent=1) + "\n")
    lines = ["# Table II: manipulation success % (trials in brackets)", "",
             f"Made by `{command}` from {len(records)} records ({', '.join(sorted(Path(r['path']).name for r in records.values()))}); "
             f"commit {', '.join(commits)}; device {', '.join(devices)}.", "",
             "Success: |q_T - q_goal| <= 0.15 Delta (VAT-Mart's rule), protocol in the README. The paper's objects are "
             "real PartNet-Mobility CAD; ours are procedural test splits: compare with that caveat.", ""]
    if any(c.endswith("+dirty") for c in commits):
        lines[2:2] = ["**Made from a dirty working tree: not a clean record.**", ""]
    runs = {(r["objects"], r.get("objects_requested", r["objects"])) for r in records.values()}
    lines += table_rows(records)
    if len(runs) > 1 or any(ran < asked for ran, asked in runs):
        same = on_common_objects(records)
        lines += ["", "**The records ran different numbers of objects (time-boxed runs: see the refit table's "
                  "'objects run' column), so the rows above are not measured on the same objects. Below: only the "
                  "objects every variant of a split ran.**", "",
                  "## Success % on the objects every variant ran (per split)", ""]
        lines += [row for row in table_rows(same) if not row.startswith("| paper")]
    lines += ["", "## Moved % (Where2Act's looser rule: more than half of Delta in the commanded direction)", ""]
    lines += table_rows(records, "moved_rate")
    lines += ["", "## Normalised distance |q_T - q_goal| / Delta (lower is better)", ""]
    lines += table_rows(records, "normalised_distance", "{:.2f}")
    lines += ["", "## The refit against the first estimate (executed trials)", "",
              "| split | variant | axis err before (deg) | after | origin err before (revolute, paper conv.) | after | "
              "trials | objects run (requested) | trials/min |", "|---|---|---|---|---|---|---|---|---|"]
    fmt = lambda v: "-" if v is None else f"{v:.2f}"  # noqa: E731
    for (split, variant), record in sorted(records.items()):
        r = record["refit"]
        lines.append(f"| {split} | {variant} | {fmt(r['axis_err_deg_before'])} | {fmt(r['axis_err_deg_after'])} | "
                     f"{fmt(r['origin_err_norm_before'])} | {fmt(r['origin_err_norm_after'])} | {r['n_trials']} | "
                     f"{record['objects']} ({record.get('objects_requested', record['objects'])}) | "
                     f"{record['trials_per_minute']:.1f} |")
    lines += ["", "![axis error per refit](table2_refit.png)", "", "![success per task](table2_success.png)"]
    _plot_refit(records, out / "table2_refit.png")
    _plot_success(records, out / "table2_success.png")
    path = out / "table2.md"
    path.write_text("\n".join(lines) + "\n")
    return path


def _plot_refit(records: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SPLITS), figsize=(10, 3.6), sharey=True)
    for ax, split in zip(axes, SPLITS):
        for variant in VARIANTS:
            curve = refit_curve(records[(split, variant)]) if (split, variant) in records else np.zeros(0)
            if len(curve):
                ax.plot(np.arange(len(curve)), curve, marker="o", label=variant)
        ax.set_title(split)
        ax.set_xlabel("refits done (0 = the network's estimate)")
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("mean axis error (deg)")
    axes[-1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_success(records: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(SPLITS), figsize=(11, 3.6), sharey=True)
    width = 0.8 / (len(VARIANTS) + 1)
    for ax, (s, split) in zip(axes, enumerate(SPLITS)):
        x = np.arange(len(TASKS))
        ax.bar(x, PAPER["GAMMA"][s], width, label="paper GAMMA", color="0.6")
        for v, variant in enumerate(VARIANTS, start=1):
            record = records.get((split, variant))
            if record is None:
                continue
            values = [record["per_task"][t]["success_rate"] if t in record["per_task"] else np.nan for t in TASKS]
            ax.bar(x + v * width, values, width, label=variant)
        ax.set_xticks(x + 0.4 - width / 2, TASKS, fontsize=8)
        ax.set_title(split)
        ax.set_ylim(0, 100)
    axes[0].set_ylabel("success %")
    axes[-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
