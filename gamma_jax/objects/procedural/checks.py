"""Geometry checks for procedural objects: forward kinematics at rest-frame joints, oriented boxes, SAT overlap.

Used by the tests and for validating generated batches; plain numpy, no simulator.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from gamma_jax.objects.types import ArticulatedObject


def link_motions(obj: ArticulatedObject, values: dict[str, float]) -> dict[str, np.ndarray]:
    """World motion of every link for joint values {joint name: value} (others at 0)."""
    motions = {obj.root.name: np.eye(4)}
    pending = list(obj.links[1:])
    while pending:
        progressed = False
        for link in list(pending):
            joint = obj.joint_of(link.name)
            parent = obj.root.name if joint is None else joint.parent
            if parent in motions:
                own = np.eye(4) if joint is None else joint.motion(values.get(joint.name, 0.0))
                motions[link.name] = motions[parent] @ own
                pending.remove(link)
                progressed = True
        assert progressed, "kinematic loop"
    return motions


def subtree(obj: ArticulatedObject, link_name: str) -> set[str]:
    out = {link_name}
    grew = True
    while grew:
        grew = False
        for j in obj.joints:
            if j.parent in out and j.child not in out:
                out.add(j.child)
                grew = True
    return out


@dataclasses.dataclass(frozen=True)
class Convex:
    """A convex piece in the world: vertices, candidate separating face normals and edge directions."""

    vertices: np.ndarray
    normals: np.ndarray
    edges: np.ndarray


def _unique_directions(vectors: np.ndarray) -> np.ndarray:
    norms = np.linalg.norm(vectors, axis=1)
    vectors = vectors[norms > 1e-12] / norms[norms > 1e-12, None]
    flip = np.sign(vectors[np.arange(len(vectors)), np.argmax(np.abs(vectors), axis=1)])
    return np.unique(np.round(vectors * flip[:, None], 6), axis=0)


def piece_convex(piece, transform: np.ndarray) -> Convex:
    """The piece (box, or convex mesh) as a `Convex` under a 4x4 world transform."""
    rot = transform[:3, :3]
    verts = piece.local_vertices() @ rot.T + transform[:3, 3]
    if piece.kind != "mesh":
        return Convex(verts, rot.T.copy(), rot.T.copy())
    local = np.asarray(piece.vertices, np.float64)
    faces = np.asarray(piece.faces)
    a, b, c = (local[faces[:, k]] for k in range(3))
    normals = _unique_directions(np.cross(b - a, c - a)) @ rot.T
    edges = _unique_directions(np.concatenate([b - a, c - b, a - c])) @ rot.T
    return Convex(verts, normals, edges)


def convex_overlap(a: Convex, b: Convex) -> float:
    """Penetration depth of two convex pieces by the separating axis theorem (<= 0 when separated)."""
    crosses = np.cross(a.edges[:, None, :], b.edges[None, :, :]).reshape(-1, 3)
    axes = np.concatenate([a.normals, b.normals, crosses])
    norms = np.linalg.norm(axes, axis=1)
    axes = axes[norms > 1e-9] / norms[norms > 1e-9, None]
    pa, pb = axes @ a.vertices.T, axes @ b.vertices.T
    overlap = np.minimum(pa.max(axis=1), pb.max(axis=1)) - np.maximum(pa.min(axis=1), pb.min(axis=1))
    return float(overlap.min())


def piece_convexes(obj: ArticulatedObject, motions: dict[str, np.ndarray] | None = None):
    """[(link name, piece, Convex)] of every piece of the object, moved by per-link world motions."""
    out = []
    for link in obj.links:
        motion = np.eye(4) if motions is None else motions[link.name]
        for piece in link.pieces:
            out.append((link.name, piece, piece_convex(piece, motion @ link.pose @ piece.pose)))
    return out


def _sphere(convex: Convex):
    centre = (convex.vertices.min(axis=0) + convex.vertices.max(axis=0)) / 2
    return centre, float(np.linalg.norm(convex.vertices - centre, axis=1).max())


def worst_collision(obj: ArticulatedObject, joint, steps: int = 12):
    """Largest overlap (m) between the subtree moved by `joint` (over its range) and everything else at rest,
    with the names involved; checks rest and `steps` values up to the upper limit, spaced quadratically so the
    first degrees of a swing (where a door's back edge passes closest to its neighbours) are sampled densely."""
    moving = subtree(obj, joint.child)
    static = [(n, p, c, *_sphere(c)) for n, p, c in piece_convexes(obj) if n not in moving]
    worst = (0.0, None)
    upper = joint.upper if joint.upper is not None else 2 * np.pi
    for value in upper * np.linspace(0.0, 1.0, steps + 1) ** 2:
        motions = link_motions(obj, {joint.name: float(value)})
        for name, piece, convex in (o for o in piece_convexes(obj, motions) if o[0] in moving):
            centre, radius = _sphere(convex)
            for sname, spiece, sconvex, scentre, sradius in static:
                if np.linalg.norm(centre - scentre) > radius + sradius:
                    continue
                depth = convex_overlap(convex, sconvex)
                if depth > worst[0]:
                    worst = (depth, f"{name}/{piece.name} x {sname}/{spiece.name} at {value:.3f}")
    return worst
