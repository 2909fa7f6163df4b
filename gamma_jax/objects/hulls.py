"""Mesh pieces -> small convex hulls that MuJoCo/MJX can collide and ray-cast.

MuJoCo collides a mesh as its convex hull, so a concave piece (a cabinet shell, a U-shaped handle) must be split.
Each piece is first welded (OBJ files duplicate vertices per face for texture seams) and split into connected
components; then each component is classified:

- fewer than 4 distinct vertices, or all on one line: dropped, with a note;
- flat (thickness along its thinnest principal direction below `flat_tolerance` x its largest extent): extruded
  into a slab `max(slab_fraction x extent, min_thickness)` thick (units of the object), then classified again;
- small details (hull diagonal below `detail_size`, e.g. knobs and handle posts: often open tubes whose missing caps
  would read as concavity) and convex enough pieces (`concavity` <= `concavity_tolerance`): the convex hull passes;
- otherwise: CoACD, cached on disk by a content hash, since it takes seconds to minutes a mesh.

`concavity` (concavity.py) is how far the hull overfills the mesh; the default tolerance 0.04 keeps bevelled,
rounded or slightly dented pieces as one hull (error <= 4% of their size).

Every hull is capped at `max_hull_vertices` (64, MJX's comfortable size) and at 20 corners a planar facet
(hull_geometry.capped_hull); the converter also sets MuJoCo's `maxhullvert` as a second guard.
Connected components of one piece stay separate hulls (never merged, never decomposed as a whole) unless a piece
has more than `max_components` of them, in which case it is classified as one. CoACD's settings (`CoacdParams`), its
runs and their on-disk cache are in hull_cache.py.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np

from gamma_jax.objects.concavity import concavity
from gamma_jax.objects.hull_cache import CoacdParams, HullStats, coacd_decompose, default_cache_dir
from gamma_jax.objects.hull_geometry import (MAX_HULL_VERTICES, Hull, capped_hull, extrude, principal_frame,
                                             split_components, weld)


@dataclasses.dataclass(frozen=True)
class HullParams:
    """How pieces are classified and decomposed (lengths in the object's own units)."""

    concavity_tolerance: float = 0.04
    detail_size: float = 0.0
    flat_tolerance: float = 1e-3
    slab_fraction: float = 0.01
    min_thickness: float = 0.001
    max_hull_vertices: int = MAX_HULL_VERTICES
    max_components: int = 48
    coacd: CoacdParams = CoacdParams()


@dataclasses.dataclass(frozen=True)
class PieceHulls:
    """The hulls of one mesh piece, what happened to it, and the CoACD work it cost."""

    hulls: tuple[Hull, ...]
    notes: tuple[str, ...]
    stats: HullStats


def _component_hulls(vertices, faces, label, params, cache_dir, depth=0) -> PieceHulls:
    """Classify one connected component and turn it into hulls (see the module docstring)."""
    if len(vertices) < 4:
        return PieceHulls((), (f"{label}: dropped, only {len(vertices)} distinct vertices",), HullStats())
    extents, axes = principal_frame(vertices)
    largest = float(extents[0])
    if largest <= 0 or extents[1] <= params.flat_tolerance * largest:
        return PieceHulls((), (f"{label}: dropped, degenerate (all vertices on a line)",), HullStats())
    if extents[2] <= params.flat_tolerance * largest and depth == 0:
        thickness = max(params.slab_fraction * largest, params.min_thickness)
        slab_v, slab_f = extrude(vertices, faces, axes[2], thickness)
        inner = _component_hulls(slab_v, slab_f, label, params, cache_dir, depth=1)
        note = f"{label}: flat, thickened into a {thickness:.3g} slab"
        return PieceHulls(inner.hulls, (note, *inner.notes), inner.stats)
    small = float(np.linalg.norm(np.ptp(vertices, axis=0))) < params.detail_size
    depth_ratio = 0.0 if small else concavity(vertices, faces)
    if depth_ratio <= params.concavity_tolerance:
        hull = capped_hull(vertices, params.max_hull_vertices)
        if hull is None:
            return PieceHulls((), (f"{label}: dropped, convex hull failed",), HullStats())
        return PieceHulls((hull,), (), HullStats())
    try:
        parts, stats = coacd_decompose(vertices, faces, params.coacd, cache_dir)
    except (RuntimeError, ValueError) as error:
        hull = capped_hull(vertices, params.max_hull_vertices)
        return PieceHulls((hull,) if hull else (), (f"{label}: CoACD failed ({error}), kept the convex hull",),
                          HullStats())
    hulls = tuple(h for h in (capped_hull(v, params.max_hull_vertices) for v, _ in parts) if h is not None)
    if not hulls:
        hull = capped_hull(vertices, params.max_hull_vertices)
        return PieceHulls((hull,) if hull else (), (f"{label}: CoACD gave no hull, kept the convex hull",), stats)
    how = f"{stats.seconds:.1f} s" if stats.coacd_runs else "cached"
    note = f"{label}: concave (depth {depth_ratio:.2f}), CoACD -> {len(hulls)} hulls ({len(vertices)} vertices, {how})"
    return PieceHulls(hulls, (note,), stats)


def piece_hulls(vertices: np.ndarray, faces: np.ndarray, *, label: str = "piece",
                params: HullParams = HullParams(), cache_dir: str | os.PathLike | None = None) -> PieceHulls:
    """Convex hulls (<= `params.max_hull_vertices` vertices each) for one mesh piece, with notes and CoACD stats.

    `label` names the piece in notes. Raises ValueError for non-finite vertices or out-of-range face indices.
    """
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if not np.isfinite(vertices).all():
        raise ValueError(f"{label}: vertices contain NaN or inf")
    if len(faces) and (faces.min() < 0 or faces.max() >= len(vertices)):
        raise ValueError(f"{label}: face index out of range 0..{len(vertices) - 1}")
    cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    vertices, faces = weld(vertices, faces)
    if len(faces) == 0:
        return PieceHulls((), (f"{label}: dropped, no usable faces ({len(vertices)} vertices)",), HullStats())
    components = split_components(vertices, faces)
    if len(components) > params.max_components:
        components = [(vertices, faces)]
    hulls, notes, stats = [], [], HullStats()
    for i, (v, f) in enumerate(components):
        part_label = label if len(components) == 1 else f"{label}[{i}]"
        result = _component_hulls(v, f, part_label, params, cache_dir)
        hulls.extend(result.hulls)
        notes.extend(result.notes)
        stats = stats.plus(result.stats)
    return PieceHulls(tuple(hulls), tuple(notes), stats)
