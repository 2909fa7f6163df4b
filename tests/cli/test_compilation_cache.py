"""The CLI turns on JAX's persistent compilation cache under $GAMMA_JAX_CACHE/jax/<jaxlib and CPU>, keeps a
directory the process already set, and stays off with GAMMA_JAX_COMPILE_CACHE=0."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import jaxlib

from gamma_jax.cli.common import enable_compilation_cache, host_scope

PROBE = ("import jax; from gamma_jax.cli.common import enable_compilation_cache as e; "
         "print(e()); print(jax.config.jax_compilation_cache_dir)")


def run_probe(env_extra, tmp_path):
    import os

    env = {k: v for k, v in os.environ.items() if k not in ("GAMMA_JAX_CACHE", "GAMMA_JAX_COMPILE_CACHE")}
    env.update(env_extra, JAX_PLATFORMS="cpu")
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True, env=env, cwd=tmp_path,
                          check=True)
    return done.stdout.split()


def test_cache_goes_under_gamma_jax_cache(tmp_path):
    returned, configured = run_probe({"GAMMA_JAX_CACHE": str(tmp_path / "c")}, tmp_path)
    assert returned == configured
    scoped = Path(returned)
    assert scoped.parent == tmp_path / "c" / "jax" and scoped.name == host_scope()
    assert scoped.name.startswith(f"jaxlib{jaxlib.__version__}-")


def test_cache_off(tmp_path):
    returned, configured = run_probe({"GAMMA_JAX_CACHE": str(tmp_path / "c"), "GAMMA_JAX_COMPILE_CACHE": "0"},
                                     tmp_path)
    assert returned == "None" and configured == "None"


def test_a_directory_already_set_is_kept():
    import jax

    before = jax.config.jax_compilation_cache_dir  # the test session's (tests/conftest.py)
    assert before
    assert enable_compilation_cache() == before and jax.config.jax_compilation_cache_dir == before


def test_a_malformed_switch_is_named(tmp_path, monkeypatch, capsys):
    from gamma_jax.cli import main

    monkeypatch.setenv("GAMMA_JAX_COMPILE_CACHE", "maybe")
    assert main(["eval", "table2", "--results", str(tmp_path)]) == 2
    assert "GAMMA_JAX_COMPILE_CACHE='maybe'" in capsys.readouterr().err
