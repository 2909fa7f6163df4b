"""Messy real-world PartNet-Mobility input: quirks seen in (or reported about) real mobility.urdf folders, each
loaded with the right joints, labels and geometry and a note for every repair (the refusals live in
test_partnet_bad_input). Then the two real samples, mutated the ways real files differ."""

from __future__ import annotations

import json
import re
import shutil
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from gamma_jax.objects import obj_io
from gamma_jax.objects.obj_io import parse_obj
from gamma_jax.objects.partnet import load_partnet, load_partnet_with_notes
from gamma_jax.objects.partnet_writer import write_partnet
from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece, pose_from
from gamma_jax.types import JointType

BOX_OBJ = """# a unit cube
v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 0 0 1\nv 1 0 1\nv 1 1 1\nv 0 1 1
f 1 4 3 2\nf 5 6 7 8\nf 1 2 6 5\nf 2 3 7 6\nf 3 4 8 7\nf 4 1 5 8
"""


def _box(size, offset) -> Piece:
    mesh = parse_obj(BOX_OBJ.encode())
    return Piece("mesh", pose_from(None, offset), vertices=mesh.vertices * np.asarray(size), faces=mesh.faces,
                 name="box")


@pytest.fixture
def cabinet(tmp_path: Path) -> Path:
    """A written cabinet: mesh body (two pieces), door on a vertical hinge, drawer sliding along -X."""
    body = Link("body", np.eye(4), (_box((0.5, 0.6, 0.8), (0, -0.3, 0)), _box((0.5, 0.6, 0.02), (0, -0.3, 0.4))),
                label="cabinet_body")
    door = Link("door", np.eye(4), (_box((0.02, 0.3, 0.4), (-0.02, -0.3, 0.4)),), label="door")
    drawer = Link("drawer", np.eye(4), (_box((0.45, 0.3, 0.3), (0.0, 0.0, 0.05)),), label="drawer")
    joints = (Joint("door_hinge", "revolute", "body", "door", np.array([0, 0, 1.0]), np.array([-0.02, -0.3, 0.4]),
                    0.0, 1.5),
              Joint("drawer_slide", "prismatic", "body", "drawer", np.array([-1.0, 0, 0]), np.zeros(3), 0.0, 0.3))
    return write_partnet(ArticulatedObject("cab", "cabinet", (body, door, drawer), joints), tmp_path / "cab")


def _edit(folder: Path, edit) -> None:
    """Apply `edit` to the parsed mobility.urdf root and write it back."""
    tree = ET.parse(folder / "mobility.urdf")
    edit(tree.getroot())
    tree.write(folder / "mobility.urdf", encoding="utf-8")


def _joint(root: ET.Element, name: str) -> ET.Element:
    return root.find(f"joint[@name='{name}']")


def _has(notes, *fragments) -> bool:
    return any(all(f in note for f in fragments) for note in notes)


def _folder(tmp_path: Path, urdf: str, semantics: str, meshes: dict[str, str] | None = None,
            model_cat: str = "StorageFurniture") -> Path:
    folder = tmp_path / "raw"
    (folder / "textured_objs").mkdir(parents=True)
    (folder / "mobility.urdf").write_text(urdf)
    (folder / "semantics.txt").write_text(semantics)
    (folder / "meta.json").write_text(json.dumps({"anno_id": "77", "model_cat": model_cat}))
    for name, text in (meshes or {"textured_objs/original-1.obj": BOX_OBJ}).items():
        (folder / name).write_text(text)
    return folder


def _mesh_link(name: str, file: str = "textured_objs/original-1.obj", extra: str = "") -> str:
    return (f'<link name="{name}"><visual><geometry><mesh filename="{file}"/></geometry></visual>'
            f'<collision><geometry><mesh filename="{file}"/></geometry></collision>{extra}</link>')


ROOT_JOINT = ('<joint name="root" type="fixed"><origin rpy="1.570796326794897 0 -1.570796326794897"/>'
              '<parent link="base"/><child link="link_1"/></joint>')


# --- kinematic structure ------------------------------------------------------------------------------------------


