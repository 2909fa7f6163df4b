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

`concavity` is how far the hull overfills the mesh: the largest distance from the hull's surface to the mesh's
surface over the hull's diagonal (0 for a convex mesh; 0.2-0.3 for a hollow microwave shell or a window frame).
The default tolerance 0.04 keeps bevelled, rounded or slightly dented pieces as one hull (error <= 4% of their
size). A facet-depth measure (how deep mesh vertices lie inside the hull) was tried first and rejected: thin-walled
shells and frames score near 0 on it, since every wall point is close to some hull facet.

Every hull is capped at `max_hull_vertices` (64, MJX's comfortable size): a bigger hull is replaced by the hull of
a farthest-point subset of its vertices; likewise no planar facet keeps more than 20 corners (MJX merges coplanar
triangles into polygons and warns above 20). The converter also sets MuJoCo's `maxhullvert` as a second guard.
Connected components of one piece stay separate hulls (never merged, never decomposed as a whole) unless a piece
has more than `max_components` of them, in which case it is classified as one.

Cache: `<cache_dir>/<sha256>.npz` holding CoACD's raw output (`count`, `v0`, `f0`, ...), written atomically
(temporary file + `os.replace`) and read with `allow_pickle=False`. The hash covers the welded float64 vertices,
int64 faces, the CoACD parameters and `CACHE_VERSION`. Default directory: `$GAMMA_JAX_CACHE/coacd`, else
`~/.cache/gamma_jax/coacd`.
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
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull as _QhullHull
from scipy.spatial import QhullError, cKDTree

CACHE_VERSION = "gamma_jax-coacd-v1"
MAX_HULL_VERTICES = 64
MAX_FACE_VERTICES = 20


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
    coacd_threshold: float = 0.06
    coacd_max_hulls: int = 16
    coacd_preprocess: str = "auto"
    coacd_preprocess_resolution: int = 50
    coacd_resolution: int = 2000
    coacd_mcts_iterations: int = 100
    coacd_seed: int = 0

    def coacd_key(self) -> dict:
        """The parameters that change CoACD's output (and so the cache key)."""
        return {k: v for k, v in dataclasses.asdict(self).items() if k.startswith("coacd_")}


@dataclasses.dataclass(frozen=True)
class Hull:
    """A convex polytope: `vertices` (V, 3) float64, outward-oriented triangle `faces` (F, 3) int64."""

    vertices: np.ndarray
    faces: np.ndarray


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


@dataclasses.dataclass(frozen=True)
class PieceHulls:
    """The hulls of one mesh piece, what happened to it, and the CoACD work it cost."""

    hulls: tuple[Hull, ...]
    notes: tuple[str, ...]
    stats: HullStats


def default_cache_dir() -> Path:
    root = os.environ.get("GAMMA_JAX_CACHE")
    return Path(root) / "coacd" if root else Path.home() / ".cache" / "gamma_jax" / "coacd"


def weld(vertices: np.ndarray, faces: np.ndarray, rel_tol: float = 1e-7) -> tuple[np.ndarray, np.ndarray]:
    """Merge vertices closer than `rel_tol` x extent, drop unused vertices and degenerate faces."""
    vertices = np.asarray(vertices, dtype=np.float64).reshape(-1, 3)
    faces = np.asarray(faces, dtype=np.int64).reshape(-1, 3)
    if len(vertices) == 0:
        return vertices, faces
    extent = float(np.ptp(vertices, axis=0).max())
    quantum = max(extent * rel_tol, 1e-12)
    keys = np.round((vertices - vertices.min(axis=0)) / quantum).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    welded = vertices[first]
    faces = inverse.reshape(-1)[faces] if len(faces) else faces
    keep = (faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])
    return _compact(welded, faces[keep])


