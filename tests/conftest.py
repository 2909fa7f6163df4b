"""Shared test fixtures: CPU JAX with the persistent compilation cache, and the shared real samples."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.helpers import REPO  # the checkout's root, wherever the importing file sits

os.environ.setdefault("JAX_PLATFORMS", "cpu")
os.environ.setdefault("GAMMA_JAX_CACHE", str(REPO / ".cache"))

import jax  # noqa: E402

jax.config.update("jax_compilation_cache_dir", str(REPO / ".cache" / "jax"))
jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.5)


def shared_samples_dir() -> Path:
    """../shared/partnet_mobility_samples beside the checkout (or $GAMMA_JAX_SHARED/partnet_mobility_samples)."""
    base = Path(os.environ.get("GAMMA_JAX_SHARED", REPO.parent / "shared"))
    return base / "partnet_mobility_samples"


@pytest.fixture(scope="session")
def shared_samples() -> Path:
    path = shared_samples_dir()
    if not (path / "7236").is_dir() or not (path / "46236").is_dir():
        pytest.skip(f"shared PartNet-Mobility samples not found at {path}")
    return path
