"""Builders shared by several test files (import them from here; test modules never import each other).

REPO is the checkout's root, computed from this file's place (tests/helpers/__init__.py), not from the caller's.
"""

from __future__ import annotations

from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
