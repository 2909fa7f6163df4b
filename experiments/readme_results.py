"""The README's results tables, generated from the committed results files (so the README cannot drift from them).

    .venv/bin/python experiments/readme_results.py --write   # rewrite README.md's generated blocks
    .venv/bin/python experiments/readme_results.py --check   # exit 1, naming every block that differs

A generated block sits between `<!-- results:begin NAME -->` and `<!-- results:end NAME -->`; edit this script (or
rerun the experiment), never the block. Every row names its source files (repo-relative) and the commit and device
each records. A record made from a working tree that was not a commit (`+dirty`, or any other `+suffix`), with no
commit, or naming absolute machine paths (/work, /tmp, /home, /root) is flagged in its row in bold capitals: such a
figure is a snapshot to be rerun from a clean commit, not a reproducible result. Stdlib only.
"""

from __future__ import annotations

import argparse
import ast
import json
import re
import statistics
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
RESULTS = "experiments/results"
ABSOLUTE = re.compile(r"(?<![\w.~-])/(?:work|tmp|home|root)(?:/[^\s\"'`,;)]*)?")
# External anchors (issue 5), not our measurements: the authors' PyTorch network on one H100.
AUTHORS_TRAIN_SAMPLES_S, AUTHORS_INFER_MS = 44.8, 262.0
LATENCY_GOAL_MS, AUC_GOAL = 50.0, 0.85  # design goals
JAX_LATENCY_GOAL_MS, SPLIT_RENDER_GOAL = 15.0, 1000  # issue 14's goals


def load(root: Path, rel: str) -> dict:
    return json.loads((root / rel).read_text())


def flags(record: dict) -> list[str]:
    """What makes a record not reproducible from its commit: the loud markers of its row."""
    out = []
    commit = str(record.get("commit") or "")
    if not commit:
        out.append("**NO COMMIT RECORDED**")
    elif "+dirty" in commit:
        out.append("**DIRTY SNAPSHOT** (uncommitted working tree)")
    elif "+" in commit:
        out.append(f"**NOT A COMMIT** (`+{commit.split('+', 1)[1].split()[0]}`)")
    paths = sorted(set(ABSOLUTE.findall(json.dumps(record))))
    if paths:
        out.append("**ABSOLUTE PATHS** (" + ", ".join(f"`{p}`" for p in paths) + ")")
    return out


def short_commit(commit: str) -> str:
    """The first word, a full sha shortened to 7; a comma-separated list (a table made from records of several
    commits) shortened item by item."""
    if "," in commit:
        return ", ".join(short_commit(part.strip()) for part in commit.split(",") if part.strip())
    head = commit.split()[0] if commit else "?"
    sha, plus, rest = head.partition("+")
    return (sha[:7] if re.fullmatch(r"[0-9a-f]{8,40}", sha) else sha) + plus + rest


def provenance(root: Path, sources: list[str]) -> str:
    """Source files grouped by what they record: `a`, `b`: commit X, device Y, FLAGS."""
    groups: dict[tuple, list[str]] = {}
    for rel in sources:
        rec = load(root, rel)
        key = (short_commit(str(rec.get("commit") or "")), str(rec.get("device") or "device not recorded"),
               tuple(flags(rec)))
        groups.setdefault(key, []).append(rel)
    parts = []
    for (commit, device, marks), rels in groups.items():
        parts.append(", ".join(f"`{r}`" for r in rels) + f": commit `{commit}`, {device}"
                     + "".join(f"; {m}" for m in marks))
    return "<br>".join(parts)


def paper_table1() -> dict:
    """GAMMA's Table I as gamma_jax/eval/report.py holds it (read, not imported: no JAX needed here)."""
    tree = ast.parse((REPO / "gamma_jax/eval/report.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", "") == "PAPER_GAMMA" for t in node.targets):
            return ast.literal_eval(node.value)
    raise LookupError("PAPER_GAMMA not found in gamma_jax/eval/report.py")


def rng(values, fmt="{:.0f}") -> str:
    lo, hi = min(values), max(values)
    return fmt.format(lo) if fmt.format(lo) == fmt.format(hi) else f"{fmt.format(lo)}-{fmt.format(hi)}"


# --- one function a row: L loads a record; returns (what, [source files], headline) ---------------------------------

