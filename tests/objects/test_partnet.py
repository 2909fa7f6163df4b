"""PartNet-Mobility reader and writer: the two real samples, a write -> read round trip, hand-written URDF quirks,
the liberal OBJ parser and the writer's all-or-nothing folder creation."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest

from gamma_jax.objects import obj_io, partnet_writer
from gamma_jax.objects.obj_io import MeshFormatError, parse_obj
from gamma_jax.objects.partnet import load_partnet, load_partnet_with_notes
from gamma_jax.objects.partnet_writer import model_cat_for, write_partnet
from gamma_jax.objects.types import (
    PARTNET_ROOT_RPY,
    ArticulatedObject,
    Joint,
    Link,
    Piece,
    canonical_category,
    pose_from,
    rpy_matrix,
)
from gamma_jax.types import JointType

ROOT_ROTATION = rpy_matrix(*PARTNET_ROOT_RPY)


def _rodrigues(axis: np.ndarray, angle: float) -> np.ndarray:
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k


def _link_points(obj: ArticulatedObject, name: str) -> np.ndarray:
    link = obj.link(name)
    return np.concatenate([p.world_vertices(link.pose) for p in link.pieces])


def _opened_points(obj: ArticulatedObject, joint: Joint) -> np.ndarray:
    points = _link_points(obj, joint.child)
    if joint.type == JointType.PRISMATIC:
        return points + joint.upper * joint.axis
    return (points - joint.origin) @ _rodrigues(joint.axis, joint.upper).T + joint.origin


# --- real samples -------------------------------------------------------------------------------------------------


def test_cabinet_46236_has_a_vertical_door_and_a_drawer_along_minus_x(shared_samples):
    obj, notes = load_partnet_with_notes(shared_samples / "46236")
    assert (obj.name, obj.category) == ("46236", "cabinet")
    assert notes == ()
    assert [link.name for link in obj.links] == ["link_2", "link_0", "link_1"]
    assert {l.name: (l.label, len(l.pieces)) for l in obj.links} == {
        "link_2": ("furniture_body", 10), "link_0": ("rotation_door", 6), "link_1": ("drawer", 10)}
    movable = {j.child: j for j in obj.movable_parts()}
    assert len(movable) == 2
    door, drawer = movable["link_0"], movable["link_1"]
    assert door.type == JointType.REVOLUTE and door.parent == "link_2"
    assert abs(door.axis[2]) > 0.999 and np.isclose(np.linalg.norm(door.axis), 1.0)
    assert (door.lower, door.upper) == (0.0, pytest.approx(math.pi / 2))
    assert drawer.type == JointType.PRISMATIC
    assert drawer.axis @ np.array([-1.0, 0.0, 0.0]) > 0.999
    assert (drawer.lower, drawer.upper) == (0.0, pytest.approx(0.48))


def test_microwave_7236_has_one_vertical_door(shared_samples):
    obj = load_partnet(shared_samples / "7236")
    assert (obj.name, obj.category) == ("7236", "microwave")
    assert {l.name: (l.label, len(l.pieces)) for l in obj.links} == {
        "link_1": ("microwave_body", 36), "link_0": ("door", 4)}
    (door,) = obj.movable_parts()
    assert door.type == JointType.REVOLUTE and abs(door.axis[2]) > 0.999
    assert (door.lower, door.upper) == (0.0, pytest.approx(math.pi / 2))
    lo, hi = obj.bounds()
    assert hi[1] - lo[1] == pytest.approx(1.59, abs=0.02)  # "a microwave is 1.6 units wide"


@pytest.mark.parametrize("sample", ["46236", "7236"])
def test_real_samples_stand_on_the_floor_at_native_scale_and_open_toward_minus_x(shared_samples, sample):
    obj = load_partnet(shared_samples / sample)
    lo, hi = obj.bounds()
    assert lo[2] == pytest.approx(0.0, abs=1e-12)
    assert lo[:2] + hi[:2] == pytest.approx([0.0, 0.0], abs=1e-12)
    assert 1.9 < obj.diagonal() < 2.1
    assert obj.scale == 1.0
    for joint in obj.movable_parts():
        closed, opened = _link_points(obj, joint.child), _opened_points(obj, joint)
        assert opened[:, 0].mean() < closed[:, 0].mean() - 0.2, joint.name  # opening swings/slides to the front


def test_rescaling_options(shared_samples):
    native = load_partnet(shared_samples / "46236")
    small = load_partnet(shared_samples / "46236", target_diagonal=1.0)
    double = load_partnet(shared_samples / "46236", scale=2.0)
    assert small.diagonal() == pytest.approx(1.0, rel=1e-9)
    assert double.diagonal() == pytest.approx(2 * native.diagonal(), rel=1e-9)
    assert small.bounds()[0, 2] == pytest.approx(0.0, abs=1e-12)
    factor = 1.0 / native.diagonal()
    assert small.joint_of("link_1").upper == pytest.approx(0.48 * factor)
    assert small.joint_of("link_0").upper == pytest.approx(math.pi / 2)
    assert double.scale == pytest.approx(2.0)
    with pytest.raises(ValueError, match="either"):
        load_partnet(shared_samples / "46236", scale=2.0, target_diagonal=1.0)
    with pytest.raises(ValueError, match="target_diagonal"):
        load_partnet(shared_samples / "46236", target_diagonal=-1.0)


# --- write -> read round trip ---------------------------------------------------------------------------------------


def _box_mesh(half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * half
    quads = [(0, 1, 3, 2), (4, 6, 7, 5), (0, 4, 5, 1), (2, 3, 7, 6), (0, 2, 6, 4), (1, 5, 7, 3)]
    faces = np.array([t for a, b, c, d in quads for t in ((a, b, c), (a, c, d))], dtype=np.int64)
    return corners, faces


def make_test_cabinet() -> ArticulatedObject:
    """A small metric cabinet: box body, door (box + mesh handle, tilted pieces), drawer, continuous knob."""
    body = Link("body", np.eye(4), (
        Piece("box", pose_from(None, (0, 0, 0.01)), size=(0.4, 0.5, 0.02), name="bottom"),
        Piece("box", pose_from(None, (0.19, 0, 0.3)), size=(0.02, 0.5, 0.6), name="back"),
        Piece("box", pose_from(rpy_matrix(0.3, math.pi / 2, -0.2), (0, -0.24, 0.3)), size=(0.6, 0.4, 0.02),
              name="side_at_gimbal_lock"),
        Piece("cylinder", pose_from(None, (0, 0.24, 0.3)), size=(0.01, 0.6), name="post")), label="cabinet_body")
    vertices, faces = _box_mesh(np.array([0.01, 0.08, 0.01]))
    door_pose = pose_from(rpy_matrix(0.0, 0.0, 0.4), (-0.21, 0.0, 0.45))
    door = Link("door", door_pose, (
        Piece("box", pose_from(None, (0.0, 0.1, 0.0)), size=(0.02, 0.24, 0.28), name="panel"),
        Piece("mesh", pose_from(rpy_matrix(0.1, 0.2, 0.3), (-0.03, 0.18, 0.0)), vertices=vertices, faces=faces,
              name="handle", rgba=(0.2, 0.3, 0.4, 1.0))), label="door")
    drawer = Link("drawer", pose_from(None, (-0.1, 0.0, 0.15)), (
        Piece("box", pose_from(None, (0.0, 0.0, 0.0)), size=(0.3, 0.46, 0.2), name="tray"),), label="drawer")
    knob = Link("knob", pose_from(None, (-0.27, 0.2, 0.15)), (
        Piece("sphere", np.eye(4), size=(0.015,), name="knob"),), label="knob")
    joints = (
        Joint("door_hinge", "revolute", "body", "door", np.array([0.0, 0.0, 2.0]), np.array([-0.21, -0.02, 0.3]),
              0.0, 1.9, damping=0.3, friction=0.02),
        Joint("drawer_slide", "prismatic", "body", "drawer", np.array([-1.0, 0.0, 0.0]),
              np.array([-0.2, 0.0, 0.15]), 0.0, 0.3),
        Joint("knob_turn", "revolute", "drawer", "knob", np.array([-1.0, 0.0, 0.0]), np.array([-0.27, 0.2, 0.15]),
              None, None),
    )
    # Link order: not breadth-first (the knob precedes the door), which the reader keeps.
    obj = ArticulatedObject("test_cabinet_7", "cabinet", (body, drawer, knob, door), joints)
    return obj.on_floor()


def test_write_then_read_preserves_joints_labels_and_geometry(tmp_path):
    original = make_test_cabinet()
    folder = write_partnet(original, tmp_path / "obj")
    assert sorted(p.name for p in folder.iterdir()) == [
        "meta.json", "mobility.urdf", "mobility_v2.json", "semantics.txt", "textured_objs"]
    assert [p.name for p in (folder / "textured_objs").iterdir()] == ["original-0.obj"]  # primitives stay in URDF
    loaded, notes = load_partnet_with_notes(folder)
    assert notes == ()
    assert (loaded.name, loaded.category) == ("test_cabinet_7", "cabinet")
    assert [l.name for l in loaded.links] == [l.name for l in original.links]
    for before in original.links:
        after = loaded.link(before.name)
        assert after.label == before.label
        assert [(p.kind, p.name) for p in after.pieces] == [(p.kind, p.name) for p in before.pieces]
        np.testing.assert_allclose(_link_points(loaded, before.name), _link_points(original, before.name), atol=1e-6)
    assert loaded.link("door").pieces[1].rgba == pytest.approx((0.2, 0.3, 0.4, 1.0))
    np.testing.assert_allclose(loaded.bounds(), original.bounds(), atol=1e-6)
    assert len(loaded.joints) == 3
    for before in original.joints:
        after = loaded.joint_of(before.child)
        assert (after.name, after.type, after.parent) == (before.name, before.type, before.parent)
        np.testing.assert_allclose(after.axis, before.axis / np.linalg.norm(before.axis), atol=1e-9)
        np.testing.assert_allclose(after.origin, before.origin, atol=1e-6)
        assert (after.lower, after.upper) == (before.lower, before.upper)
        assert (after.damping, after.friction) == (before.damping, before.friction)
    assert {j.child for j in loaded.movable_parts()} == {"door", "drawer"}


def test_written_files_follow_the_partnet_layout(tmp_path):
    folder = write_partnet(make_test_cabinet(), tmp_path / "obj", model_id="9001")
    urdf = (folder / "mobility.urdf").read_text()
    assert 'type="continuous"' in urdf and "<box " in urdf and "<sphere " in urdf and "<cylinder " in urdf
    assert 'rpy="1.5707963267948966 0 -1.5707963267948966"' in urdf
    assert (folder / "semantics.txt").read_text().splitlines() == [
        "body heavy cabinet_body", "drawer slider drawer", "knob hinge knob", "door hinge door"]
    meta = json.loads((folder / "meta.json").read_text())
    assert (meta["model_cat"], meta["anno_id"]) == ("StorageFurniture", "9001")
    entries = {e["link_name"]: e for e in json.loads((folder / "mobility_v2.json").read_text())}
    hinge = entries["door"]["jointData"]
    assert hinge["limit"] == {"a": 0.0, "b": pytest.approx(math.degrees(1.9)), "noLimit": False}
    assert hinge["axis"]["direction"] == pytest.approx([0.0, 1.0, 0.0])  # Y-up object frame
    assert entries["knob"]["jointData"]["limit"]["noLimit"] is True
    assert entries["body"]["parent"] == -1 and entries["body"]["jointData"] == {}
    assert load_partnet(folder).name == "9001"


def test_mobility_v2_disagreement_becomes_a_note(tmp_path):
    folder = write_partnet(make_test_cabinet(), tmp_path / "obj")
    entries = json.loads((folder / "mobility_v2.json").read_text())
    for entry in entries:
        if entry["link_name"] == "door":
            entry["jointData"]["axis"]["direction"] = [1.0, 0.0, 0.0]
    (folder / "mobility_v2.json").write_text(json.dumps(entries))
    _, notes = load_partnet_with_notes(folder)
    assert len(notes) == 1 and "mobility_v2.json" in notes[0] and "'door'" in notes[0]


@pytest.mark.parametrize("category,model_cat", [("cabinet", "StorageFurniture"), ("washing_machine", "WashingMachine"),
                                                ("microwave", "Microwave"), ("refrigerator", "Refrigerator"),
                                                ("safe", "Safe"), ("table", "Table"), ("door", "Door")])
def test_model_cat_round_trips_through_canonical_category(category, model_cat):
    assert model_cat_for(category) == model_cat
    assert canonical_category(model_cat) == category


# --- hand-written URDF: fixed handle, negative range, non-unit axis, continuous, missing limit --------------------

HAND_WRITTEN_URDF = """<?xml version="1.0" ?>
<robot name="fridge">
  <link name="base"/>
  <link name="link_0">
    <collision><origin xyz="0 0.5 0"/><geometry><box size="0.6 1 0.6"/></geometry></collision>
  </link>
  <link name="link_1">
    <visual name="door_panel"><origin xyz="-0.3 0.5 0.02"/><geometry><box size="0.6 1 0.04"/></geometry></visual>
    <collision><origin xyz="-0.3 0.5 0.02"/><geometry><box size="0.6 1 0.04"/></geometry></collision>
    <collision><origin xyz="-0.3 0.5 0.02"/><geometry><box size="0.6 1 0.04"/></geometry></collision>
  </link>
  <link name="link_2">
    <visual name="bar"><origin xyz="0 0 0.03" rpy="0 0 1.5707963267948966"/>
      <geometry><box size="0.3 0.02 0.02"/></geometry></visual>
  </link>
  <link name="link_3"><visual><geometry><cylinder radius="0.02" length="0.01"/></geometry></visual></link>
  <link name="link_4"><visual><origin xyz="0 0.1 0"/><geometry><sphere radius="0.05"/></geometry></visual></link>
  <joint name="joint_root" type="fixed">
    <origin rpy="1.570796326794897 0 -1.570796326794897" xyz="0 0 0"/>
    <parent link="base"/><child link="link_0"/>
  </joint>
  <joint name="joint_door" type="revolute">
    <origin xyz="0.3 0 0.3"/>
    <axis xyz="0 -0.1 0"/>
    <parent link="link_0"/><child link="link_1"/>
    <limit lower="-1.5707963267948966" upper="0" effort="10" velocity="1"/>
    <dynamics damping="0.5"/>
  </joint>
  <joint name="joint_handle" type="fixed">
    <origin xyz="-0.55 0.5 0.04"/>
    <parent link="link_1"/><child link="link_2"/>
  </joint>
  <joint name="joint_knob" type="continuous">
    <origin xyz="0.1 0.9 0.3"/><axis xyz="0 0 1"/>
    <parent link="link_0"/><child link="link_3"/>
    <mimic joint="joint_door" multiplier="1"/>
  </joint>
  <joint name="joint_slider" type="prismatic">
    <origin xyz="0 0.2 0"/><axis xyz="0 0 1"/>
    <parent link="link_0"/><child link="link_4"/>
  </joint>