def _screw_folder(tmp_path: Path) -> Path:
    """Bottle 3763 as stored: body -prismatic-> link_0_helper (no geometry, defined last) -continuous-> lid."""
    urdf = f"""<?xml version="1.0" ?><robot name="partnet_3763"><link name="base"/>{_mesh_link("link_0")}
  <joint name="joint_0" type="continuous"><origin xyz="0.0 0 0.0"/><axis xyz="0 1 0"/>
    <child link="link_0"/><parent link="link_0_helper"/></joint>
  {_mesh_link("link_1")}{ROOT_JOINT}<link name="link_0_helper"/>
  <joint name="joint_2" type="prismatic"><origin xyz="-0.0055 0 -0.0011"/><axis xyz="0 1 0"/>
    <child link="link_0_helper"/><parent link="link_1"/><limit lower="-0.108" upper="-0.008"/></joint>
</robot>"""
    folder = _folder(tmp_path, urdf, "link_0 slider lid\nlink_1 free body\n", model_cat="Bottle")
    (folder / "mobility_v2.json").write_text(json.dumps([
        {"id": 0, "parent": 1, "joint": "slider", "name": "lid", "jointData": {"axis": {
            "origin": [-0.0055, 0, -0.0011], "direction": [0, 1, 0]}, "limit": {
            "a": -0.108, "b": -0.008, "noLimit": False, "rotates": True, "rotationLimit": 180}}},
        {"id": 1, "parent": -1, "joint": "free", "name": "body", "jointData": {}}]))
    return folder


def test_screw_like_slider_with_a_helper_link_as_in_bottle_3763(tmp_path):
    obj, notes = load_partnet_with_notes(_screw_folder(tmp_path))
    assert obj.category == "bottle"
    assert [(l.name, l.label, len(l.pieces)) for l in obj.links] == [
        ("link_1", "body", 1), ("link_0_helper", "helper", 0), ("link_0", "lid", 1)]
    slide, turn = obj.joint_of("link_0_helper"), obj.joint_of("link_0")
    assert (slide.type, slide.parent, slide.lower, slide.upper) == (JointType.PRISMATIC, "link_1", 0.008, 0.108)
    np.testing.assert_allclose(slide.axis, [0, 0, -1], atol=1e-9)  # Y-up +Y, flipped with the negative range
    assert (turn.type, turn.parent, turn.limited) == (JointType.REVOLUTE, "link_0_helper", False)
    np.testing.assert_allclose(turn.axis, [0, 0, 1], atol=1e-9)
    assert obj.movable_parts() == (turn,)  # the joint whose child is the labelled part
    assert _has(notes, "'link_0_helper'", "helper link between joint 'joint_2' (prismatic) and ['joint_0']")
    assert _has(notes, "'joint_2'", "excludes the rest pose 0")
    assert len(notes) == 3 and not _has(notes, "marked")  # the third: range flipped


def test_links_without_geometry_leaf_dropped_intermediate_kept(tmp_path):
    urdf = f"""<robot name="r"><link name="base"/>{_mesh_link("link_1")}{ROOT_JOINT}
  <link name="link_2"><inertial><mass value="1"/></inertial></link>
  <link name="link_3"><visual><geometry><mesh filename="textured_objs/new-6.obj"/></geometry></visual></link>
  <link name="link_4"/>{_mesh_link("link_5")}
  <joint name="j2" type="revolute"><axis xyz="0 1 0"/><parent link="link_1"/><child link="link_2"/>
    <limit lower="0" upper="1"/></joint>
  <joint name="j3" type="continuous"><axis xyz="0 1 0"/><parent link="link_1"/><child link="link_3"/></joint>
  <joint name="j4" type="prismatic"><axis xyz="1 0 0"/><parent link="link_1"/><child link="link_4"/>
    <limit lower="0" upper="0.5"/></joint>
  <joint name="j5" type="revolute"><axis xyz="0 1 0"/><parent link="link_4"/><child link="link_5"/>
    <limit lower="0" upper="1.5"/></joint>
</robot>"""
    folder = _folder(tmp_path, urdf, "link_1 heavy body\nlink_3 hinge knob\nlink_4 slider shelf\nlink_5 hinge door\n")
    obj, notes = load_partnet_with_notes(folder)
    assert [(l.name, l.label, len(l.pieces)) for l in obj.links] == [
        ("link_1", "body", 1), ("link_4", "shelf", 0), ("link_5", "door", 1)]
    assert [j.name for j in obj.joints] == ["j4", "j5"] and [j.name for j in obj.movable_parts()] == ["j5"]
    assert _has(notes, "new-6.obj: link 'link_3': mesh file not found, piece skipped")  # SAPIEN skips these too
    assert _has(notes, "'link_2' has no geometry and nothing movable below it: dropped with its joint 'j2'")
    assert _has(notes, "'link_3' has no geometry", "dropped with its joint 'j3'")
    assert len(notes) == 3


