"""Procedural generator: every category builds, deterministically, within its size ranges, standing on the floor
facing -X, with correctly oriented joints, parts that swing/slide without hitting anything, gripper-sized handles,
closed convex meshes, and a lossless PartNet-Mobility folder round trip."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import trimesh

from gamma_jax.objects.procedural import CATEGORIES, folder_seeds, generate, generate_folders
from gamma_jax.objects.procedural.builder import box_piece, hull_piece
from gamma_jax.objects.procedural.checks import convex_overlap, piece_convex, subtree, worst_collision
from gamma_jax.objects.types import ALL_CATEGORIES, ArticulatedObject
from gamma_jax.types import JointType

SEEDS = range(6)
# (width y, height z, depth x) ranges of the whole object at rest, metres: the brief's ranges plus what sticks out
# (worktop overhang, fronts and handles in front of the body).
SIZE = {
    "cabinet": ((0.4, 1.85), (0.4, 2.0), (0.3, 0.8)),
    "microwave": ((0.42, 0.6), (0.25, 0.4), (0.3, 0.57)),
    "refrigerator": ((0.55, 0.9), (1.4, 1.9), (0.6, 0.9)),
    "safe": ((0.3, 0.6), (0.3, 0.8), (0.3, 0.67)),
    "washing_machine": ((0.55, 0.65), (0.8, 0.9), (0.5, 0.8)),
    "table": ((0.8, 1.8), (0.7, 0.78), (0.5, 0.97)),
}
DOOR_DEG = {"cabinet": (90, 135), "refrigerator": (90, 135), "microwave": (90, 120), "door": (90, 110),
            "safe": (90, 135), "washing_machine": (90, 140), "table": (90, 135)}
LID_DEG = (70, 100)
GRIP_BARS = ("grip_bar", "grip_lever", "grip_t")


def _rodrigues(axis, angle: float) -> np.ndarray:
    a = np.asarray(axis, np.float64) / np.linalg.norm(axis)
    k = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _points(obj: ArticulatedObject, links) -> np.ndarray:
    return np.concatenate([p.world_vertices(obj.link(n).pose) for n in links for p in obj.link(n).pieces])


def _span(obj: ArticulatedObject, link_name: str, prefix: str) -> np.ndarray:
    link = obj.link(link_name)
    pts = np.concatenate([p.world_vertices(link.pose) for p in link.pieces if p.name.startswith(prefix)])
    return pts.max(axis=0) - pts.min(axis=0)


def _signature(obj: ArticulatedObject):
    pieces = [(l.name, l.label, p.name, p.kind, np.round(l.pose @ p.pose, 12).tobytes(), np.round(p.size, 12).tobytes(),
               None if p.vertices is None else np.round(p.vertices, 12).tobytes()) for l in obj.links for p in l.pieces]
    joints = [(j.name, j.type, j.parent, j.child, np.round(j.axis, 12).tobytes(), np.round(j.origin, 12).tobytes(),
               j.lower, j.upper, j.damping, j.friction) for j in obj.joints]
    return obj.name, pieces, joints


@pytest.fixture(scope="module")
def objects() -> dict[tuple[str, int], ArticulatedObject]:
    return {(c, s): generate(c, s) for c in CATEGORIES for s in SEEDS}


def test_categories_are_the_seven_of_the_paper():
    assert set(CATEGORIES) == set(ALL_CATEGORIES)


@pytest.mark.parametrize("category", CATEGORIES)
def test_generates_boxes_and_prisms_with_labelled_links(objects, category):
    for seed in SEEDS:
        obj = objects[category, seed]
        assert obj.category == category and obj.root.label == "body"
        assert obj.movable_parts(), f"{obj.name}: no door, drawer or lid"
        assert len(obj.links) <= 10
        assert sum(len(l.pieces) for l in obj.links) <= (90 if category == "cabinet" else 70)
        for link in obj.links:
            assert link.label in ("body", "door", "drawer", "lid", "knob"), link.label
            assert link.pieces and all(p.kind in ("box", "mesh") for p in link.pieces)
        for joint in obj.joints:
            label = obj.link(joint.child).label
            assert (label == "knob") == (joint.lower is None and joint.upper is None), (obj.name, joint.name)


@pytest.mark.parametrize("category", CATEGORIES)
def test_same_seed_same_object_other_seed_other_object(objects, category):
    again = generate(category, 3)
    assert _signature(again) == _signature(objects[category, 3])
    others = {_signature(objects[category, s])[1].__repr__() for s in SEEDS}
    assert len(others) == len(SEEDS)
    assert not np.allclose(objects[category, 0].bounds(), objects[category, 1].bounds())


@pytest.mark.parametrize("category", [c for c in CATEGORIES if c != "door"])
def test_object_sizes_within_category_ranges(objects, category):
    (w_lo, w_hi), (h_lo, h_hi), (d_lo, d_hi) = SIZE[category]
    for seed in SEEDS:
        depth, width, height = np.ptp(objects[category, seed].bounds(), axis=0)
        assert w_lo <= width <= w_hi and h_lo <= height <= h_hi and d_lo <= depth <= d_hi, (seed, width, height, depth)


def test_part_dimensions_of_doors_safes_and_tables(objects):
    for seed in SEEDS:
        depth, width, height = _span(objects["door", seed], "door_0", "panel")
        assert 0.7 <= width <= 1.0 and 1.9 <= height <= 2.2 and 0.035 <= depth <= 0.05
        safe = objects["safe", seed]
        assert 0.03 <= _span(safe, "body", "side_a")[1] <= 0.08
        assert 0.04 <= _span(safe, "door_0", "panel")[0] <= 0.08 + 1e-9
        assert 0.018 <= _span(objects["table", seed], "body", "top")[2] <= 0.04


@pytest.mark.parametrize("category", CATEGORIES)
def test_joints_open_outward_within_their_ranges(objects, category):
    for seed in SEEDS:
        obj = objects[category, seed]
        for joint in obj.movable_parts():
            label = obj.link(joint.child).label
            assert joint.lower == 0.0 and joint.upper > 0
            assert abs(np.linalg.norm(joint.axis) - 1) < 1e-9
            pts = _points(obj, subtree(obj, joint.child))
            centre = pts.mean(axis=0)
            if joint.type == JointType.PRISMATIC:
                assert np.allclose(joint.axis, [-1, 0, 0]), (obj.name, joint.axis)
                tray = _span(obj, joint.child, "tray_side_a")[0]
                assert 0.6 - 1e-9 <= joint.upper / tray <= 0.9 + 1e-9
                continue
            moved = (centre - joint.origin) @ _rodrigues(joint.axis, 0.05).T + joint.origin
            if label == "lid":
                assert moved[2] - centre[2] > 1e-3, (obj.name, joint.name)
                assert LID_DEG[0] <= math.degrees(joint.upper) <= LID_DEG[1]
            else:
                assert moved[0] - centre[0] < -1e-3, (obj.name, joint.name)
                lo, hi = DOOR_DEG[category]
                assert lo - 1e-6 <= math.degrees(joint.upper) <= hi + 1e-6, (obj.name, math.degrees(joint.upper))


def test_collision_check_finds_a_door_swinging_into_the_body(objects):
    obj = objects["cabinet", 0]
    joint = next(j for j in obj.joints if j.type == JointType.REVOLUTE)
    flipped = dataclasses.replace(joint, axis=-joint.axis)
    broken = dataclasses.replace(obj, joints=tuple(flipped if j is joint else j for j in obj.joints))
    assert worst_collision(broken, flipped)[0] > 0.005
    a, b, c = (piece_convex(p, p.pose) for p in (
        box_piece((0, 0, 0), (1, 1, 1), "a"),
        hull_piece([(0.9, 0.9, 0.9), (2, 1, 1), (1, 2, 1), (1, 1, 2)], "b"),  # corner 0.1 deep into the box
        hull_piece([(1.2, 0.9, 0.9), (2, 1, 1), (1.6, 2, 1), (1.6, 1, 2)], "c")))  # beside it
    assert convex_overlap(a, b) == pytest.approx(0.1, abs=1e-6) and convex_overlap(a, c) < 0


@pytest.mark.parametrize("category", CATEGORIES)
def test_parts_move_through_their_range_without_hitting_anything(objects, category):
    for seed in SEEDS[:3]:
        obj = objects[category, seed]
        for joint in obj.joints:
            if joint.upper is not None:
                depth, where = worst_collision(obj, joint)
                assert depth <= 1e-3, f"{obj.name}: {where} overlaps by {depth * 1000:.1f} mm"


def _clearance(link, grip) -> float:
    """Smallest gap along X between a grip and the link's other pieces (not posts/stems) behind or in front of it."""
    lo, hi = (f(grip.world_vertices(link.pose), axis=0) for f in (np.min, np.max))
    gaps = []
    for other in link.pieces:
        if other.name.startswith(("grip", "post", "knob_stem")):
            continue
        olo, ohi = (f(other.world_vertices(link.pose), axis=0) for f in (np.min, np.max))
        if min(hi[1], ohi[1]) - max(lo[1], olo[1]) < 1e-3 or min(hi[2], ohi[2]) - max(lo[2], olo[2]) < 1e-3:
            continue
        if olo[0] >= hi[0] - 1e-4:
            gaps.append(olo[0] - hi[0])
        elif ohi[0] <= lo[0] + 1e-4:
            gaps.append(lo[0] - ohi[0])
    return min(gaps)