def _compact(vertices: np.ndarray, faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Only the vertices `faces` use, faces renumbered to match."""
    used = np.unique(faces)
    remap = np.full(len(vertices), -1, dtype=np.int64)
    remap[used] = np.arange(len(used))
    return vertices[used], remap[faces].astype(np.int64)


def split_components(vertices: np.ndarray, faces: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """Connected components of a welded mesh (by shared vertices), largest first."""
    n = len(vertices)
    if len(faces) == 0:
        return [(vertices, faces)]
    rows = np.concatenate([faces[:, 0], faces[:, 1]])
    cols = np.concatenate([faces[:, 1], faces[:, 2]])
    count, labels = connected_components(coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n)),
                                         directed=False)
    if count == 1:
        return [(vertices, faces)]
    face_labels = labels[faces[:, 0]]
    parts = [_compact(vertices, faces[face_labels == c]) for c in range(count)]
    return sorted(parts, key=lambda p: -len(p[0]))


def convex_hull(points: np.ndarray, min_relative_volume: float = 1e-7) -> Hull | None:
    """Convex hull with outward triangles, or None where the points span (next to) no volume: below
    `min_relative_volume` x the cube of the bounding-box diagonal (a sliver MuJoCo can't give inertia)."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 4:
        return None
    try:
        qh = _QhullHull(points)
    except (QhullError, ValueError):
        return None
    if qh.volume <= min_relative_volume * float(np.linalg.norm(np.ptp(points, axis=0))) ** 3:
        return None
    verts, faces = _compact(points, qh.simplices)
    tri = verts[faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normals, qh.equations[:, :3]) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return Hull(vertices=verts, faces=faces)


def farthest_points(points: np.ndarray, count: int) -> np.ndarray:
    """`count` points spread over `points` by greedy farthest-point sampling (deterministic)."""
    if len(points) <= count:
        return points
    centre = points.mean(axis=0)
    chosen = [int(np.argmax(np.linalg.norm(points - centre, axis=1)))]
    dist = np.linalg.norm(points - points[chosen[0]], axis=1)
    for _ in range(count - 1):
        nxt = int(np.argmax(dist))
        chosen.append(nxt)
        dist = np.minimum(dist, np.linalg.norm(points - points[nxt], axis=1))
    return points[np.asarray(chosen)]


def capped_hull(points: np.ndarray, max_vertices: int, max_face_vertices: int = MAX_FACE_VERTICES) -> Hull | None:
    """Convex hull with at most `max_vertices` vertices (hull of a farthest-point subset when bigger) and at most
    `max_face_vertices` on any planar facet (MJX merges coplanar triangles into polygons, warns above 20 corners
    and pads every face of a mesh to its largest polygon): a bigger facet keeps a farthest-point subset."""
    hull = convex_hull(points)
    if hull is not None and len(hull.vertices) > max_vertices:
        hull = convex_hull(farthest_points(hull.vertices, max_vertices))
    for _ in range(8):
        if hull is None:
            return None
        drop = _excess_facet_vertices(hull, max_face_vertices)
        if not drop.size:
            return hull
        keep = np.ones(len(hull.vertices), dtype=bool)
        keep[drop] = False
        hull = convex_hull(hull.vertices[keep])
    return hull


def _excess_facet_vertices(hull: Hull, max_face_vertices: int) -> np.ndarray:
    """Indices of vertices to drop so no planar facet of `hull` has more than `max_face_vertices` corners."""
    tri = hull.vertices[hull.faces]
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    scale = float(np.linalg.norm(np.ptp(hull.vertices, axis=0)))
    offsets = np.einsum("ij,ij->i", normals, tri[:, 0]) / scale
    keys = np.round(np.c_[normals, offsets] * 1e4).astype(np.int64)
    _, group = np.unique(keys, axis=0, return_inverse=True)
    drop = []
    for g in np.unique(group):
        corners = np.unique(hull.faces[group.reshape(-1) == g])
        if len(corners) > max_face_vertices:
            kept = farthest_points(hull.vertices[corners], max_face_vertices)
            kept_set = {tuple(p) for p in kept}
            drop += [c for c in corners if tuple(hull.vertices[c]) not in kept_set]
    return np.asarray(sorted(set(drop)), dtype=np.int64)


def surface_samples(vertices: np.ndarray, faces: np.ndarray, count: int,
                    seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Points on a triangle mesh's surface (face centroids, then `count` area-weighted random points) and the
    face each lies on."""
    tri = vertices[faces]
    area = np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1)
    centroids, own = tri.mean(axis=1), np.arange(len(faces))
    if area.sum() <= 0:
        return centroids, own
    rng = np.random.default_rng(seed)
    which = rng.choice(len(faces), size=count, p=area / area.sum())
    u, v = rng.random((2, count))
    flip = u + v > 1
    u, v = np.where(flip, 1 - u, u), np.where(flip, 1 - v, v)
    t = tri[which]
    points = t[:, 0] + u[:, None] * (t[:, 1] - t[:, 0]) + v[:, None] * (t[:, 2] - t[:, 0])
    return np.concatenate([centroids, points]), np.concatenate([own, which])


def point_triangle_distance(points: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Exact distance from each point (N, 3) to its triangle (N, 3, 3) (Ericson, Real-Time Collision Detection)."""
    a, b, c = triangles[:, 0], triangles[:, 1], triangles[:, 2]
    ab, ac, ap = b - a, c - a, points - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp, cp = points - b, points - c
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in, w_in = vb / denom, vc / denom
        closest = a + ab * v_in[:, None] + ac * w_in[:, None]
        cases = [
            ((d1 <= 0) & (d2 <= 0), a),
            ((d3 >= 0) & (d4 <= d3), b),
            ((d6 >= 0) & (d5 <= d6), c),
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * (d1 / (d1 - d3))[:, None]),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * (d2 / (d2 - d6))[:, None]),
            ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
             b + (c - b) * ((d4 - d3) / ((d4 - d3) + (d5 - d6)))[:, None]),
        ]
    for mask, target in reversed(cases):  # the first matching case wins
        closest = np.where(mask[:, None], target, closest)
    closest = np.where(np.isfinite(closest), closest, a)
    return np.linalg.norm(points - closest, axis=1)