def test_stray_empty_link_is_dropped(cabinet):
    _edit(cabinet, lambda root: root.append(ET.fromstring('<link name="link_9_helper"/>')))
    obj, notes = load_partnet_with_notes(cabinet)
    assert len(obj.links) == 3 and notes == (f"{cabinet / 'mobility.urdf'}: link 'link_9_helper' has no joint "
                                             "and no geometry, dropped",)


def test_door_label_on_a_fixed_child_of_an_unlisted_moving_link(tmp_path):
    urdf = f"""<robot name="r"><link name="base"/>{_mesh_link("link_1")}{ROOT_JOINT}<link name="link_0"/>
  {_mesh_link("link_0_0")}<joint name="j0" type="revolute"><axis xyz="0 1 0"/><parent link="link_1"/>
  <child link="link_0"/><limit lower="0" upper="1"/></joint>
  <joint name="j00" type="fixed"><parent link="link_0"/><child link="link_0_0"/></joint></robot>"""
    obj, notes = load_partnet_with_notes(_folder(tmp_path, urdf, "link_1 heavy body\nlink_0_0 hinge door\n"))
    assert [(l.name, l.label, len(l.pieces)) for l in obj.links] == [("link_1", "body", 1), ("link_0", "door", 1)]
    assert [j.name for j in obj.movable_parts()] == ["j0"]
    assert notes == (f"{tmp_path / 'raw' / 'mobility.urdf'}: link 'link_0_0' (labelled 'door') is fixed to "
                     "'link_0' and merged into it, which takes its label",)


def test_screw_chain_survives_a_write_read_round_trip(tmp_path):
    obj = load_partnet(_screw_folder(tmp_path))
    again, notes = load_partnet_with_notes(write_partnet(obj, tmp_path / "again"))
    _same(obj, again)
    assert again.link("link_0_helper").label == "helper" and again.movable_parts()[0].child == "link_0"
    assert len(notes) == 1 and "excludes the rest pose 0" in notes[0]


# --- joints: origins, axes, limits ----------------------------------------------------------------------------


def test_missing_origin_rpy_only_origin_and_missing_axis(tmp_path):
    urdf = f"""<robot name="r"><link name="base"/>{_mesh_link("link_1")}{ROOT_JOINT}{_mesh_link("link_0")}
  {_mesh_link("link_2")}
  <joint name="j0" type="Revolute"><parent link="link_1"/><child link="link_0"/><limit lower="0" upper="1"/></joint>
  <joint name="j2" type="prismatic"><origin rpy="0 0 1.5707963267948966"/><axis xyz="1 0 0"/>
    <parent link="link_1"/><child link="link_2"/><limit lower="0" upper="0.2"/></joint></robot>"""
    folder = _folder(tmp_path, urdf, "link_1 heavy body\nlink_0 hinge door\nlink_2 slider drawer\n")
    obj, notes = load_partnet_with_notes(folder)
    hinge, slide = obj.joint_of("link_0"), obj.joint_of("link_2")
    np.testing.assert_allclose(hinge.axis, [0, -1, 0], atol=1e-9)  # URDF default x, Y-up object frame -> world -Y
    np.testing.assert_allclose(slide.axis, [0, 0, 1], atol=1e-9)  # x turned 90 deg about the Y-up z: Y-up y = world z
    np.testing.assert_allclose(obj.link("link_0").pose, obj.root.pose, atol=1e-12)  # no <origin>: identity
    assert notes == (f"{folder / 'mobility.urdf'}: joint 'j0': no <axis>, URDF default '1 0 0' used",)