def r_render_cpu(L, f=f"{RESULTS}/render_benchmark_cpu.json"):
    rows = [r for r in L(f)["rows"] if r["backend"] == "native"]
    return ("labelled clouds/s, CPU", [f], f"448x448 -> 10000 points: native `mj_multiRay` "
            f"{rng([r['clouds_per_s'] for r in rows], '{:.1f}')} clouds/s ({len(rows)} objects, batch {rows[0]['batch']})")


def r_model(L, card):
    f = f"{RESULTS}/bench_model_{card.lower()}.json"
    t, i = L(f)["network"]["fused"]["train"], L(f)["network"]["fused"]["inference"]
    return (f"network speed, one {card}", [f], f"train step B={t['batch']}, N={t['num_points']}: {t['samples_per_s']:.1f} "
            f"samples/s with fused FPS ({t['samples_per_s'] / AUTHORS_TRAIN_SAMPLES_S:.1f}x the authors' PyTorch, "
            f"{AUTHORS_TRAIN_SAMPLES_S}); one-cloud inference {i['median_ms']:.2f} ms (authors: {AUTHORS_INFER_MS:.0f} ms)")


def r_weights(L, f="gamma_jax/assets/checkpoints/gamma_gpu/record.json"):
    rec = L(f)
    last = rec["last_epoch"]
    return ("shipped weights `gamma_gpu`", [f], f"the authors' network, stage {rec.get('stage', '?')} of warm-started "
            f"training (see its `README.md`), the default: last epoch's validation (that stage's own split: "
            f"{rec['data']['preset']}) segmentation accuracy "
            f"{last['val_seg_accuracy']:.3f}, mean IoU {last['val_mean_iou']:.3f}; `gamma_cpu` (camera frame) and "
            f"`gamma_cpu_level` are the CPU-trained A/B pair")


def arrow(rows, key, fmt="{:.1f}"):
    """'first -> second' of `key` in two rows (a checkpoint comparison's before and after)."""
    return f"{fmt.format(rows[0][key])} -> {fmt.format(rows[1][key])}"


def r_compare(L, f=f"{RESULTS}/compare_checkpoints/compare.json"):
    rec = L(f)
    a, b = rec["rows"][:2]
    pair = lambda k, fmt: arrow(rec["rows"], k, fmt)  # noqa: E731
    return ("stage 3 vs stage 2 on validation", [f], f"{rec['objects']} validation objects, {rec['clouds']} views "
            f"(`{a['checkpoint']}` -> `{b['checkpoint']}`): AP75 {pair('ap75', '{:.1f}')}, type "
            f"{pair('type_acc', '{:.1f}')} %, axis {pair('axis_err_deg', '{:.2f}')} deg, origin "
            f"{pair('origin_err_norm', '{:.2f}')} (why stage 3 ships)")


def r_stage4(L, folder=f"{RESULTS}/stage4_variety/compare"):
    files = [f"{folder}/variety_0/compare.json", f"{folder}/variety_1/compare.json", f"{folder}/real_partnet_stage3.json",
             f"{folder}/real_partnet_stage4.json"]
    v0, v1, real3, real4 = (L(f) for f in files)
    pair = arrow
    real = {k: arrow([real3["average"], real4["average"]], k) for k in ("ap75", "type_acc", "axis_err_deg")}
    return ("stage 4 (generator variety 1, 640 objects; shipped since session 8: see its README)", files,
            f"validation, variety 0 ({v0['clouds']} views): AP75 {pair(v0['rows'], 'ap75')}, axis "
            f"{pair(v0['rows'], 'axis_err_deg', '{:.2f}')} deg, origin {pair(v0['rows'], 'origin_err_norm', '{:.2f}')}; "
            f"variety 1 ({v1['clouds']} views): AP75 {pair(v1['rows'], 'ap75')}, type {pair(v1['rows'], 'type_acc')} %, "
            f"axis {pair(v1['rows'], 'axis_err_deg', '{:.2f}')} deg; the real objects: AP75 {real['ap75']}, type "
            f"{real['type_acc']} %, axis {real['axis_err_deg']} deg")


def r_permutations(L, f=f"{RESULTS}/test_time_permutations/permutations.json"):
    rec = L(f)
    cells = "; ".join(f"{r['variant']}: AP75 {r['ap75']:.1f}, origin {r['origin_err_norm']:.2f}, axis "
                      f"{r['axis_err_deg']:.2f} deg" for r in rec["rows"])
    return ("test-time permutation ensemble (opt-in `--permutations K`)", [f],
            f"{rec['clouds']} validation views: {cells}")


