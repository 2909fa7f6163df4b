"""Procedural objects turned into MJCF folders ahead of the renderer, in worker processes.

Rendering a split on an accelerator is one GPU call per object after the scene is built; building it (generate the
object, write its MJCF and meshes: ~0.19 CPU-s an object, mostly `objects.mjcf.convert`) used to run in the same
loop, so the accelerator waited on one CPU core for most of a split. `converted_objects` runs the conversions in a
pool of spawned processes (never forked: the parent holds JAX's threads) while the caller renders, and yields the
MJCF paths in split order, so results are the same files and the same order as the sequential loop.
"""

from __future__ import annotations

import concurrent.futures
import multiprocessing
from collections.abc import Iterator, Sequence
from pathlib import Path

from gamma_jax.data.splits import ObjectSpec

# Below this many usable CPUs the pool only competes with the renderer for cores: convert inline.
MIN_CPUS_FOR_POOL = 4


def convert_spec(spec: ObjectSpec, folder: str, cache_dir: str | None) -> str:
    """Generate `spec`'s object and write its MJCF model under `folder`; the path of the model's XML."""
    from gamma_jax.objects.mjcf import convert
    from gamma_jax.objects.procedural import generate

    obj = generate(spec.category, spec.seed, spec.variety)
    return str(convert(obj, Path(folder), cache_dir=cache_dir).xml_path)


def default_workers() -> int:
    """Conversion processes for this machine: 0 (inline) below MIN_CPUS_FOR_POOL usable CPUs, else up to 8, one
    core left for the renderer."""
    from gamma_jax.sim.engine_native import usable_cpus

    cpus = usable_cpus()
    return 0 if cpus < MIN_CPUS_FOR_POOL else min(8, cpus - 1)


def converted_objects(specs: Sequence[ObjectSpec], folders: Sequence[Path], *, cache_dir=None,
                      workers: int | None = None) -> Iterator[tuple[ObjectSpec, Path]]:
    """(spec, MJCF xml path) for each spec, in order; spec k is written under folders[k]. `workers` processes
    convert ahead of the consumer (None: `default_workers()`; 0: inline, one at a time)."""
    if len(folders) != len(specs):
        raise ValueError(f"converted_objects: {len(specs)} specs but {len(folders)} folders")
    cache = None if cache_dir is None else str(cache_dir)
    workers = default_workers() if workers is None else int(workers)
    if workers <= 0 or len(specs) < 2:
        for spec, folder in zip(specs, folders):
            yield spec, Path(convert_spec(spec, str(folder), cache))
        return
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=workers, mp_context=context) as pool:
        futures = [pool.submit(convert_spec, spec, str(folder), cache) for spec, folder in zip(specs, folders)]
        try:
            for spec, future in zip(specs, futures):
                yield spec, Path(future.result())
        finally:
            for future in futures:
                future.cancel()