@pytest.mark.parametrize("limit,expected,note", [
    ('<limit effort="30" velocity="1"/>', None, "no lower/upper (only effort/velocity), treated as unlimited"),
    ('<limit upper="1.2"/>', (0.0, 1.2), "no lower, URDF default 0 used"),
    ('<limit lower="1.2" upper="0"/>', (0.0, 1.2), "lower 1.2 exceeds upper 0, swapped"),
    ('<limit lower="-inf" upper="inf"/>', None, "is unbounded, treated as unlimited"),
    ('<limit lower="0" upper="1e10"/>', None, "is unbounded, treated as unlimited"),
    ('<limit lower="-6.2832" upper="6.2832"/>', None, "full turn or more, treated as unlimited"),
    ('<limit lower="0" upper="9.42"/>', None, "full turn or more, treated as unlimited"),
    ('<limit lower="0" upper="0"/>', (0.0, 0.0), "empty range [0.0, 0.0], the part cannot move"),
])
def test_revolute_limit_variants(cabinet, limit, expected, note):
    def set_limit(root):
        joint = _joint(root, "door_hinge")
        joint.remove(joint.find("limit"))
        joint.append(ET.fromstring(limit))

    _edit(cabinet, set_limit)
    obj, notes = load_partnet_with_notes(cabinet)
    door = obj.joint_of("door")
    assert (door.lower, door.upper) == (expected or (None, None)) and door.type == JointType.REVOLUTE
    assert len(notes) == 1 and _has(notes, "joint 'door_hinge'", note)


def test_continuous_ignores_its_limit_and_fixed_ignores_garbage(cabinet):
    def edit(root):
        _joint(root, "door_hinge").set("type", "continuous")
        root.append(ET.fromstring('<link name="handle"><visual><geometry><box size="0.01 0.01 0.1"/></geometry>'
                                  '</visual></link>'))
        root.append(ET.fromstring('<joint name="h" type="fixed"><axis xyz="None nan"/><limit lower="x"/>'
                                  '<parent link="door"/><child link="handle"/></joint>'))

    _edit(cabinet, edit)
    obj, notes = load_partnet_with_notes(cabinet)
    assert not obj.joint_of("door").limited and len(obj.link("door").pieces) == 2
    assert notes == ()


@pytest.mark.parametrize("axis,expected,note", [("0 0.1 0", [0, 0, 1], "normalised (length 0.1)"),
                                                ("None 1 0", [0, 0, 1], "'None' read as 0")])
def test_axis_quirks(cabinet, axis, expected, note):
    _edit(cabinet, lambda root: _joint(root, "door_hinge").find("axis").set("xyz", axis))
    obj, notes = load_partnet_with_notes(cabinet)
    np.testing.assert_allclose(obj.joint_of("door").axis, expected, atol=1e-9)
    assert len(notes) == 1 and _has(notes, "joint 'door_hinge'", note)


# --- mesh files and names -------------------------------------------------------------------------------------


def _door_mesh(folder: Path) -> Path:
    filename = ET.parse(folder / "mobility.urdf").getroot().find("link[@name='door']/visual/geometry/mesh")
    return folder / filename.get("filename")


def _rename_door_mesh(folder: Path, new_reference: str) -> None:
    old = _door_mesh(folder).relative_to(folder).as_posix()

    def edit(root):
        for mesh in root.iter("mesh"):
            if mesh.get("filename") == old:
                mesh.set("filename", new_reference)

    _edit(folder, edit)


@pytest.mark.parametrize("reference,note", [
    ("./textured_objs/{stem}.obj", None), ("  textured_objs/{stem}.obj ", None),
    ("textured_objs\\{stem}.obj", None), ("package://cab/textured_objs/{stem}.obj", None),
    ("file://{folder}/textured_objs/{stem}.obj", None),
    ("textured_objs/{stem}.OBJ", "not found as written"),  # case-sensitive file system, lower-case file
    ("/home/annotator/partnet/4711/textured_objs/{stem}.obj", "not found as written"),  # another machine's path
    ("package://textured_objs/{stem}.obj", "not found as written"),  # package name missing
])
def test_mesh_reference_variants(cabinet, reference, note):
    reference = reference.format(stem=_door_mesh(cabinet).stem, folder=cabinet)
    _rename_door_mesh(cabinet, reference)
    obj, notes = load_partnet_with_notes(cabinet)
    assert len(obj.link("door").pieces) == 1 and len(obj.link("door").pieces[0].faces) == 12
    assert len(notes) == (1 if note else 0) and (note is None or _has(notes, "link 'door'", note))


