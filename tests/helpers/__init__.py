"""Builders shared by several test files (import them from here; test modules never import each other).

REPO is the checkout's root, computed from this file's place (tests/helpers/__init__.py), not from the caller's.
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]


def load_experiment(name: str):
    """The module of script experiments/NAME.py (the experiments folder is not a package)."""
    spec = importlib.util.spec_from_file_location(name, REPO / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