@pytest.mark.parametrize("category", CATEGORIES)
def test_handles_fit_a_parallel_gripper(objects, category):
    for seed in SEEDS:
        obj = objects[category, seed]
        for joint in obj.movable_parts():
            link = obj.link(joint.child)
            names = [p.name for p in link.pieces]
            assert any(n in GRIP_BARS or n in ("grip_knob", "pull_lip") for n in names), (obj.name, link.name)
            normal = 2 if link.label == "lid" else 0
            for piece in link.pieces:
                extent = np.ptp(piece.world_vertices(link.pose), axis=0)
                if piece.name in GRIP_BARS:
                    assert 0.01 <= sorted(extent)[0] and sorted(extent)[1] <= 0.035, (obj.name, piece.name, extent)
                    assert 0.025 <= _clearance(link, piece) <= 0.045, (obj.name, piece.name)
                elif piece.name == "grip_knob":
                    assert 0.025 <= extent[1] <= 0.04 and 0.025 <= extent[2] <= 0.04
                    assert _clearance(link, piece) >= 0.015
                elif piece.name == "pull_lip":
                    assert 0.01 <= extent[normal] <= 0.035, (obj.name, extent)
                elif piece.name.startswith("pocket_wall"):
                    assert 0.025 <= extent[normal] <= 0.045, (obj.name, extent)