def test_upper_case_mesh_files_and_spaces_in_file_names(cabinet):
    mesh = _door_mesh(cabinet)
    spaced = mesh.with_name("door panel.OBJ")
    mesh.rename(spaced)
    _rename_door_mesh(cabinet, "textured_objs/door panel.OBJ")
    obj, notes = load_partnet_with_notes(cabinet)
    assert notes == () and obj.link("door").pieces[0].source == "textured_objs/door panel.OBJ"


def test_visual_and_collision_lists(tmp_path):
    """PartNet copies visuals into collisions; a file with its own collision hulls is read from its visuals."""
    hull = '<collision><geometry><mesh filename="textured_objs/hull.obj"/></geometry></collision>'
    urdf = f"""<robot name="r"><link name="base"/>{_mesh_link("link_1", extra=hull)}{ROOT_JOINT}
  <link name="link_0">{hull}<collision><origin xyz="0 0 0.5"/><geometry><sphere radius="0.1"/></geometry>
  </collision></link><link name="link_2"><visual><geometry><mesh filename="textured_objs/original-1.obj"/>
  </geometry></visual><collision><geometry><mesh filename="textured_objs/hull.obj"/></geometry></collision></link>
  <joint name="j0" type="revolute"><axis xyz="0 1 0"/><parent link="link_1"/><child link="link_0"/>
    <limit lower="0" upper="1"/></joint>
  <joint name="j2" type="revolute"><axis xyz="0 1 0"/><parent link="link_1"/><child link="link_2"/>
    <limit lower="0" upper="1"/></joint></robot>"""
    meshes = {"textured_objs/original-1.obj": BOX_OBJ, "textured_objs/hull.obj": BOX_OBJ.replace(" 1", " 2")}
    folder = _folder(tmp_path, urdf, "link_1 heavy body\nlink_0 hinge door\nlink_2 hinge door\n", meshes)
    obj, notes = load_partnet_with_notes(folder)
    assert [p.source or p.kind for p in obj.link("link_1").pieces] == ["textured_objs/original-1.obj",
                                                                      "textured_objs/hull.obj"]
    assert [p.source or p.kind for p in obj.link("link_0").pieces] == ["textured_objs/hull.obj", "sphere"]
    assert [p.source for p in obj.link("link_2").pieces] == ["textured_objs/original-1.obj"]
    assert len(notes) == 2 and _has(notes, "'link_1': 1 collision piece(s) without a visual twin kept")
    assert _has(notes, "'link_2': visual and collision pieces differ; the 1 visual piece(s) used")


def test_a_missing_mesh_beside_other_geometry_is_skipped(cabinet):
    body_meshes = ET.parse(cabinet / "mobility.urdf").getroot().findall("link[@name='body']/visual/geometry/mesh")
    gone = cabinet / body_meshes[1].get("filename")
    gone.unlink()
    obj, notes = load_partnet_with_notes(cabinet)
    assert len(obj.link("body").pieces) == 1
    assert notes == (f"{gone}: link 'body': mesh file not found, piece skipped",)


def test_link_names_with_spaces(tmp_path):
    urdf = f"""<robot name="r"><link name="base"/>{_mesh_link("the body")}{_mesh_link("door 1")}
  <joint name="root" type="fixed"><origin rpy="1.570796326794897 0 -1.570796326794897"/>
    <parent link="base"/><child link="the body"/></joint>
  <joint name="door hinge" type="revolute"><axis xyz="0 1 0"/><parent link="the body"/><child link="door 1"/>
    <limit lower="0" upper="1"/></joint></robot>"""
    folder = _folder(tmp_path, urdf, "the body heavy cabinet_body\ndoor 1 hinge door\n")
    obj, notes = load_partnet_with_notes(folder)
    assert [(l.name, l.label) for l in obj.links] == [("the_body", "cabinet_body"), ("door_1", "door")]
    (door,) = obj.movable_parts()
    assert (door.name, door.parent, door.child) == ("door_hinge", "the_body", "door_1")
    assert len(notes) == 3 and _has(notes, "name 'door 1' written as 'door_1'")