</robot>
"""


def _hand_written_folder(tmp_path: Path) -> Path:
    folder = tmp_path / "fridge"
    folder.mkdir()
    (folder / "mobility.urdf").write_text(HAND_WRITTEN_URDF)
    (folder / "semantics.txt").write_text(
        "link_0 heavy refrigerator_body\nlink_1 hinge door\nlink_2 static handle\nlink_3 hinge knob\n")
    (folder / "meta.json").write_text('{"anno_id": "12345", "model_cat": "Refrigerator"}')
    return folder


def test_hand_written_urdf_quirks_are_repaired_and_noted(tmp_path):
    obj, notes = load_partnet_with_notes(_hand_written_folder(tmp_path))
    assert (obj.name, obj.category) == ("12345", "refrigerator")
    assert [(l.name, l.label, len(l.pieces)) for l in obj.links] == [
        ("link_0", "refrigerator_body", 1), ("link_1", "door", 2), ("link_3", "knob", 1), ("link_4", "body", 1)]
    door = obj.joint_of("link_1")
    # Y-up axis 0 -0.1 0 -> world -Z, then flipped with the range [-pi/2, 0] -> +Z, [0, pi/2].
    np.testing.assert_allclose(door.axis, [0.0, 0.0, 1.0], atol=1e-6)
    assert (door.lower, door.upper) == (0.0, pytest.approx(math.pi / 2))
    assert door.damping == 0.5 and door.friction == Joint.friction
    # The door still swings out to the front (-X) when its value increases.
    assert _opened_points(obj, door)[:, 0].mean() < _link_points(obj, "link_1")[:, 0].mean()
    handle = obj.link("link_1").pieces[1]
    assert handle.name == "handle/bar" and handle.kind == "box"
    lo, hi = (lambda p: (p.min(0), p.max(0)))(handle.world_vertices(obj.link("link_1").pose))
    np.testing.assert_allclose(hi - lo, [0.02, 0.02, 0.3], atol=1e-6)  # bar turned to stand vertical
    knob = obj.joint_of("link_3")
    assert knob.type == JointType.REVOLUTE and (knob.lower, knob.upper) == (None, None)
    slider = obj.joint_of("link_4")
    assert slider.type == JointType.PRISMATIC and not slider.limited
    np.testing.assert_allclose(slider.axis, [-1.0, 0.0, 0.0], atol=1e-6)
    assert [j.child for j in obj.movable_parts()] == ["link_1"]
    joined = "\n".join(notes)
    for expected in ("'joint_door': axis '0 -0.1 0' normalised", "'joint_door': opens toward negative values",
                     "'joint_knob': <mimic> ignored", "'joint_slider': prismatic joint without <limit>",
                     "link 'link_4' not listed"):
        assert expected in joined
    assert len(notes) == 5


def test_root_is_the_body_fixed_to_base_even_when_a_movable_link_comes_first(tmp_path):
    folder = tmp_path / "door"
    folder.mkdir()
    (folder / "mobility.urdf").write_text("""<robot name="d">
  <link name="base"/>
  <link name="link_0"><visual><origin xyz="0 1 0"/><geometry><box size="1 2 0.05"/></geometry></visual></link>
  <link name="link_1"><visual><geometry><box size="1.2 0.1 0.1"/></geometry></visual></link>
  <joint name="joint_0" type="revolute"><origin xyz="0.5 0 0"/><axis xyz="0 1 0"/>
    <parent link="base"/><child link="link_0"/><limit lower="0" upper="1.5"/></joint>
  <joint name="joint_1" type="fixed"><origin rpy="1.5708 0 -1.5708"/><parent link="base"/><child link="link_1"/>
  </joint>