def r_scorer(L, f="gamma_jax/assets/checkpoints/affordance_gpu/record.json"):
    rec = L(f)
    return ("grasp scorer `affordance_gpu`", [f], f"trained on {rec['train_trials']} simulated grasp trials: last "
            f"epoch's validation ROC AUC {rec['history'][-1]['val_roc_auc']:.3f} (goal {AUC_GOAL})")


def r_free_space(L, f=f"{RESULTS}/free_space/free_space.json"):
    rec = L(f)
    row = next(r for r in rec["thresholds"] if r["max_palm_occlusion"] == 0.2)
    return ("seen-free-space test of grasps (default `max_palm_occlusion` 0.2)", [f],
            f"{rec['objects']} validation objects, {rec['trials']} simulated proposals: it drops "
            f"{100 - row['kept_fraction']:.1f} % of them, whose success is {row['dropped_success']:.1f} % against "
            f"{row['kept_success']:.1f} % kept; {row['pairs_without_grasp']} of {row['pairs']} parts left without a grasp")


def r_label_ceiling(L, f=f"{RESULTS}/grasp_label_ceiling/ceiling.json"):
    rec = L(f)
    r, c = rec["results"], rec["config"]
    other = [r[k] for k in ("revolute, contact on another part", "prismatic, contact on another part") if k in r]
    n_other = sum(g["trials"] for g in other)
    won = round(sum(g["success_rate"] * g["trials"] for g in other))
    return ("grasp labels under pose jitter (why the scorer's AUC stops near 0.8)", [f],
            f"{rec['objects_with_trials']} validation objects, {r['all']['trials']} trials x {c['repeats']} repeats at "
            f"{c['position_mm']:g} mm / {c['angle_deg']:g} deg: labels agree {100 * r['all']['agreement']:.1f} %, "
            f"ceiling AUC {r['all']['ceiling_auc']:.3f} against the scorer's {r['all']['scorer_auc']:.3f}; "
            f"{n_other} trials ({100 * n_other / r['all']['trials']:.1f} %) have their contact on a merged neighbour "
            f"and {won} of them succeed; drawer AUC "
            f"{r['prismatic, contact on the part']['scorer_auc']:.3f} with the contact on the part, "
            f"{r['prismatic']['scorer_auc']:.3f} over all")


def r_grasp(L):
    names = {"unseen_instances": "unseen instances", "unseen_categories": "unseen categories",
             "real_partnet": "the real objects"}
    files = [f"{RESULTS}/grasp/grasp_{key}.json" for key in names]
    parts = []
    for key, f in zip(names, files):
        rec, avg = L(f), L(f)["average"]
        parts.append(f"{names[key]} ({rec['objects']} objects, {avg['n_trials']} trials): top-1 "
                     f"{avg['top1_success']:.1f} % vs random {avg['random_success']:.1f} %, ROC AUC {avg['roc_auc']:.3f}")
    return ("grasp benchmark (top-1 vs a random proposal on the same part)", files, "; ".join(parts))


def r_manip(L, f=f"{RESULTS}/manipulation/table2.json"):
    table = L(f)["table2"]
    files = [f] + sorted(v["record"] for split in table.values() for v in split.values())
    parts = []
    for split, variants in table.items():
        cells = "; ".join(f"{v} " + " / ".join(f"{m['per_task'][t]['success_rate']:.0f}" if t in m["per_task"]
                                                else "-" for t in ("push-door", "pull-door", "push-drawer",
                                                                   "pull-drawer"))
                          + f" ({m['objects']} obj.)" for v, m in variants.items())
        parts.append(f"{split}: {cells}")
    return ("manipulation (Table II), success % push door / pull door / push drawer / pull drawer", files,
            "; ".join(parts))


def r_rollout_mjx(L, f=f"{RESULTS}/rollout/bench_rollout_gpu_mjx.json"):
    best = max(L(f)["rows"], key=lambda r: r["trials_per_s"])
    return ("hand rollouts, MJX on one GPU", [f], f"grasp + pull, batch {best['batch']}: {best['trials_per_s']:.0f} "
            f"trials/s ({best['physics_steps_per_s']:,.0f} physics steps/s, {best['preset']} preset, first call "
            f"{best['first_call_s']:.0f} s)")