# --- text encodings and side files ----------------------------------------------------------------------------


def _clean_and_messy(folder: Path, mess) -> tuple[ArticulatedObject, ArticulatedObject, tuple[str, ...]]:
    clean = load_partnet(folder)
    for path in sorted(folder.rglob("*")):
        if path.is_file():
            mess(path)
    messy, notes = load_partnet_with_notes(folder)
    return clean, messy, notes


def _same(a: ArticulatedObject, b: ArticulatedObject) -> None:
    assert [(l.name, l.label, len(l.pieces)) for l in a.links] == [(l.name, l.label, len(l.pieces)) for l in b.links]
    for la, lb in zip(a.links, b.links):
        for pa, pb in zip(la.pieces, lb.pieces):
            np.testing.assert_allclose(pa.world_vertices(la.pose), pb.world_vertices(lb.pose), atol=1e-9)
    for ja, jb in zip(a.joints, b.joints):
        assert (ja.name, ja.type, ja.parent, ja.child, ja.lower, ja.upper) == \
            (jb.name, jb.type, jb.parent, jb.child, jb.lower, jb.upper)
        np.testing.assert_allclose(ja.axis, jb.axis, atol=1e-9)


@pytest.mark.parametrize("encoding", ["crlf+bom", "utf-16-urdf"])
def test_crlf_line_ends_and_byte_order_marks_everywhere(cabinet, encoding):
    def mess(path: Path):
        if encoding == "utf-16-urdf":
            if path.name == "mobility.urdf":
                path.write_bytes(path.read_text().replace("utf-8", "UTF-16").encode("utf-16"))
            return
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes().replace(b"\n", b"\r\n"))

    clean, messy, notes = _clean_and_messy(cabinet, mess)
    _same(clean, messy)
    assert notes == ()


def test_messy_semantics_file(cabinet):
    (cabinet / "semantics.txt").write_text(
        "\n# exported by hand\nbody   heavy   cabinet_body   \n\n\tdoor hinge rotation door\t\n"
        "door hinge drawer\nghost slider drawer\n\n")
    obj, notes = load_partnet_with_notes(cabinet)
    assert [(l.name, l.label) for l in obj.links] == [("body", "cabinet_body"), ("door", "rotation_door"),
                                                      ("drawer", "drawer")]
    assert {j.child for j in obj.movable_parts()} == {"door", "drawer"}
    assert len(notes) == 3
    assert _has(notes, "line 6: link 'door' listed again, first entry kept")
    assert _has(notes, "link 'ghost' is not in mobility.urdf, ignored")
    assert _has(notes, "link 'drawer' not listed, label 'drawer' from mobility_v2.json")


def test_semantics_and_mobility_json_disagreeing_on_the_part_kind(cabinet):
    (cabinet / "semantics.txt").write_text("body heavy cabinet_body\ndoor hinge door\ndrawer slider knob\n")
    obj, notes = load_partnet_with_notes(cabinet)
    assert obj.link("drawer").label == "knob" and [j.child for j in obj.movable_parts()] == ["door"]
    assert notes == (f"{cabinet / 'semantics.txt'}: link 'drawer' is 'knob' but mobility_v2.json calls it "
                     "'drawer'; 'knob' kept",)


def test_without_semantics_the_labels_come_from_mobility_json(cabinet):
    (cabinet / "semantics.txt").unlink()
    obj, notes = load_partnet_with_notes(cabinet)
    assert [l.label for l in obj.links] == ["cabinet_body", "door", "drawer"]
    assert notes == (f"{cabinet / 'semantics.txt'}: file not found, labels taken from mobility_v2.json",)