def concavity(vertices: np.ndarray, faces: np.ndarray, samples: int = 2000, candidates: int = 16,
              brute_force_pairs: int = 2_000_000) -> float:
    """How far the convex hull overfills the mesh: the largest distance from a point of the hull's surface to the
    mesh's surface, over the hull's diagonal (0 = convex; a hollow box's opening, a frame's window, a U-handle's
    gap or an open tube's missing cap score high).

    Hull points: its vertices and `samples // 2` area-weighted samples. Their distance to the mesh is exact (to
    every face while points x faces <= `brute_force_pairs`, else to the faces of the `candidates` nearest of
    `samples` mesh samples: an upper bound, tight except next to faces much narrower than the sample spacing).
    """
    hull = convex_hull(vertices)
    if hull is None or len(faces) == 0:
        return 0.0
    hull_points = np.concatenate([hull.vertices, surface_samples(hull.vertices, hull.faces, samples // 2, 1)[0]])
    if len(hull_points) * len(faces) <= brute_force_pairs:
        candidate_faces = np.broadcast_to(np.arange(len(faces)), (len(hull_points), len(faces)))
    else:
        mesh_points, mesh_faces = surface_samples(vertices, faces, samples, seed=0)
        k = min(candidates, len(mesh_points))
        _, nearest = cKDTree(mesh_points).query(hull_points, k=k)
        candidate_faces = mesh_faces[nearest.reshape(len(hull_points), k)]
    k = candidate_faces.shape[1]
    distance = np.empty(len(hull_points))
    chunk = max(1, 200_000 // k)
    for start in range(0, len(hull_points), chunk):
        stop = min(start + chunk, len(hull_points))
        tri = vertices[faces[candidate_faces[start:stop]]].reshape(-1, 3, 3)
        repeated = np.repeat(hull_points[start:stop], k, axis=0)
        distance[start:stop] = point_triangle_distance(repeated, tri).reshape(-1, k).min(axis=1)
    diagonal = float(np.linalg.norm(np.ptp(vertices, axis=0)))
    return float(distance.max() / max(diagonal, 1e-12))


def principal_frame(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(extents along the principal directions, largest first; the directions as rows)."""
    centred = vertices - vertices.mean(axis=0)
    _, _, axes = np.linalg.svd(centred, full_matrices=False)
    extents = np.ptp(centred @ axes.T, axis=0)
    return extents, axes


def extrude(vertices: np.ndarray, faces: np.ndarray, normal: np.ndarray, thickness: float):
    """A flat mesh grown into a closed slab `thickness` thick along `normal` (top, bottom and boundary walls)."""
    n = len(vertices)
    offset = normal * (thickness / 2.0)
    slab_vertices = np.concatenate([vertices + offset, vertices - offset])
    edges = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    keys = np.sort(edges, axis=1)
    _, inverse, counts = np.unique(keys, axis=0, return_inverse=True, return_counts=True)
    boundary = edges[counts[inverse.reshape(-1)] == 1]
    walls = [np.stack([boundary[:, 0], boundary[:, 1], boundary[:, 1] + n], axis=1),
             np.stack([boundary[:, 0], boundary[:, 1] + n, boundary[:, 0] + n], axis=1)]
    slab_faces = np.concatenate([faces, faces[:, ::-1] + n, *walls]).astype(np.int64)
    return slab_vertices, slab_faces


def mesh_hash(vertices: np.ndarray, faces: np.ndarray, params: HullParams) -> str:
    digest = hashlib.sha256()
    digest.update(CACHE_VERSION.encode())
    digest.update(json.dumps(params.coacd_key(), sort_keys=True).encode())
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


def coacd_decompose(vertices: np.ndarray, faces: np.ndarray, params: HullParams,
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
    result = coacd.run_coacd(mesh, threshold=params.coacd_threshold, max_convex_hull=params.coacd_max_hulls,
                             preprocess_mode=params.coacd_preprocess,
                             preprocess_resolution=params.coacd_preprocess_resolution,
                             resolution=params.coacd_resolution, mcts_iterations=params.coacd_mcts_iterations,
                             seed=params.coacd_seed)
    parts = [(np.asarray(v, np.float64), np.asarray(f, np.int64)) for v, f in result]
    _write_cache(path, parts)
    return parts, HullStats(coacd_runs=1, seconds=time.perf_counter() - start)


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
        parts, stats = coacd_decompose(vertices, faces, params, cache_dir)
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