def r_proposals(L, f=f"{RESULTS}/proposals_cpu.json"):
    rows = L(f)["rows"]
    med = lambda k: statistics.median(r[k] for r in rows)  # noqa: E731
    return ("grasp proposals, 2-core CPU", [f], f"median over {len(rows)} parts: {med('grasps_valid'):.0f} valid grasps "
            f"of {rows[0]['grasps_requested']} in {med('grasps_cpu_s'):.2f} CPU-s; {med('pushes_valid'):.0f} pushes in "
            f"{med('pushes_cpu_s'):.3f} CPU-s")


def r_rollout(L, f=f"{RESULTS}/bench_rollout_cpu.json"):
    best = lambda e: max((r for r in L(f)["rows"] if r["engine"] == e), key=lambda r: r["trials_per_s"])  # noqa: E731
    n, m = best("native"), best("mjx")
    return ("hand rollouts, 2-core CPU", [f], f"grasp + {L(f)['pull_m'] * 100:.0f} cm pull: `mujoco.rollout` "
            f"{n['trials_per_s']:.0f} trials/s ({n['physics_steps_per_s']:,.0f} physics steps/s, batch {n['batch']}); "
            f"MJX on the CPU {m['trials_per_s']:.1f} trials/s")


def r_refit(L, f=f"{RESULTS}/bench_refit_cpu/bench_refit.json"):
    rec, acc = L(f), L(f)["accuracy"]
    speed = ", ".join(f"{r['trials_per_s']:.1f} at batch {r['batch']}" for r in rec["rows"])
    return ("the refit, 2-core CPU", [f], f"jitted, vmapped Hungarian-matched refits/s: {speed}; synthetic doors: axis "
            f"error {acc['axis_err_deg_before_median']:.0f} -> {acc['door_axis_err_deg_after_median']:.2f} deg median, "
            f"drawers -> {acc['drawer_axis_err_deg_after_median']:.2f} deg")


def r_table1(L):
    files = [f"{RESULTS}/modeling/{s}_clean.json" for s in ("unseen-instances", "unseen-categories")]
    a, b = (L(f)["average"]["ap75"] for f in files)
    p = paper_table1()
    return ("Table I, clean", files, f"AP75 {a:.1f} / {b:.1f} (unseen instances / categories; paper: "
            f"{p['unseen-instances']['average'][0]} / {p['unseen-categories']['average'][0]}); all averages and "
            f"sensor realism in the table below")


def r_real(L, f=f"{RESULTS}/modeling/real_partnet.json"):
    rec = L(f)
    cats = "; ".join(f"{c} AP75 {m['ap75']:.1f}, type {m['type_acc']:.1f} %, axis {m['axis_err_deg']:.2f} deg"
                     for c, m in rec["per_category"].items())
    ids = ", ".join(sorted(Path(o).name for o in rec["config"]["objects"]))
    return ("real PartNet-Mobility objects", [f], f"objects {ids}, {rec['config']['states']} states x "
            f"{rec['config']['views']} views: {cats}")


def r_diagnose(L, f=f"{RESULTS}/diagnose_modeling/diagnose.json"):
    v = {r["variant"]: r for r in L(f)["rows"]}
    net, true = v["network (default clustering)"], v["network segmentation + true vectors"]
    fr = lambda r: r["per_category_ap75"]["refrigerator"]  # noqa: E731
    return ("where the error comes from", [f], f"{L(f)['objects']} validation objects: true offsets/projections lift "
            f"AP75 from {net['ap75']:.1f} to {true['ap75']:.1f} (refrigerator {fr(net):.1f} -> {fr(true):.1f}): the "
            f"vector regression limits the clustering; origin error "
            f"{v['origin orthogonal_median']['origin_err_norm']:.1f} with the orthogonal median, "
            f"{net['origin_err_norm']:.1f} near-axis")


def r_closed(L, f=f"{RESULTS}/diagnose_closed_parts/closed_parts.json"):
    rec = L(f)
    t = rec["table"]
    found = lambda kind, lo, hi: [r["found"] for r in t.values() if r["type"] == kind and lo <= r["fraction"] <= hi]  # noqa: E731
    span = lambda v: f"{min(v):.0f} %" if round(min(v)) == round(max(v)) else f"{min(v):.0f}-{max(v):.0f} %"  # noqa: E731
    return ("parts found by opening (why pulls fail in perception)", [f],
            f"{rec['objects']} validation objects: drawers open under a tenth of their range found (IoU >= 0.5) in "
            f"{span(found('prismatic', 0, 0.1))} of clouds, open half or more in {span(found('prismatic', 0.5, 1))}; "
            f"doors {span(found('revolute', 0, 0.1))} against {span(found('revolute', 0.5, 1))}")


