"""The package as a user gets it: a built wheel installed outside the source tree finds its shipped weights."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy as np
import pytest

from tests.helpers import REPO


def _build_wheel(tmp_path: Path) -> Path:
    """Build from a copy of the sources (no build/ or egg-info left in the checkout), without build isolation."""
    src = tmp_path / "src"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(REPO / name, src / name)
    shutil.copytree(REPO / "gamma_jax", src / "gamma_jax", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    run = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "--wheel-dir",
                          str(tmp_path / "dist"), str(src)], capture_output=True, text=True, timeout=300)
    output = run.stdout + run.stderr
    assert run.returncode == 0, output[-6000:]
    for warning in ("eprecat", "would be ignored"):  # the old license table; data folders taken for packages
        assert warning not in output, output[-6000:]
    (wheel,) = (tmp_path / "dist").glob("gamma_jax-*.whl")
    return wheel


@pytest.mark.slow
def test_installed_wheel_predicts_with_the_shipped_weights(tmp_path):
    wheel = _build_wheel(tmp_path)
    names = zipfile.ZipFile(wheel).namelist()
    assert "gamma_jax/py.typed" in names
    for shipped in ("gamma_gpu", "gamma_cpu"):
        assert f"gamma_jax/assets/checkpoints/{shipped}/net_config.json" in names
        assert any(n.startswith(f"gamma_jax/assets/checkpoints/{shipped}/variables/") for n in names)

    target = tmp_path / "site"
    install = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--target", str(target),
                              str(wheel)], capture_output=True, text=True, timeout=300)
    assert install.returncode == 0, install.stderr[-3000:]
    assert "eprecat" not in install.stdout + install.stderr

    work = tmp_path / "elsewhere"  # outside the source tree: nothing can come from the checkout
    work.mkdir()
    cloud = np.random.default_rng(0).uniform(-0.3, 0.3, (2048, 3)).astype(np.float32) + [0.0, 0.0, 2.0]
    np.save(work / "cloud.npy", cloud.astype(np.float32))
    env = {**os.environ, "PYTHONPATH": str(target), "JAX_PLATFORMS": "cpu",
           "JAX_COMPILATION_CACHE_DIR": str(REPO / ".cache" / "jax"),
           "JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS": "0.5"}
    # one interpreter for both lookups: where gamma_jax is imported from, and where the shipped weights are found
    where = subprocess.run([sys.executable, "-c", "import gamma_jax; print(gamma_jax.__file__); "
                            "from gamma_jax.infer.predict import default_checkpoint; print(default_checkpoint())"],
                           cwd=work, env=env, capture_output=True, text=True, timeout=120)
    assert where.returncode == 0, where.stderr[-3000:]
    package_file, shipped = where.stdout.strip().splitlines()
    assert Path(package_file).is_relative_to(target), where.stdout + where.stderr
    run = subprocess.run([str(target / "bin" / "gamma-jax"), "predict", "cloud.npy", "--up", "0", "-1", "0",
                          "--out", "pred.json"], cwd=work, env=env, capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    result = json.loads((work / "pred.json").read_text())
    assert result["checkpoint"] == "gamma_jax/assets/checkpoints/gamma_gpu"  # records name it package-relative
    assert Path(shipped) == target / "gamma_jax" / "assets" / "checkpoints" / "gamma_gpu", \
        where.stdout + where.stderr  # ... and the weights come from the installed package
    (estimate,) = result["estimates"]
    assert len(estimate["point_class"]) == 2048
