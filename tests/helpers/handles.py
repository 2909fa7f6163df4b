"""A synthetic bar-handle scene in front of a panel (known geometry and normals, camera at the origin looking along
+z) and the small proposal config the grasp tests share."""

from __future__ import annotations

import numpy as np

from gamma_jax.grasp.proposals import ProposalConfig

# one small config for every test (each config is one compiled program)
CONFIG = ProposalConfig(num_grasps=96, grasp_candidates=2048, grasp_screened=256, screen_points=1024,
                        num_pushes=16, push_candidates=64, point_bucket=1024, chunk=64)
PANEL_Z = 0.6
HANDLES = ((-0.05, 1), (0.1, 2))  # (x centre, label) of two vertical bars, 2 cm across, 1.5 cm deep, 3.5 cm proud


def box_faces(lo, hi):
    """(centre, normal, (u axis, v axis), (u half, v half)) of the six faces of an axis-aligned box."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    faces = []
    for axis in range(3):
        u, v = [a for a in range(3) if a != axis]
        for sign in (-1.0, 1.0):
            normal = np.zeros(3)
            normal[axis] = sign
            faces.append((centre + half[axis] * normal, normal, (u, v), (half[u], half[v])))
    return faces


def sample_face(rng, face, spacing):
    centre, normal, (u, v), (hu, hv) = face
    count = max(4, int(4 * hu * hv / spacing ** 2))
    points = np.repeat(centre[None], count, 0)
    points[:, u] += rng.uniform(-hu, hu, count)
    points[:, v] += rng.uniform(-hv, hv, count)
    return points, np.repeat(normal[None], count, 0)


def hits_box(points, lo, hi):
    """Does the segment from the camera (origin) to each point pass through the box (slab test)?"""
    with np.errstate(divide="ignore", invalid="ignore"):
        t0, t1 = lo / points, hi / points
    near = np.nanmax(np.minimum(t0, t1), axis=1)
    far = np.nanmin(np.maximum(t0, t1), axis=1)
    return (near <= far) & (far > 0) & (near < 1 - 1e-6)


def handle_scene(complete: bool = False, seed: int = 0):
    """Points, true outward normals and labels (0 panel, 1 and 2 the handles) in the camera frame (camera at the
    origin looking along +z). `complete`: every face of the handles, else only what the camera sees."""
    rng = np.random.default_rng(seed)
    boxes = [(np.array([x - 0.01, -0.075, PANEL_Z - 0.05]), np.array([x + 0.01, 0.075, PANEL_Z - 0.035]), label)
             for x, label in HANDLES]
    points, normals, labels = [], [], []
    panel, panel_n = sample_face(rng, (np.array([0.0, 0, PANEL_Z]), np.array([0, 0, -1.0]), (0, 1), (0.2, 0.2)),
                                  0.005)
    shadow = np.zeros(len(panel), bool)
    for lo, hi, _ in boxes:
        shadow |= hits_box(panel, lo, hi)
    points.append(panel[~shadow]), normals.append(panel_n[~shadow]), labels.append(np.zeros((~shadow).sum(), int))
    for lo, hi, label in boxes:
        for face in box_faces(lo, hi):
            p, n = sample_face(rng, face, 0.0025)
            keep = np.ones(len(p), bool) if complete else np.sum(n * -p, axis=1) > 0
            points.append(p[keep]), normals.append(n[keep]), labels.append(np.full(keep.sum(), label))
    return np.concatenate(points), np.concatenate(normals), np.concatenate(labels)
