"""Joints whose range excludes 0 (a PartNet bottle's lid on [0.2, 1.0] rad, a drawer on [0.05, 0.3]): the reader
keeps the range, the converted model starts at the nearer limit (MJCF `ref`, so qpos0 is inside the range) with the
part placed there, and simulation, state sampling and "fraction of range" states stay inside the range."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.partnet import load_partnet_with_notes
from gamma_jax.objects.partnet_writer import write_partnet
from gamma_jax.objects.plot import joint_configuration
from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece, pose_from
from gamma_jax.sim.scene import build_scene, check_states, sample_states
from gamma_jax.types import JointType


def _box(centre, size, name) -> Piece:
    return Piece("box", pose_from(translation=centre), size=tuple(size), name=name)


def _bottle(kind: str, lower: float, upper: float) -> ArticulatedObject:
    """A 0.2 x 0.2 x 0.6 body; a lid on top hinged at its -X edge (revolute, axis -y: opens upward) or lifted along +z
    (prismatic) over [lower, upper]; a knob on the lid, spinning without limits (a joint nested under the lid)."""
    body = Link("body", np.eye(4), (_box((0, 0, 0.3), (0.2, 0.2, 0.6), "shell"),), label="body")
    lid = Link("lid", np.eye(4), (_box((0, 0, 0.62), (0.2, 0.2, 0.04), "cap"),), label="lid")
    knob = Link("knob", np.eye(4), (_box((0.05, 0, 0.66), (0.04, 0.04, 0.04), "grip"),), label="knob")
    if kind == "revolute":
        hinge = Joint("lid_joint", "revolute", "body", "lid", np.array([0, -1.0, 0]), np.array([-0.1, 0, 0.6]),
                      lower, upper)
    else:
        hinge = Joint("lid_joint", "prismatic", "body", "lid", np.array([0, 0, 1.0]), np.array([0, 0, 0.6]),
                      lower, upper)
    spin = Joint("knob_joint", "revolute", "lid", "knob", np.array([0, 0, 1.0]), np.array([0.05, 0, 0.64]),
                 None, None)
    return ArticulatedObject("bottle", "bottle", (body, lid, knob), (hinge, spin))


def _motion(joint: Joint, value: float) -> np.ndarray:
    """The child's world motion from rest at `value` (Rodrigues; independent of Joint.motion)."""
    axis = np.asarray(joint.axis, float) / np.linalg.norm(joint.axis)
    out = np.eye(4)
    if joint.type == JointType.PRISMATIC:
        out[:3, 3] = value * axis
        return out
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    out[:3, :3] = np.eye(3) + math.sin(value) * k + (1 - math.cos(value)) * k @ k
    out[:3, 3] = joint.origin - out[:3, :3] @ joint.origin
    return out


def _geom_centres(model: mujoco.MjModel, qpos: np.ndarray) -> dict[str, np.ndarray]:
    data = mujoco.MjData(model)
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    return {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g): data.geom_xpos[g].copy()
            for g in range(model.ngeom)}


def _expected_centres(obj: ArticulatedObject, lid_value: float) -> dict[str, np.ndarray]:
    """Box centres (geom f"{link}__g0") with the lid (and the knob riding on it) at `lid_value`, knob spin 0."""
    moved = _motion(obj.joint_of("lid"), lid_value)
    out = {}
    for link in obj.links:
        world = link.pose @ link.pieces[0].pose
        out[f"{link.name}__g0"] = (world if link.name == "body" else moved @ world)[:3, 3]
    return out


def _convert_partnet(obj: ArticulatedObject, tmp_path):
    folder = write_partnet(obj, tmp_path / "bottle")
    read, notes = load_partnet_with_notes(folder)
    result = convert(read, tmp_path / "mjcf", cache_dir=tmp_path / "cache")
    model = mujoco.MjModel.from_xml_path(str(result.xml_path))
    return read, notes, result, model


