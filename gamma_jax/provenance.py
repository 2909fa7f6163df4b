"""Where a result came from: the git commit and the device, recorded in every result file."""

from __future__ import annotations

import os
import subprocess
from pathlib import Path

import jax

COMMIT_ENV = "GAMMA_JAX_COMMIT"  # set it where the checkout has no .git (e.g. a copied tree on the GPU machine)


RESULTS_DIR = "experiments/results"


def git_commit() -> str:
    """$GAMMA_JAX_COMMIT when set (a copied tree whose .git is stale or absent, e.g. on the GPU machine), else the
    checkout's commit (with '+dirty' when tracked files outside `experiments/results/` changed: a benchmark writing
    its records there does not make the code it runs dirty) when this package is a git checkout's, else
    'gamma_jax==VERSION (installed, no checkout)' (a wheel install, whose folder may sit inside another repository)."""
    if os.environ.get(COMMIT_ENV):
        return os.environ[COMMIT_ENV]
    repo = Path(__file__).resolve().parents[1]
    try:
        top = subprocess.run(["git", "rev-parse", "--show-toplevel"], cwd=repo, capture_output=True, text=True,
                             check=True)
        if Path(top.stdout.strip()).resolve() != repo:
            return _installed()
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=repo, capture_output=True, text=True, check=True)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                f":(exclude){RESULTS_DIR}"], cwd=repo, capture_output=True, text=True, check=True)
        return sha.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.CalledProcessError):
        return _installed()


def _installed() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return f"gamma_jax=={version('gamma_jax')} (installed, no checkout)"
    except PackageNotFoundError:
        return "unknown"


def device_description() -> str:
    """'<count> x <kind> (<platform>)' of the default JAX backend, e.g. '1 x NVIDIA H100 80GB HBM3 (gpu)'."""
    devices = jax.devices()
    return f"{len(devices)} x {devices[0].device_kind} ({devices[0].platform})"