@pytest.mark.parametrize("model_cat,category", [
    ("StorageFurniture", "cabinet"), ("Refrigerator", "refrigerator"), ("Microwave", "microwave"), ("Door", "door"),
    ("Safe", "safe"), ("WashingMachine", "washing_machine"), ("Table", "table"), ("Dishwasher", "dishwasher"),
    ("Oven", "oven"), ("Washing Machine", "washing_machine"), (" storage_furniture ", "cabinet"),
])
def test_meta_model_cat_variants(cabinet, model_cat, category):
    (cabinet / "meta.json").write_text('\ufeff{"anno_id": 12092, "model_cat": ' + json.dumps(model_cat) + "}",
                                       encoding="utf-8")
    obj, notes = load_partnet_with_notes(cabinet)
    assert (obj.name, obj.category, notes) == ("12092", category, ())


# --- OBJ files ------------------------------------------------------------------------------------------------

SQUARE = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)


@pytest.mark.parametrize("text", [
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf 1 2 3 4\n",
    "o a\ng b\ns 1\nv 0 0 0\nv 1 0 0\nvt 0 0\nvt 1 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nf 1/1/1 2/2/1 3/1/1 4/2/1\n",
    "v 0 0 0 0.5 0.5 0.5\nv 1 0 0 1 1 1\nv 1 1 0 0 0 0\nv 0 1 0 1 0 0\nf 1/1 2/2 3/3 4/4\n",
    "v 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nf -4//1 -3//1 -2//1 -1//1\n",
    "\ufeffv 0 0 0\r\nv 1 0 0\r\nv 1 1 0\r\nv 0 1 0\r\nf 1 2 \\\r\n 3 4\r\n",
    "  v\t0 0 0 # origin\n\tv 1 0 0\nv 1 1 0\nv 0 1 0\nusemtl red\nf 1 2 3 4 # the square\n",
    "f 1 2 3 4\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\n",  # faces before their vertices
])
def test_obj_variants_give_the_same_square(text):
    mesh = parse_obj(text.encode("utf-8"))
    np.testing.assert_array_equal(mesh.vertices, SQUARE)
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3]]


def test_common_obj_forms_take_the_vectorised_path():
    for text in ["v 0 0 0 1\nv 1 0 0 1\nv 1 1 0 1\nf 1/1/1 2/2/2 3/3/3\n", "v 0 0 0\nv 1 0 0\nv 1 1 0\nf -3 -2 -1\n"]:
        assert obj_io._parse_plain(text.splitlines()) is not None


def test_degenerate_triangles_are_dropped():
    text = ("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 1 0 0\nv 0.1 0.2 0.3\nv 0.2 0.4 0.6\nv 0.3 0.6 0.9\n"
            "f 1 2 3\nf 1 2 4\nf 2 5 3\nf 1 1 3\nf 6 7 8\nf 1 2 3\n")  # collinear, coincident, repeated
    mesh = parse_obj(text.encode())
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 1, 2]] and len(mesh.vertices) == 3
    sliver = parse_obj(b"v 0 0 0\nv 1 0 0\nv 0.5 1e-6 0\nf 1 2 3\n")  # thin but real: kept
    assert len(sliver.faces) == 1


def test_half_a_million_faces_parse_in_seconds():
    rng = np.random.default_rng(0)
    vertices = rng.normal(size=(250_000, 3))
    faces = rng.integers(1, 250_001, size=(500_000, 3))
    text = ("o big\n" + "\n".join(f"v {a:.6f} {b:.6f} {c:.6f}" for a, b, c in vertices.tolist()) + "\nvn 0 0 1\n"
            + "\n".join(f"f {a}//1 {b}//1 {c}//1" for a, b, c in faces.tolist()) + "\n").encode()
    start = time.perf_counter()
    mesh = parse_obj(text)
    elapsed = time.perf_counter() - start
    assert len(mesh.faces) > 499_000 and elapsed < 8.0, elapsed  # ~1-2 s on the 2-core CPU


# --- the real samples, mutated ----------------------------------------------------------------------------------

DOOR_OF = {"7236": ("link_0", "joint_0"), "46236": ("link_0", "joint_0")}


def _upper_case_meshes(folder: Path) -> None:
    for path in (folder / "textured_objs").glob("*.obj"):
        path.rename(path.with_suffix(".OBJ"))
    urdf = folder / "mobility.urdf"
    urdf.write_text(re.sub(r'(filename="[^"]+)\.obj"', r'\1.OBJ"', urdf.read_text()))