@pytest.mark.parametrize("kind,lower,upper", [("revolute", 0.2, 1.0), ("prismatic", 0.05, 0.3)])
def test_partnet_range_excluding_zero_starts_at_its_lower_limit(tmp_path, kind, lower, upper):
    read, notes, result, model = _convert_partnet(_bottle(kind, lower, upper), tmp_path)
    lid = read.joint_of("lid")
    assert (lid.type, lid.lower, lid.upper) == (JointType.parse(kind), pytest.approx(lower), pytest.approx(upper))
    assert any("excludes the rest pose 0" in n and "'lid_joint'" in n for n in notes)
    assert read.movable_parts() == (lid,)

    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "lid_joint")
    adr = model.jnt_qposadr[jid]
    assert model.jnt_limited[jid] == 1
    np.testing.assert_allclose(model.jnt_range[jid], [lower, upper], atol=1e-6)
    assert lower - 1e-9 <= model.qpos0[adr] <= upper + 1e-9
    assert model.qpos0[adr] == pytest.approx(lower, abs=1e-6)
    knob = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "knob_joint")
    assert model.jnt_limited[knob] == 0 and model.qpos0[model.jnt_qposadr[knob]] == 0.0
    range_read_back = {p["joint"]: p["range"] for p in result.summary()["movable_parts"]}
    np.testing.assert_allclose(range_read_back["lid_joint"], [lower, upper], atol=1e-6)

    # A joint value means what it means in the ArticulatedObject: the lid at qpos0 sits at its lower limit (the
    # knob riding along), at `upper` where the object puts it opened.
    for value in (lower, upper):
        qpos = model.qpos0.copy()
        qpos[adr] = value
        got, expected = _geom_centres(model, qpos), _expected_centres(read, value)
        for name, centre in expected.items():
            np.testing.assert_allclose(got[name], centre, atol=1e-5, err_msg=f"{name} at {value}")


def test_partnet_range_below_zero_is_flipped_and_starts_inside_it(tmp_path):
    """[-1.0, -0.2] in the URDF: the reader flips axis and range to [0.2, 1.0], the model starts at 0.2."""
    original = _bottle("revolute", -1.0, -0.2)
    read, notes, _, model = _convert_partnet(original, tmp_path)
    lid = read.joint_of("lid")
    assert (lid.lower, lid.upper) == (pytest.approx(0.2), pytest.approx(1.0))
    np.testing.assert_allclose(lid.axis, -original.joint_of("lid").axis, atol=1e-9)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "lid_joint")
    np.testing.assert_allclose(model.jnt_range[jid], [0.2, 1.0], atol=1e-6)
    assert model.qpos0[model.jnt_qposadr[jid]] == pytest.approx(0.2, abs=1e-6)
    got, expected = _geom_centres(model, model.qpos0), _expected_centres(read, 0.2)
    for name, centre in expected.items():
        np.testing.assert_allclose(got[name], centre, atol=1e-5, err_msg=name)


def test_negative_range_converted_directly_starts_at_its_upper_limit(tmp_path):
    obj = _bottle("revolute", -1.0, -0.2)
    assert obj.joint_of("lid").start_value == -0.2 and obj.joint_of("knob").start_value == 0.0
    model = convert(obj, tmp_path, cache_dir=tmp_path / "cache").model
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "lid_joint")
    np.testing.assert_allclose(model.jnt_range[jid], [-1.0, -0.2], atol=1e-6)
    assert model.qpos0[model.jnt_qposadr[jid]] == pytest.approx(-0.2, abs=1e-6)
    got, expected = _geom_centres(model, model.qpos0), _expected_centres(obj, -0.2)
    for name, centre in expected.items():
        np.testing.assert_allclose(got[name], centre, atol=1e-5, err_msg=name)


def test_joint_in_range_keeps_ref_zero():
    joint = Joint("j", "revolute", "a", "b", np.array([0, 0, 1.0]), np.zeros(3), -0.5, 1.0)
    assert joint.start_value == 0.0
    np.testing.assert_array_equal(joint.motion(joint.start_value), np.eye(4))


def test_states_from_a_range_excluding_zero_stay_inside_it(tmp_path):
    """Simulation from qpos0, uniform state sampling, and 'fraction of range' states all stay in [0.2, 1.0]."""
    _, _, result, model = _convert_partnet(_bottle("revolute", 0.2, 1.0), tmp_path)
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "lid_joint")
    adr = model.jnt_qposadr[jid]

    data = mujoco.MjData(model)
    values = []
    for _ in range(300):
        mujoco.mj_step(model, data)
        values.append(data.qpos[adr])
    assert 0.2 - 2e-2 <= min(values) and max(values) <= 1.0 + 2e-2 and np.isfinite(values).all()

    assert joint_configuration(model, 0.0)[adr] == pytest.approx(0.2, abs=1e-6)
    assert joint_configuration(model, 1.0)[adr] == pytest.approx(1.0, abs=1e-6)
    assert joint_configuration(model, 0.5)[adr] == pytest.approx(0.6, abs=1e-6)

    import jax

    scene = build_scene(result.xml_path)
    assert scene.part_links == ("lid",)
    scene_adr = scene.model.jnt_qposadr[scene.part_joints[0]]
    assert scene.model.qpos0[scene_adr] == pytest.approx(0.2, abs=1e-6)
    states = np.asarray(sample_states(jax.random.PRNGKey(0), scene, 64))
    assert (states[:, scene_adr] >= 0.2 - 1e-6).all() and (states[:, scene_adr] <= 1.0 + 1e-6).all()
    assert states[:, scene_adr].max() - states[:, scene_adr].min() > 0.5
    check_states(scene, states)
    check_states(scene, scene.model.qpos0)