</robot>""")
    (folder / "semantics.txt").write_text("link_0 hinge door\nlink_1 heavy door_frame\n")
    obj, notes = load_partnet_with_notes(folder)
    assert (obj.name, obj.category) == ("door", "unknown")  # no meta.json: folder name, noted
    assert [(l.name, l.label) for l in obj.links] == [("link_1", "door_frame"), ("link_0", "door")]
    assert obj.joints[0].parent == "link_1"
    assert len(notes) == 1 and "meta.json" in notes[0]


def test_links_without_a_joint_are_written_fixed_and_merged_into_the_root(tmp_path):
    obj = make_test_cabinet()
    shelf = Link("shelf", pose_from(None, (0.0, 0.0, 0.3)), (Piece("box", np.eye(4), size=(0.3, 0.4, 0.01),
                                                                    name="board"),), label="shelf")
    with_shelf = ArticulatedObject(obj.name, obj.category, obj.links + (shelf,), obj.joints)
    loaded = load_partnet(write_partnet(with_shelf, tmp_path / "obj"))
    assert [l.name for l in loaded.links] == [l.name for l in obj.links]
    board = loaded.root.pieces[-1]
    assert board.name == "shelf/board"
    np.testing.assert_allclose(board.world_vertices(loaded.root.pose), shelf.pieces[0].world_vertices(shelf.pose),
                               atol=1e-9)


# --- OBJ parser ---------------------------------------------------------------------------------------------------


def test_obj_parser_accepts_the_forms_real_files_use():
    text = b"""# exporter comment