def _drop_first_collision(folder: Path, link: str) -> None:
    def edit(root):
        element = root.find(f"link[@name='{link}']")
        element.remove(element.find("collision"))

    _edit(folder, edit)


def _rewrite_objs(folder: Path, rewrite) -> None:
    for path in (folder / "textured_objs").glob("*.obj"):
        path.write_bytes(rewrite(path.read_bytes()))


def _add_texture_coordinates(data: bytes) -> bytes:
    data = data.replace(b"\nvn ", b"\nvt 0.5 0.5\nvn ", 1)
    return re.sub(rb"(\d+)//(\d+)", rb"\1/1/\2", data)


MUTATIONS = {
    "upper-case .OBJ": (lambda f, s: _upper_case_meshes(f), ()),
    "one collision block gone": (lambda f, s: _drop_first_collision(f, DOOR_OF[s][0]),
                                 ("1 visual piece(s) without a collision twin kept",)),
    "CRLF meshes": (lambda f, s: _rewrite_objs(f, lambda d: d.replace(b"\n", b"\r\n")), ()),
    "no normals": (lambda f, s: _rewrite_objs(f, lambda d: re.sub(rb"(?m)^vn .*\n", b"", d)), ()),
    "texture coordinates": (lambda f, s: _rewrite_objs(f, _add_texture_coordinates), ()),
    "non-unit axis": (lambda f, s: _edit(f, lambda r: _scale_axis(_joint(r, DOOR_OF[s][1]), 0.1)),
                      ("normalised (length 0.1)",)),
    "continuous door": (lambda f, s: _edit(f, lambda r: _joint(r, DOOR_OF[s][1]).set("type", "continuous")), ()),
    "free body": (lambda f, s: (f / "semantics.txt").write_text(
        (f / "semantics.txt").read_text().replace(" heavy ", " free ")), ()),
}


def _scale_axis(joint: ET.Element, factor: float) -> None:
    axis = joint.find("axis")
    axis.set("xyz", " ".join(repr(float(v) * factor) for v in axis.get("xyz").split()))


def _sample_copy(shared_samples: Path, sample: str, tmp_path: Path) -> Path:
    return Path(shutil.copytree(shared_samples / sample, tmp_path / sample))


@pytest.mark.parametrize("mutation", list(MUTATIONS))
@pytest.mark.parametrize("sample", ["7236", "46236"])
def test_mutated_real_sample_loads_the_same(shared_samples, tmp_path, sample, mutation):
    folder = _sample_copy(shared_samples, sample, tmp_path)
    clean = load_partnet(folder)
    mutate, expected_notes = MUTATIONS[mutation]
    mutate(folder, sample)
    obj, notes = load_partnet_with_notes(folder)
    door = obj.joint_of(DOOR_OF[sample][0])
    if mutation == "continuous door":
        assert not door.limited and door.type == JointType.REVOLUTE and door in obj.movable_parts()
        obj = ArticulatedObject(obj.name, obj.category, obj.links, clean.joints)  # the rest must be unchanged
    _same(clean, obj)
    assert len(notes) == len(expected_notes) and all(_has(notes, n) for n in expected_notes), notes


@pytest.mark.parametrize("sample", ["7236", "46236"])
def test_real_sample_with_every_mutation_at_once(shared_samples, tmp_path, sample):
    folder = _sample_copy(shared_samples, sample, tmp_path)
    clean = load_partnet(folder)
    for mutate, _ in MUTATIONS.values():
        mutate(folder, sample)
    for path in folder.rglob("*.txt"):
        path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes().replace(b"\n", b" \r\n"))
    obj, notes = load_partnet_with_notes(folder)
    assert len(notes) == 2
    assert [(l.name, l.label, len(l.pieces)) for l in obj.links] == \
        [(l.name, l.label, len(l.pieces)) for l in clean.links]
    np.testing.assert_allclose(obj.bounds(), clean.bounds(), atol=1e-9)
    door = obj.joint_of(DOOR_OF[sample][0])
    np.testing.assert_allclose(door.axis, clean.joint_of(DOOR_OF[sample][0]).axis, atol=1e-9)
    assert not door.limited and {j.child for j in obj.movable_parts()} == {j.child for j in clean.movable_parts()}
