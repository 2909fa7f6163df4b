"""Broken PartNet-Mobility folders: each corruption of a good fixture gives one ObjectFormatError naming the file
and the element (or, for a recoverable problem, a note), never a library traceback."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from gamma_jax.objects.partnet import ObjectFormatError, load_partnet, load_partnet_with_notes
from gamma_jax.objects.partnet_writer import write_partnet
from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece, pose_from
from gamma_jax.types import JointType


def _tetra(offset) -> Piece:
    vertices = np.array([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0], [0, 0, 0.1]], float)
    faces = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    return Piece("mesh", pose_from(None, offset), vertices=vertices, faces=faces, name="tetra")


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    """A small good object: box + mesh body, mesh-only door, mesh + box drawer."""
    body = Link("body", np.eye(4), (Piece("box", np.eye(4), size=(0.4, 0.4, 0.4), name="shell"), _tetra((0, 0, 0.2))),
                label="body")
    door = Link("door", np.eye(4), (_tetra((-0.25, 0, 0)),), label="door")
    drawer = Link("drawer", np.eye(4), (_tetra((-0.25, 0.1, -0.1)), Piece("box", pose_from(None, (-0.1, 0, -0.1)),
                                                                           size=(0.2, 0.2, 0.1), name="tray")),
                  label="drawer")
    joints = (Joint("door_hinge", "revolute", "body", "door", np.array([0, 0, 1.0]), np.array([-0.2, -0.2, 0]),
                    0.0, 1.5),
              Joint("drawer_slide", "prismatic", "body", "drawer", np.array([-1.0, 0, 0]), np.zeros(3), 0.0, 0.2))
    return write_partnet(ArticulatedObject("fixture", "cabinet", (body, door, drawer), joints), tmp_path / "obj")


def _urdf(folder: Path) -> ET.ElementTree:
    return ET.parse(folder / "mobility.urdf")


def _mesh_of(folder: Path, link: str) -> Path:
    element = _urdf(folder).getroot().find(f"link[@name='{link}']/collision/geometry/mesh")
    return folder / element.get("filename")


def _edit_joint(folder: Path, joint: str, edit) -> None:
    tree = _urdf(folder)
    edit(tree.getroot().find(f"joint[@name='{joint}']"))
    tree.write(folder / "mobility.urdf", encoding="utf-8", xml_declaration=True)


def _error(folder: Path, *fragments: str) -> ObjectFormatError:
    """Load, expect exactly one ObjectFormatError mentioning every fragment, with no chained library error."""
    with pytest.raises(ObjectFormatError) as info:
        load_partnet(folder)
    message = str(info.value)
    for fragment in fragments:
        assert fragment in message, (fragment, message)
    assert info.value.__cause__ is None and (info.value.__context__ is None or info.value.__suppress_context__)
    return info.value


def test_the_fixture_itself_loads_cleanly(folder):
    obj, notes = load_partnet_with_notes(folder)
    assert notes == () and len(obj.movable_parts()) == 2


def test_missing_mesh(folder):
    """A missing mesh beside other geometry is skipped (test_partnet_messy); a door left without any is an error."""
    mesh = _mesh_of(folder, "door")
    mesh.unlink()
    _error(folder, str(mesh), "link 'door'", "not found", "(labelled 'door', a part GAMMA evaluates) has no other")


def test_door_without_any_geometry(folder):
    tree = _urdf(folder)
    door = tree.getroot().find("link[@name='door']")
    for element in list(door):
        door.remove(element)
    tree.write(folder / "mobility.urdf")
    _error(folder, "mobility.urdf", "link 'door' (labelled 'door', a part GAMMA evaluates) has no geometry")


def test_unreadable_mesh(folder):
    mesh = _mesh_of(folder, "door")
    mesh.write_bytes(bytes(range(256)) * 8)
    _error(folder, str(mesh), "link 'door'", "binary data")


@pytest.mark.parametrize("text,message", [("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 three\n", "line 4: face corner"),
                                          ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 2 9\n", "line 5: face index 9"),
                                          ("v 0 0 0\nv nan 0 0\nv 0 1 0\nf 1 2 3\n", "line 2: vertex coordinate")])
def test_mesh_with_a_broken_line(folder, text, message):
    mesh = _mesh_of(folder, "drawer")
    mesh.write_text(text)
    _error(folder, str(mesh), "link 'drawer'", message)


def test_malformed_xml(folder):
    urdf = folder / "mobility.urdf"
    urdf.write_text(urdf.read_text().replace("</robot>", "</robto>"))
    error = _error(folder, str(urdf), "malformed XML at line")
    assert f"line {len(urdf.read_text().splitlines())}" in str(error)


@pytest.mark.parametrize("axis,message", [("0 0 0", "axis is zero"), ("nan 0 1", "axis is not finite"),
                                          ("0 1", "expected 3 numbers")])
def test_bad_joint_axis(folder, axis, message):
    _edit_joint(folder, "door_hinge", lambda joint: joint.find("axis").set("xyz", axis))
    _error(folder, "mobility.urdf", "joint 'door_hinge'", message)


@pytest.mark.parametrize("kind,message", [("floating", "unsupported joint type 'floating'"),
                                          ("planar", "unsupported joint type 'planar'"),
                                          ("banana", "unknown joint type 'banana'")])
def test_unknown_or_unsupported_joint_type(folder, kind, message):
    _edit_joint(folder, "drawer_slide", lambda joint: joint.set("type", kind))
    _error(folder, "mobility.urdf", "joint 'drawer_slide'", message)


def test_joint_limits_in_the_wrong_order_are_swapped_with_a_note(folder):
    _edit_joint(folder, "drawer_slide", lambda joint: joint.find("limit").set("lower", "0.5"))
    obj, notes = load_partnet_with_notes(folder)
    assert (obj.joint_of("drawer").lower, obj.joint_of("drawer").upper) == (pytest.approx(0.2), 0.5)
    assert len(notes) == 2 and "joint 'drawer_slide' <limit>: lower 0.5 exceeds upper 0.2, swapped" in notes[0]
    assert "excludes the rest pose 0" in notes[1]


def test_joint_limit_that_is_not_a_number(folder):
    _edit_joint(folder, "drawer_slide", lambda joint: joint.find("limit").set("upper", "-z0.008"))  # seen in 3763
    _error(folder, "mobility.urdf", "joint 'drawer_slide' <limit upper>", "'-z0.008' is not a list of numbers")
    _edit_joint(folder, "drawer_slide", lambda joint: joint.find("limit").set("upper", "nan"))
    _error(folder, "mobility.urdf", "joint 'drawer_slide' <limit>", "must be numbers")


def test_joint_to_an_undefined_link(folder):
    _edit_joint(folder, "door_hinge", lambda joint: joint.find("parent").set("link", "ghost"))
    _error(folder, "mobility.urdf", "joint 'door_hinge'", "link 'ghost' is not defined")


def test_a_link_with_two_parent_joints(folder):
    tree = _urdf(folder)
    tree.getroot().append(ET.fromstring('<joint name="again" type="fixed"><parent link="body"/><child link="door"/>'
                                        "</joint>"))
    tree.write(folder / "mobility.urdf")
    _error(folder, "mobility.urdf", "joint 'again': link 'door' already has parent joint 'door_hinge'")


@pytest.mark.parametrize("parent", ["door", "drawer"])
def test_a_cycle(folder, parent):
    _edit_joint(folder, "door_hinge", lambda joint: joint.find("parent").set("link", parent))
    if parent == "drawer":
        _edit_joint(folder, "drawer_slide", lambda joint: joint.find("parent").set("link", "door"))
    _error(folder, "mobility.urdf", "not connected to the root (cycle)", "'door'")


def test_two_roots(folder):
    """A second root with geometry is ambiguous (an empty stray link is dropped, see test_partnet_messy)."""
    tree = _urdf(folder)
    stray = ET.SubElement(tree.getroot(), "link", name="stray")
    stray.append(ET.fromstring('<visual><geometry><box size="1 1 1"/></geometry></visual>'))
    tree.write(folder / "mobility.urdf")
    _error(folder, "mobility.urdf", "one root link", "'stray'")


@pytest.mark.parametrize("outside", ["../outside.obj", "textured_objs/../../outside.obj", "ABSOLUTE"])
def test_mesh_path_escaping_the_folder(folder, outside):
    target = folder.parent / "outside.obj"
    target.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")  # exists: the path itself must be refused
    outside = str(target) if outside == "ABSOLUTE" else outside
    tree = _urdf(folder)
    for mesh in tree.getroot().iter("mesh"):
        if mesh.get("filename") == _mesh_of(folder, "door").relative_to(folder).as_posix():
            mesh.set("filename", outside)
    tree.write(folder / "mobility.urdf")
    _error(folder, "mobility.urdf", "link 'door'", repr(outside), "outside the object folder")


def test_uri_schemes_other_than_file_and_package(folder):
    tree = _urdf(folder)
    for mesh in tree.getroot().iter("mesh"):
        if mesh.get("filename") == _mesh_of(folder, "door").relative_to(folder).as_posix():
            mesh.set("filename", "http://example.com/door.obj")
    tree.write(folder / "mobility.urdf")
    _error(folder, "mobility.urdf", "link 'door'", "'http://example.com/door.obj': URI schemes are not supported")


@pytest.mark.parametrize("declaration", ['<!DOCTYPE robot [<!ENTITY big "xxxxxxxx">]>', '<!ENTITY big "x">'])
def test_xml_entity_declaration(folder, declaration):
    urdf = folder / "mobility.urdf"
    lines = urdf.read_text().splitlines()
    urdf.write_text("\n".join([lines[0], declaration] + lines[1:]))
    _error(folder, str(urdf), "line 2", "declarations are not accepted")


def test_empty_mesh_as_the_only_geometry_is_an_error(folder):
    mesh = _mesh_of(folder, "door")
    mesh.write_text("# nothing here\nmtllib gone.mtl\no empty\n")
    _error(folder, str(mesh), "link 'door'", "no faces", "no other geometry")


def test_empty_mesh_beside_other_geometry_is_a_note(folder):
    mesh = _mesh_of(folder, "drawer")
    mesh.write_text("v 0 0 0\nv 1 0 0\n")
    obj, notes = load_partnet_with_notes(folder)
    assert [p.name for p in obj.link("drawer").pieces] == ["tray"]
    assert len(notes) == 1 and str(mesh) in notes[0] and "link 'drawer'" in notes[0] and "skipped" in notes[0]


def test_missing_mobility_urdf(folder):
    (folder / "mobility.urdf").unlink()
    _error(folder, str(folder / "mobility.urdf"), "file not found")


def test_missing_folder(tmp_path):
    _error(tmp_path / "nowhere", str(tmp_path / "nowhere"), "not a folder")


def test_missing_semantics_and_mobility_json(folder):
    """Without semantics.txt the labels come from mobility_v2.json (test_partnet_messy); without both, an error."""
    (folder / "semantics.txt").unlink()
    (folder / "mobility_v2.json").unlink()
    _error(folder, str(folder / "semantics.txt"), "file not found", "no mobility_v2.json")


def test_short_semantics_line_is_ignored_and_the_label_taken_from_mobility_json(folder):
    (folder / "semantics.txt").write_text("body heavy body\ndoor hinge\ndrawer slider drawer\n")
    obj, notes = load_partnet_with_notes(folder)
    assert obj.link("door").label == "door" and len(obj.movable_parts()) == 2
    assert len(notes) == 2
    assert "semantics.txt: line 2: expected 'link_name joint_kind label', got 'door hinge', ignored" in notes[0]
    assert "link 'door' not listed, label 'door' from mobility_v2.json" in notes[1]


def test_malformed_meta_json(folder):
    (folder / "meta.json").write_text('{"anno_id": "1",\n "model_cat": }')
    _error(folder, str(folder / "meta.json"), "malformed JSON at line 2")


@pytest.mark.parametrize("shape,message", [('<box size="0.1 -0.2 0.1"/>', "sizes must be positive"),
                                           ('<capsule radius="0.1" length="0.2"/>', "unsupported geometry <capsule>"),
                                           ('<mesh/>', "<mesh>: no filename")])
def test_bad_primitive(folder, shape, message):
    tree = _urdf(folder)
    geometry = tree.getroot().find("link[@name='drawer']/collision[2]/geometry")
    geometry.remove(geometry[0])
    geometry.append(ET.fromstring(shape))
    tree.write(folder / "mobility.urdf")
    _error(folder, "mobility.urdf", "link 'drawer' <collision>", message)


def test_joint_type_names_are_parsed_and_a_bad_one_names_the_joint():
    hinge = Joint("hinge", "continuous", "body", "door", np.array([0, 0, 1.0]), np.zeros(3))
    assert hinge.type is JointType.REVOLUTE and hinge.type.label == "revolute"
    assert Joint("slide", 2, "body", "drawer", np.array([1.0, 0, 0]), np.zeros(3)).type is JointType.PRISMATIC
    with pytest.raises(ValueError, match="joint 'slide'.*'screw'"):
        Joint("slide", "screw", "body", "drawer", np.array([1.0, 0, 0]), np.zeros(3))
