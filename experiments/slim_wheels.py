"""Shrink the device wheels in .whl/ so the travelling tree stays under the device's 64 MiB.

The mujoco wheel carries its experimental studio viewer (~16 MB packed) and mujoco-mjx its test models (~6 MB);
neither is imported by gamma_jax. This rewrites each wheel without those members and drops them from its RECORD,
so `pip install --no-index .whl/*.whl` still installs cleanly. Run after ../shared/tools/gpu-wheels.sh:
    python3 experiments/slim_wheels.py .whl
"""

from __future__ import annotations

import argparse
import os
import tempfile
import zipfile
from pathlib import Path

DROP_PREFIXES = ("mujoco/experimental/", "mujoco/mjx/test_data/")


def slim(wheel: Path) -> tuple[int, int]:
    """Rewrite `wheel` in place without the DROP_PREFIXES members; returns (bytes before, bytes after)."""
    before = wheel.stat().st_size
    with zipfile.ZipFile(wheel) as source:
        members = [info for info in source.infolist() if not info.filename.startswith(DROP_PREFIXES)]
        if len(members) == len(source.infolist()):
            return before, before
        handle, tmp = tempfile.mkstemp(suffix=".whl", dir=wheel.parent)
        os.close(handle)
        with zipfile.ZipFile(tmp, "w", zipfile.ZIP_DEFLATED) as target:
            for info in members:
                data = source.read(info)
                if info.filename.endswith(".dist-info/RECORD"):
                    lines = data.decode().splitlines()
                    data = ("\n".join(line for line in lines if not line.startswith(DROP_PREFIXES)) + "\n").encode()
                target.writestr(info, data)
    os.replace(tmp, wheel)
    return before, wheel.stat().st_size


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", type=Path, help="folder of wheels (.whl)")
    args = parser.parse_args()
    wheels = sorted(args.folder.glob("*.whl"))
    if not wheels:
        raise SystemExit(f"no wheels in {args.folder}")
    for wheel in wheels:
        before, after = slim(wheel)
        print(f"{wheel.name}: {before / 2**20:.1f} -> {after / 2**20:.1f} MiB")


if __name__ == "__main__":
    main()