mtllib missing.mtl
o first
v 0 0 0
v 1 0 0 0.5 0.5 0.5
v 1 1 0
v 0 1 0
vn 0 0 1
vt 0 0
usemtl nothing
f 1//1 2//1 3//1 4//1
g second
v 0 0 1
v 1 0 1
v 1 1 1
f -3/1/1 -2/1/1 -1/1/1
f 5 5 6
v 9 9 9
"""
    mesh = parse_obj(text)
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3], [4, 5, 6]]  # quad fanned, degenerate dropped
    assert mesh.vertices.shape == (7, 3)  # the unused vertex 9 9 9 is dropped
    assert mesh.vertices[1].tolist() == [1.0, 0.0, 0.0]


def test_obj_fast_path_matches_the_line_by_line_parser():
    rng = np.random.default_rng(5)
    forms = ["{}", "{}/1", "{}//1", "{}/1/1"]
    for _ in range(50):
        vertices = rng.normal(size=(rng.integers(3, 12), 3))
        polygons = [rng.choice(len(vertices), size=rng.integers(1, 7)) for _ in range(rng.integers(1, 6))]
        lines = [f"v {x!r} {y!r} {z!r}" for x, y, z in vertices.tolist()] + ["vt 0 0", "vn 0 0 1"]
        lines += ["f " + " ".join(forms[rng.integers(4)].format(i + 1) for i in p) for p in polygons]
        fast, slow = obj_io._parse_plain(lines), obj_io._parse_line_by_line(lines)
        assert fast is not None
        np.testing.assert_array_equal(fast.faces, slow.faces)
        np.testing.assert_array_equal(fast.vertices, slow.vertices)


@pytest.mark.parametrize("text,message", [
    (b"v 1 2\nf 1 1 1\n", "line 1: vertex needs 3 coordinates"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 x\n", "line 4: face corner 'x'"),
    (b"v 0 0 0\nf 1 2 3\n", "line 2: face index 3 exceeds the 1 vertices"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf\t1 2 9\n", "line 5: face index 9 exceeds the 3 vertices"),
    (b"v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "line 2: vertex coordinate is not finite"),
    (b"v 0 0 0\nv 1 0 0\nv 0 1 inf\nf 1 2 3\n", "line 3: vertex coordinate is not finite"),
    (b"v 0 0 0\nv 1 0 0\nf 1 2 -3\n", "line 3: relative face index -3 before the first vertex"),
    (b"v 0 0 0\nf 0 1 1\n", "face index 0"),
    (b"hello world\nthis is text\n", "not an OBJ file"),
    (bytes(range(256)), "binary data"),
])
def test_obj_parser_names_the_broken_line(text, message):
    with pytest.raises(MeshFormatError, match=message):
        parse_obj(text)


def test_obj_write_read_is_exact(tmp_path):
    rng = np.random.default_rng(3)
    vertices = rng.normal(size=(30, 3)) * 1e3
    faces = np.stack([rng.permutation(30)[:3] for _ in range(40)])
    (tmp_path / "m.obj").write_text(obj_io.obj_text(vertices, faces), encoding="utf-8")
    mesh = obj_io.read_obj(tmp_path / "m.obj")
    np.testing.assert_array_equal(mesh.vertices[mesh.faces], vertices[faces])


# --- writer atomicity ---------------------------------------------------------------------------------------------


def test_failed_write_leaves_no_folder(tmp_path, monkeypatch):
    def broken_obj_text(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(partnet_writer, "obj_text", broken_obj_text)
    with pytest.raises(OSError, match="disk full"):
        write_partnet(make_test_cabinet(), tmp_path / "obj")
    assert list(tmp_path.iterdir()) == []


def test_writer_replaces_an_object_folder_but_not_other_folders(tmp_path):
    folder = write_partnet(make_test_cabinet(), tmp_path / "obj", model_id="first")
    write_partnet(make_test_cabinet(), folder, model_id="second")
    assert load_partnet(folder).name == "second"
    assert [p.name for p in tmp_path.iterdir()] == ["obj"]
    precious = tmp_path / "precious"
    precious.mkdir()
    (precious / "thesis.tex").write_text("do not delete")
    with pytest.raises(FileExistsError, match="not an object folder"):
        write_partnet(make_test_cabinet(), precious)
    assert (precious / "thesis.tex").read_text() == "do not delete"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["obj", "precious"]


def test_writer_refuses_objects_the_layout_cannot_hold(tmp_path):
    obj = make_test_cabinet()
    bad_axis = dataclasses.replace(obj.joints[0], axis=np.zeros(3))
    with pytest.raises(ValueError, match="'door_hinge': axis"):
        write_partnet(ArticulatedObject(obj.name, obj.category, obj.links, (bad_axis,) + obj.joints[1:]),
                      tmp_path / "a")
    spaced = Link("my door", obj.links[1].pose, obj.links[1].pieces, "door")
    with pytest.raises(ValueError, match="whitespace"):
        write_partnet(ArticulatedObject(obj.name, obj.category, (obj.links[0], spaced), ()), tmp_path / "b")
    assert list(tmp_path.iterdir()) == []
