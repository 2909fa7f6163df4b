"""Mesh clean-up and convex hulls for the collision geometry: welding, connected components, principal frames,
slab extrusion of flat pieces, and hulls capped to what MJX handles comfortably.

`capped_hull` keeps at most `MAX_HULL_VERTICES` (64) vertices a hull (a farthest-point subset of a bigger hull's
vertices) and at most `MAX_FACE_VERTICES` (20) corners on any planar facet (MJX merges coplanar triangles into
polygons and warns above 20). Plain numpy/scipy (Qhull), no MuJoCo.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull as _QhullHull
from scipy.spatial import QhullError

MAX_HULL_VERTICES = 64
MAX_FACE_VERTICES = 20


@dataclasses.dataclass(frozen=True)
class Hull:
    """A convex polytope: `vertices` (V, 3) float64, outward-oriented triangle `faces` (F, 3) int64."""

    vertices: np.ndarray
    faces: np.ndarray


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


def hull_volume(hull: Hull) -> float:
    """Volume enclosed by a closed triangle mesh such as a Hull (divergence theorem over its faces)."""
    tri = hull.vertices[hull.faces]
    return float(abs(np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum()) / 6.0)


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

