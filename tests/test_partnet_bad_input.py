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
    mesh = _mesh_of(folder, "door")
    mesh.unlink()
    _error(folder, str(mesh), "link 'door'", "not found")


def test_unreadable_mesh(folder):
    mesh = _mesh_of(folder, "door")
    mesh.write_bytes(bytes(range(256)) * 8)
    _error(folder, str(mesh), "link 'door'", "binary data")


def test_mesh_with_a_broken_line(folder):
    mesh = _mesh_of(folder, "drawer")
    mesh.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 three\n")
    _error(folder, str(mesh), "link 'drawer'", "line 4")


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


def test_joint_limits_reversed(folder):
    _edit_joint(folder, "drawer_slide", lambda joint: joint.find("limit").set("lower", "0.5"))
    _error(folder, "mobility.urdf", "joint 'drawer_slide' <limit>", "lower 0.5 exceeds upper")


def test_joint_to_an_undefined_link(folder):
    _edit_joint(folder, "door_hinge", lambda joint: joint.find("parent").set("link", "ghost"))
    _error(folder, "mobility.urdf", "joint 'door_hinge'", "link 'ghost' is not defined")


def test_two_roots(folder):
    tree = _urdf(folder)
    ET.SubElement(tree.getroot(), "link", name="stray")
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


def test_missing_semantics(folder):
    (folder / "semantics.txt").unlink()
    _error(folder, str(folder / "semantics.txt"), "file not found")


def test_short_semantics_line(folder):
    (folder / "semantics.txt").write_text("body heavy body\ndoor hinge\n")
    _error(folder, str(folder / "semantics.txt"), "line 2", "expected 'link_name joint_kind label'")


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
