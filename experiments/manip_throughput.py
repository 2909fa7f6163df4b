"""Whole-machine throughput of manipulation records that ran side by side (issue 13's trials/min goal).

    python experiments/manip_throughput.py --results experiments/results/manipulation_gpu --wall 412 \
        --processes 8 --cores 16

Each `manip_*.json` under RESULTS is one `gamma-jax eval manipulation` process; they ran at once, so the machine's
throughput is the sum of their trials over the wall time of the whole run (`--wall`, seconds, measured by the
caller from the first start to the last finish; without it the slowest record's own seconds), and also counted
after each process's first object (which pays every compile). Writes RESULTS/throughput.json and .md with every
record's commit, device, variant, trials, physics steps a trial and seconds. Reads records only.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


REQUIRED = ("variant", "objects", "n_trials", "physics_steps", "seconds", "trials_per_minute", "trials",
            "per_object_timing", "commit", "device")


def summarise(records: dict[str, dict], wall: float | None) -> dict:
    """Machine-wide trials/min of records that ran at once; `records`: {name: manipulation record}."""
    if not records:
        raise ValueError("no records to summarise")
    if wall is not None and not wall > 0:
        raise ValueError(f"--wall must be a positive number of seconds, got {wall!r}")
    trials = sum(r["n_trials"] for r in records.values())
    steps = sum(r["physics_steps"] for r in records.values())
    executed = sum(sum(1 for t in r["trials"] if "final" in t) for r in records.values())
    seconds = wall if wall is not None else max(r["seconds"] for r in records.values())
    steady = [t for r in records.values() for t in r["per_object_timing"][1:] if t["trials"]]
    steady_rate = None
    if steady:  # each process's objects after its first, over the longest such stretch of any process
        stretch = max(sum(t["seconds"] for t in r["per_object_timing"][1:]) for r in records.values())
        steady_rate = 60.0 * sum(t["trials"] for t in steady) / max(stretch, 1e-9)
    return {"processes": len(records), "trials": trials, "executed_trials": executed, "physics_steps": steps,
            "steps_per_executed_trial": steps / max(executed, 1), "wall_s": seconds,
            "trials_per_minute": 60.0 * trials / max(seconds, 1e-9), "steady_trials_per_minute": steady_rate,
            "records": {name: {"variant": r["variant"], "objects": r["objects"], "trials": r["n_trials"],
                               "seconds": r["seconds"], "trials_per_minute": r["trials_per_minute"],
                               "commit": r["commit"], "device": r["device"], "command": r.get("command")}
                        for name, r in records.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--results", required=True)
    parser.add_argument("--wall", type=float, default=None, help="seconds of the whole parallel run")
    parser.add_argument("--processes", type=int, default=None, help="processes that ran (checked against records)")
    parser.add_argument("--cores", type=int, default=None, help="CPU cores of the machine (recorded)")
    args = parser.parse_args()
    folder = Path(args.results)
    records = {}
    for path in sorted(folder.glob("manip_*.json")):
        try:
            record = json.loads(path.read_text())
        except ValueError as error:
            raise SystemExit(f"{path}: not JSON ({error})") from error
        missing = [key for key in REQUIRED if key not in record] if isinstance(record, dict) else list(REQUIRED)
        if missing:
            raise SystemExit(f"{path}: not a record of `gamma-jax eval manipulation` (no {', '.join(missing)})")
        records[path.stem] = record
    if not records:
        raise SystemExit(f"{folder}: no manip_*.json records")
    if args.processes is not None and args.processes != len(records):
        raise SystemExit(f"{folder}: {len(records)} records, but --processes {args.processes} ran "
                         f"(a process died before writing its record? see its .log)")
    summary = {**summarise(records, args.wall), "cores": args.cores}
    (folder / "throughput.json").write_text(json.dumps(summary, indent=1) + "\n")
    devices = sorted({r["device"] for r in summary["records"].values()})
    commits = sorted({r["commit"] for r in summary["records"].values()})
    steady = summary["steady_trials_per_minute"]
    lines = ["# Whole-pipeline manipulation throughput", "",
             f"`python experiments/manip_throughput.py --results {args.results}"
             + (f" --wall {args.wall:g}" if args.wall else "") + "`", "",
             f"{summary['processes']} processes at once on {', '.join(devices)}"
             + (f", {args.cores} CPU cores" if args.cores else "") + f"; commit {', '.join(commits)}.", "",
             f"**{summary['trials_per_minute']:.1f} whole-pipeline trials/min** ({summary['trials']} trials in "
             f"{summary['wall_s']:.0f} s of wall time; "
             + (f"{steady:.1f} after each process's first object; " if steady is not None else "")
             + f"{summary['steps_per_executed_trial']:.0f} physics steps an executed trial).", "",
             "| record | variant | objects | trials | seconds | trials/min |", "|---|---|---|---|---|---|"]
    lines += [f"| {name} | {r['variant']} | {r['objects']} | {r['trials']} | {r['seconds']:.0f} | "
              f"{r['trials_per_minute']:.1f} |" for name, r in summary["records"].items()]
    (folder / "throughput.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
