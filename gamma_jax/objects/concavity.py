"""How far a mesh's convex hull overfills the mesh (`concavity`), and the exact point-triangle distance it uses.

`concavity` is the largest distance from the hull's surface to the mesh's surface over the hull's diagonal (0 for a
convex mesh; 0.2-0.3 for a hollow microwave shell or a window frame). A facet-depth measure (how deep mesh vertices
lie inside the hull) was tried first and rejected: thin-walled shells and frames score near 0 on it, since every
wall point is close to some hull facet.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from gamma_jax.objects.hull_geometry import convex_hull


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


