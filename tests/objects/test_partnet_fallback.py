"""semantics.txt naming links the URDF does not have: a warning, and the movable parts recovered from the joints
(partnet_fallback.py): large links on joints with a real range become doors / drawers, knobs and wheels do not."""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

from gamma_jax.objects.partnet import load_partnet, load_partnet_with_notes
from gamma_jax.objects.partnet_fallback import MissingSemanticLinksWarning
from gamma_jax.objects.partnet_writer import write_partnet
from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece, pose_from
from gamma_jax.types import JointType


def _box(size, centre) -> Piece:
    return Piece("box", pose_from(None, centre), size=tuple(size), name="box")


def _fridge() -> ArticulatedObject:
    """A 0.6 x 0.6 x 1.6 body; a door on a vertical hinge; a drawer; a small knob turning 3 deg; a small wheel on
    a continuous joint; a large panel turning only 3 deg (no real range)."""
    body = Link("body", np.eye(4), (_box((0.6, 0.6, 1.6), (0, 0, 0.8)),), "body")
    door = Link("door_frame", np.eye(4), (_box((0.03, 0.6, 1.0), (-0.315, 0, 1.1)),), "door")
    drawer = Link("crisper", np.eye(4), (_box((0.5, 0.55, 0.4), (-0.05, 0, 0.3)),), "drawer")
    knob = Link("knob", np.eye(4), (_box((0.02, 0.04, 0.04), (-0.34, 0.2, 1.1)),), "knob")
    wheel = Link("wheel", np.eye(4), (_box((0.06, 0.02, 0.06), (0.2, 0.31, 0.03)),), "wheel")
    vent = Link("vent", np.eye(4), (_box((0.02, 0.6, 0.5), (-0.31, 0, 0.25)),), "vent")
    joints = (
        Joint("door_hinge", "revolute", "body", "door_frame", np.array([0, 0, 1.0]), np.array([-0.33, -0.3, 0.6]),
              0.0, math.radians(100)),
        Joint("crisper_slide", "prismatic", "body", "crisper", np.array([-1.0, 0, 0]), np.zeros(3), 0.0, 0.35),
        Joint("knob_turn", "revolute", "door_frame", "knob", np.array([-1.0, 0, 0]), np.array([-0.34, 0.2, 1.1]),
              0.0, math.radians(3)),
        Joint("wheel_spin", "revolute", "body", "wheel", np.array([0, 1.0, 0]), np.array([0.2, 0.31, 0.03]),
              None, None),
        Joint("vent_tilt", "revolute", "body", "vent", np.array([0, 1.0, 0]), np.array([-0.32, 0, 0.5]),
              0.0, math.radians(3)))
    return ArticulatedObject("fridge", "refrigerator", (body, door, drawer, knob, wheel, vent), joints)


@pytest.fixture
def mismatched(tmp_path: Path) -> Path:
    """The fridge written by partnet_writer, then a semantics.txt that names the door and drawer by other names."""
    folder = write_partnet(_fridge(), tmp_path / "fridge")
    (folder / "semantics.txt").write_text("body heavy refrigerator_body\nlink_0 hinge door\nlink_1 slider drawer\n",
                                          encoding="utf-8")
    (folder / "mobility_v2.json").unlink()  # its labels would name the links correctly
    return folder


def test_missing_links_warn_and_the_parts_come_from_the_joints(mismatched):
    with pytest.warns(MissingSemanticLinksWarning) as record:
        obj, notes = load_partnet_with_notes(mismatched)
    message = str(record[0].message)
    for fragment in (str(mismatched), str(mismatched / "semantics.txt"), "'link_0'", "'link_1'"):
        assert fragment in message, (fragment, message)
    parts = {j.child: j for j in obj.movable_parts()}
    assert set(parts) == {"door_frame", "crisper"}
    assert parts["door_frame"].type == JointType.REVOLUTE and obj.link("door_frame").label == "door"
    assert parts["crisper"].type == JointType.PRISMATIC and obj.link("crisper").label == "drawer"
    assert np.allclose(parts["door_frame"].axis, [0, 0, 1]) and np.allclose(parts["crisper"].axis, [-1, 0, 0])
    assert parts["door_frame"].upper == pytest.approx(math.radians(100))
    assert any("taken as a 'door' part" in note for note in notes)


def test_small_tiny_range_and_unlimited_links_stay_static(mismatched):
    with pytest.warns(MissingSemanticLinksWarning):
        obj = load_partnet(mismatched)
    # the knob (small, 3 deg), the wheel (small, continuous) and the vent (large but 3 deg) keep their joints
    assert {j.child for j in obj.joints} >= {"knob", "wheel", "vent"}
    for name in ("knob", "wheel", "vent"):
        assert obj.link(name).label == "body", name


def test_labelled_links_keep_their_labels(tmp_path):
    """Only links no label file labels are relabelled: a listed knob stays a knob even if it were large."""
    folder = write_partnet(_fridge(), tmp_path / "fridge")
    text = (folder / "semantics.txt").read_text(encoding="utf-8")
    (folder / "semantics.txt").write_text(text.replace("crisper slider drawer", "crisper slider shelf")
                                          + "ghost hinge door\n", encoding="utf-8")
    (folder / "mobility_v2.json").unlink()
    with pytest.warns(MissingSemanticLinksWarning, match="'ghost'"):
        obj = load_partnet(folder)
    assert obj.link("crisper").label == "shelf"
    assert {j.child for j in obj.movable_parts()} == {"door_frame"}


def test_matching_semantics_give_no_warning(tmp_path):
    folder = write_partnet(_fridge(), tmp_path / "fridge")
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        obj = load_partnet(folder)
    assert {j.child for j in obj.movable_parts()} == {"door_frame", "crisper"}


@pytest.mark.parametrize("name, parts", [("7236", {"link_0": ("door", JointType.REVOLUTE)}),
                                         ("46236", {"link_0": ("rotation_door", JointType.REVOLUTE),
                                                    "link_1": ("drawer", JointType.PRISMATIC)})])
def test_shared_real_objects_load_unchanged(shared_samples, name, parts):
    with warnings.catch_warnings():
        warnings.simplefilter("error", MissingSemanticLinksWarning)
        obj = load_partnet(shared_samples / name)
    assert {j.child: (obj.link(j.child).label, j.type) for j in obj.movable_parts()} == parts
