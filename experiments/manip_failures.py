"""Why Table II's trials failed: every trial of the manipulation records sorted into one outcome class
(`gamma_jax.eval.failures`: perception, lost grip, wrong way, no motion, overshoot, undershoot).

    python experiments/manip_failures.py --results experiments/results/manipulation

Reads every `manip_*.json` under RESULTS (the real objects' folder included), writes RESULTS/failures.json and
RESULTS/failures.md; each row names its record, and the files list every record's commit and device. Reads records
only: no simulation, seconds on any machine.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from gamma_jax.eval.failures import failure_table, markdown

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--results", default="experiments/results/manipulation")
    args = parser.parse_args()
    folder = Path(args.results)
    paths = sorted(folder.rglob("manip_*.json"))
    if not paths:
        raise SystemExit(f"{folder}: no manip_*.json records of `gamma-jax eval manipulation`")
    tables, sources = {}, {}
    for path in paths:
        try:
            record = json.loads(path.read_text())
            trials = record["trials"]
        except (ValueError, KeyError) as error:
            raise SystemExit(f"{path}: not a record of `gamma-jax eval manipulation` ({error!r})") from error
        name = path.relative_to(folder).with_suffix("").as_posix()
        try:
            tables[name] = failure_table(trials)
        except ValueError as error:
            raise SystemExit(f"{path}: {error}") from error
        rel = path.resolve().relative_to(REPO).as_posix() if path.resolve().is_relative_to(REPO) else path.name
        sources[name] = {"file": rel, "commit": record.get("commit"), "device": record.get("device"),
                         "command": record.get("command")}
    (folder / "failures.json").write_text(json.dumps({"tables": tables, "sources": sources}, indent=1) + "\n")
    lines = ["# Why the trials failed", "",
             "`python experiments/manip_failures.py --results " + args.results + "` over the records below "
             "(classes: `gamma_jax/eval/failures.py`; `lost grip` needs records that hold the finger gap, written "
             "from 2026-12-17 on; `contact on another part` needs records that hold the contact's part, written "
             "from session 13 on: older records count 0 there).", ""]
    lines += markdown(tables)
    lines += ["", "| record | commit | device |", "|---|---|---|"]
    lines += [f"| {name} | `{s['commit']}` | {s['device']} |" for name, s in sources.items()]
    (folder / "failures.md").write_text("\n".join(lines) + "\n")
    print("\n".join(markdown(tables)))


if __name__ == "__main__":
    main()
