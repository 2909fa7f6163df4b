"""CoACD convex decomposition with an on-disk cache (CoACD takes seconds to minutes a mesh).

`CoacdParams` are CoACD's settings. Cache: `<cache_dir>/<sha256>.npz` holding CoACD's raw output (`count`, `v0`,
`f0`, ...), written atomically (temporary file + `os.replace`) and read with `allow_pickle=False`. The hash covers the
welded float64 vertices, int64 faces, the CoACD settings (`CoacdParams.cache_key`) and `CACHE_VERSION`. Default
directory: `$GAMMA_JAX_CACHE/coacd`, else `~/.cache/gamma_jax/coacd`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import tempfile
import time
import zipfile
from pathlib import Path

import numpy as np

CACHE_VERSION = "gamma_jax-coacd-v1"


@dataclasses.dataclass(frozen=True)
class CoacdParams:
    """CoACD's settings (`coacd.run_coacd`); each changes its output, so together they key the cache."""

    threshold: float = 0.06
    max_hulls: int = 16
    preprocess: str = "auto"
    preprocess_resolution: int = 50
    resolution: int = 2000
    mcts_iterations: int = 100
    seed: int = 0

    def cache_key(self) -> dict:
        """The settings under the names the cache hash has always used (`coacd_<field>`): old caches stay valid."""
        return {f"coacd_{name}": value for name, value in dataclasses.asdict(self).items()}


@dataclasses.dataclass(frozen=True)
class HullStats:
    """CoACD work done: fresh decompositions, cache hits, and seconds spent (decomposing or reading cache)."""

    coacd_runs: int = 0
    cache_hits: int = 0
    seconds: float = 0.0

    def plus(self, other: HullStats) -> HullStats:
        return HullStats(self.coacd_runs + other.coacd_runs, self.cache_hits + other.cache_hits,
                         self.seconds + other.seconds)

    def as_dict(self) -> dict:
        return {"runs": self.coacd_runs, "cache_hits": self.cache_hits, "seconds": round(self.seconds, 3)}


def cache_root() -> Path:
    """Where gamma_jax keeps its caches: $GAMMA_JAX_CACHE, else ~/.cache/gamma_jax."""
    root = os.environ.get("GAMMA_JAX_CACHE")
    return Path(root) if root else Path.home() / ".cache" / "gamma_jax"


def default_cache_dir() -> Path:
    return cache_root() / "coacd"


def mesh_hash(vertices: np.ndarray, faces: np.ndarray, params: CoacdParams) -> str:
    digest = hashlib.sha256()
    digest.update(CACHE_VERSION.encode())
    digest.update(json.dumps(params.cache_key(), sort_keys=True).encode())
    digest.update(np.ascontiguousarray(vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


def _read_cache(path: Path) -> list[tuple[np.ndarray, np.ndarray]] | None:
    try:
        with np.load(path, allow_pickle=False) as data:
            return [(data[f"v{i}"].astype(np.float64), data[f"f{i}"].astype(np.int64))
                    for i in range(int(data["count"]))]
    except (OSError, ValueError, KeyError, zipfile.BadZipFile):
        return None


def _write_cache(path: Path, parts: list[tuple[np.ndarray, np.ndarray]]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays = {"count": np.asarray(len(parts), dtype=np.int64)}
    for i, (v, f) in enumerate(parts):
        arrays[f"v{i}"] = np.asarray(v, dtype=np.float64)
        arrays[f"f{i}"] = np.asarray(f, dtype=np.int64)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=path.stem, suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            np.savez(handle, **arrays)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def coacd_decompose(vertices: np.ndarray, faces: np.ndarray, params: CoacdParams,
                    cache_dir: Path) -> tuple[list[tuple[np.ndarray, np.ndarray]], HullStats]:
    """CoACD's convex parts of a welded mesh, from the on-disk cache when this exact input was seen before."""
    start = time.perf_counter()
    path = Path(cache_dir) / f"{mesh_hash(vertices, faces, params)}.npz"
    cached = _read_cache(path) if path.exists() else None
    if cached is not None:
        return cached, HullStats(cache_hits=1, seconds=time.perf_counter() - start)
    import coacd  # imported here: the native library is only needed when something is decomposed

    coacd.set_log_level("error")
    mesh = coacd.Mesh(np.ascontiguousarray(vertices, np.float64), np.ascontiguousarray(faces, np.int32))
    result = coacd.run_coacd(mesh, threshold=params.threshold, max_convex_hull=params.max_hulls,
                             preprocess_mode=params.preprocess, preprocess_resolution=params.preprocess_resolution,
                             resolution=params.resolution, mcts_iterations=params.mcts_iterations, seed=params.seed)
    parts = [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in result]
    _write_cache(path, parts)
    return parts, HullStats(coacd_runs=1, seconds=time.perf_counter() - start)