@pytest.mark.parametrize("category", CATEGORIES)
def test_mesh_pieces_are_closed_convex_and_outward(objects, category):
    for seed in SEEDS[:3]:
        for link in objects[category, seed].links:
            for piece in link.pieces:
                if piece.kind != "mesh":
                    continue
                mesh = trimesh.Trimesh(piece.vertices, piece.faces, process=False)
                assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_convex, piece.name
                assert mesh.volume > 0, piece.name


@pytest.mark.parametrize("category", CATEGORIES)
def test_stands_on_the_floor_with_its_front_at_minus_x(objects, category):
    for seed in SEEDS:
        obj = objects[category, seed]
        lo, hi = obj.bounds()
        assert abs(lo[2]) < 1e-9 and abs(lo[0] + hi[0]) < 1e-9 and abs(lo[1] + hi[1]) < 1e-9
        body = _points(obj, [obj.root.name])
        body_front = body[:, 0].min()
        for joint in obj.movable_parts():
            link = obj.link(joint.child)
            pts = np.concatenate([p.world_vertices(link.pose) for p in link.pieces
                                  if not p.name.startswith(("grip", "post", "knob", "backplate", "hub"))])
            if link.label == "lid":
                assert pts[:, 2].min() > 0.7 * hi[2]
                continue
            front = pts[:, 0].min()  # the part's front face: within 12 cm of the body's front, in its front half
            assert front - body_front < 0.12 and front < body[:, 0].mean(), (obj.name, link.name)


def test_washing_machines_have_round_doors_or_lids(objects):
    kinds = set()
    for seed in range(12):
        obj = objects.get(("washing_machine", seed)) or generate("washing_machine", seed)
        labels = {l.label for l in obj.links}
        kinds.add("lid" if "lid" in labels else "door")
        if "door" in labels:
            ring = next(p for p in obj.link("door_0").pieces if p.name == "door_ring")
            yz = ring.vertices[:, 1:] - ring.vertices[:, 1:].mean(axis=0)
            sides = len(np.unique(np.round(np.arctan2(yz[:, 1], yz[:, 0]), 6)))
            assert 16 <= sides <= 32 and np.ptp(ring.vertices[:, 0]) > 0.02
    assert kinds == {"lid", "door"}


def test_bad_input_names_the_problem():
    with pytest.raises(ValueError, match="sofa"):
        generate("sofa", 0)
    with pytest.raises(ValueError, match="seed"):
        generate("cabinet", -1)
    with pytest.raises(ValueError, match="count"):
        generate_folders("cabinet", -1, 0, "/nonexistent")


def test_folder_round_trip_preserves_joints_and_labels(tmp_path):
    partnet = pytest.importorskip("gamma_jax.objects.partnet")
    assert folder_seeds(7, 2) == folder_seeds(7, 3)[:2]
    for category in CATEGORIES:
        folders = generate_folders(category, 2, 7, tmp_path)
        assert [f.name for f in folders] == [f"{category}_0000", f"{category}_0001"]
        for folder, seed in zip(folders, folder_seeds(7, 2)):
            made, read = generate(category, seed), partnet.load_partnet(folder)
            assert read.category == category
            assert {l.name: l.label for l in read.links} == {l.name: l.label for l in made.links}
            assert np.allclose(read.bounds(), made.bounds(), atol=1e-6)
            mine = {j.child: j for j in made.joints}
            assert {j.child for j in read.joints} == set(mine)
            for joint in read.joints:
                ref = mine[joint.child]
                assert (joint.type, joint.parent, joint.lower is None, joint.upper is None) == \
                    (ref.type, ref.parent, ref.lower is None, ref.upper is None)
                assert np.allclose(joint.axis / np.linalg.norm(joint.axis), ref.axis, atol=1e-9)
                assert np.linalg.norm(np.cross(ref.axis, joint.origin - ref.origin)) < 1e-6
                if ref.upper is not None:
                    assert joint.upper == pytest.approx(ref.upper) and joint.lower == pytest.approx(ref.lower)