def r_clusterers(L, f=f"{RESULTS}/ablate_clusterers/ablate_clusterers.json"):
    rec = L(f)
    cells = []
    for label, run in rec["passes"].items():
        rows = run["rows"]
        best = max(rows[1:], key=lambda r: r["ap75"])
        cells.append(f"{label}: AP75 {rows[0]['ap75']:.1f} -> {best['ap75']:.1f} ({best['variant']})")
    return ("splitting chained clusters (HDBSCAN after DBSCAN)", [f], f"{rec['objects']} validation objects, "
            f"{rec['views']} views, DBSCAN -> its best variant: " + "; ".join(cells)
            + " (the host default since 2026-12-17)")


def r_table1_split(L):
    cells = []
    files = []
    for split in ("unseen-instances", "unseen-categories"):
        a, b = (f"{RESULTS}/{folder}/{split}_clean.json" for folder in ("modeling_default", "modeling_split"))
        files += [a, b]
        cells.append(f"{split} {L(a)['average']['ap75']:.1f} -> {L(b)['average']['ap75']:.1f}")
    return ("Table I with the `split` infer preset (paired, same commit)", files, "AP75 default -> split: "
            + "; ".join(cells) + " (chosen on validation; the host default since 2026-12-17)")


def r_latency(L, where, name):
    f = f"{RESULTS}/{where}/latency.json"
    rows = []
    for m in L(f)["modes"]:
        c, n, k = m["cloud_to_model"], m["network"], m["clustering_and_voting"]
        where_ = "jitted in JAX" if m.get("clusterer") == "jax" else "in host numpy + scikit-learn"
        rows.append(f"{m.get('clusterer', 'sklearn')} clusterer {c['median_ms']:.1f} ms median, p90 {c['p90_ms']:.1f} "
                    f"(network {n['median_ms']:.1f}, clustering + voting {k['median_ms']:.1f} {where_})")
    batched = [t for t in L(f).get("throughput", []) if "on_device_clouds_per_s" in t]
    extra = "".join(f"; batch {t['batch']} left on the device: {t['on_device_clouds_per_s']:,.1f} clouds/s"
                    for t in batched)
    return (f"cloud-to-model latency, {name}", [f], "; ".join(rows) + extra + f"; goals <= {LATENCY_GOAL_MS:.0f} ms, "
            f"<= {JAX_LATENCY_GOAL_MS:.0f} ms with the jax clusterer")


def r_rollout_cores(L, f=f"{RESULTS}/device_session/rollout/bench_rollout_gpu_machine_native.json"):
    rec = L(f)
    best = max(rec["rows"], key=lambda r: r["trials_per_s"])
    return (f"hand rollouts, `mujoco.rollout` on all {rec['cpu_count']} cores of the GPU machine", [f],
            f"grasp + {rec['pull_m'] * 100:.0f} cm pull of {best['object']}, batch {best['batch']}: "
            f"{best['trials_per_s']:.0f} trials/s ({best['physics_steps_per_s']:,.0f} physics steps/s, "
            f"{best['control_steps']} control steps x {best['substeps']} substeps)")


def r_split_render(L, f=f"{RESULTS}/device_session/split_render/split_render.json"):
    rec = L(f)
    best = max(rec["rows"], key=lambda r: r["clouds_per_s"])
    return ("a training split rendered end to end, set-up included", [f],
            f"{best['objects']} objects x {rec['states']} states x {rec['views']} views ({rec['points']} points): "
            f"{best['clouds_per_s']:.0f} clouds/s with {best['workers']} conversion workers; goal >= "
            f"{SPLIT_RENDER_GOAL:,} clouds/s")


def r_frames(L):
    files = [f"{RESULTS}/modeling_cpu_{fr}_frame/unseen-{s}_clean.json" for fr in ("level", "camera")
             for s in ("instances", "categories")]
    e = [L(f)["average"]["axis_err_deg"] for f in files]
    return ("level vs camera input frame", files, f"same CPU recipe, unseen instances / categories: axis error "
            f"{e[0]:.2f} / {e[1]:.2f} deg levelled against {e[2]:.2f} / {e[3]:.2f} in the camera frame")


SUMMARY = [r_render_cpu, lambda L: r_model(L, "H100"), lambda L: r_model(L, "H200"), r_weights,
           r_compare, r_stage4, r_permutations, r_scorer, r_label_ceiling, r_free_space, r_grasp, r_manip, r_proposals, r_rollout,
           r_rollout_mjx, r_refit, r_table1, r_real, r_diagnose, r_closed, r_clusterers, r_table1_split,
           lambda L: r_latency(L, "latency_cpu", "2-core CPU"),
           lambda L: r_latency(L, "device_session/latency", "one H200"), r_rollout_cores, r_split_render,
           r_frames]
UNRECORDED = [  # results with no machine-readable record: named, never quoted
    ("labelled-cloud pictures", f"{RESULTS}/gallery/", "every category and both real PartNet-Mobility objects"),
]


def block_summary(root: Path) -> str:
    L = lambda rel: load(root, rel)  # noqa: E731
    lines = ["| what | headline | source: file, commit, device |", "|---|---|---|"]
    for fn in SUMMARY:
        what, files, headline = fn(L)
        lines.append(f"| {what} | {headline} | {provenance(root, files)} |")
    for what, rel, note in UNRECORDED:  # the file must exist; one that says `+dirty` is flagged like a record
        text = (root / rel).read_text() if (root / rel).is_file() else "" if (root / rel).is_dir() else None
        if text is None:
            raise FileNotFoundError(f"{rel} (named by the README's results table) is missing")
        dirty = "; **DIRTY SNAPSHOT** (it names a `+dirty` tree)" if "+dirty" in text else ""
        lines.append(f"| {what} | see the file | `{rel}`: {note}{dirty} |")
    return "\n".join(lines)


def block_table1(root: Path) -> str:
    paper = paper_table1()
    lines = ["| split | sensor | AP75 % | type % | axis deg | origin | source: file, commit, device |",
             "|---|---|---|---|---|---|---|"]
    for split in ("unseen-instances", "unseen-categories"):
        for sensor in ("clean", "realistic"):
            f = f"{RESULTS}/modeling/{split}_{sensor}.json"
            m = load(root, f)["average"]
            lines.append(f"| {split} | {sensor} | {m['ap75']:.1f} | {m['type_acc']:.1f} | {m['axis_err_deg']:.2f} | "
                         f"{m['origin_err_norm']:.2f} | {provenance(root, [f])} |")
        p = paper[split]["average"]
        lines.append(f"| {split} | GAMMA (paper) | {p[0]:.1f} | {p[1]:.1f} | {p[2]:.2f} | {p[3]:.2f} | "
                     f"`gamma_jax/eval/report.py` (`PAPER_GAMMA`) |")
    return "\n".join(lines)


BLOCKS = {"summary": block_summary, "table1": block_table1}


def render(readme: str, root: Path = REPO) -> tuple[str, list[str]]:
    """README text with every generated block rewritten, and the names of the blocks that changed."""
    changed = []
    for name, fn in BLOCKS.items():
        pat = re.compile(rf"(<!-- results:begin {name} -->\n)(.*?)(<!-- results:end {name} -->)", re.S)
        match = pat.search(readme)
        if match is None:
            raise SystemExit(f"README.md has no block `<!-- results:begin {name} -->` ... `<!-- results:end {name} -->`")
        body = fn(root) + "\n"
        if match.group(2) != body:
            changed.append(name)
            readme = readme[:match.start(2)] + body + readme[match.end(2):]
    return readme, changed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    mode = ap.add_mutually_exclusive_group(required=True)
    mode.add_argument("--write", action="store_true", help="rewrite README.md's generated blocks")
    mode.add_argument("--check", action="store_true", help="exit 1 if a generated block differs from the files")
    ap.add_argument("--readme", type=Path, default=REPO / "README.md")
    args = ap.parse_args(argv)
    text, changed = render(args.readme.read_text())
    if args.write:
        args.readme.write_text(text)
        print(f"rewrote {', '.join(changed) or 'nothing (in sync)'}")
        return 0
    for name in changed:
        print(f"README block `{name}` differs from the results files: run experiments/readme_results.py --write",
              file=sys.stderr)
    return 1 if changed else 0


if __name__ == "__main__":
    sys.exit(main())
