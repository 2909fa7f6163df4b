"""The procedural generator's variety levels: level 0 is the original generator (pinned by content digests of two
seeds a category), level 1 adds horizontally hinged doors (cabinet flip-up / drop-down flaps, microwave-category
ovens) and unequal drawer stacks to the training categories only; every new variant compiles in MuJoCo, its joint
moves the part the way its label says, and the labels survive the PartNet-Mobility writer and loader."""

from __future__ import annotations

import hashlib
import math

import mujoco
import numpy as np
import pytest

from gamma_jax.configs import get
from gamma_jax.data.splits import split_objects, split_record
from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.partnet import load_partnet
from gamma_jax.objects.partnet_writer import write_partnet
from gamma_jax.objects.procedural import CATEGORIES, generate, generate_folders
from gamma_jax.objects.procedural.checks import worst_collision
from gamma_jax.objects.types import TRAINING_CATEGORIES, UNSEEN_CATEGORIES
from gamma_jax.types import JointType

# object_digest of generate(category, seed) for seeds 0 and 1, taken before variety levels existed (the same
# objects' converted MJCF files were also compared byte for byte then).
LEVEL_0_DIGESTS = {
    "cabinet": ("64f701dffc5d97aa", "ed66381a9c6ae84e"), "door": ("6987601a0eaffb6a", "6646303da90370f1"),
    "microwave": ("a54e8a25f28e0ae8", "f5d5dbcd348cbb3f"), "refrigerator": ("fb578c85cfb25dbd", "120f084cdcb97173"),
    "safe": ("e87d1d900bb04164", "a1919d3a0c4f4676"), "washing_machine": ("261eddc3015218af", "5e5214f42b580fb5"),
    "table": ("386fcd20052888ce", "bc708fb5effcede2"),
}
SEARCH = range(40)


def object_digest(obj) -> str:
    """Hash of every name, label, pose, size, colour, mesh vertex (sorted, to 1e-9) and joint of an object."""
    h = hashlib.sha256()

    def add(x):
        h.update(np.round(np.asarray(x, np.float64), 9).tobytes())

    h.update(obj.name.encode())
    for link in obj.links:
        h.update(link.name.encode() + link.label.encode())
        add(link.pose)
        for p in link.pieces:
            h.update(p.kind.encode() + p.name.encode())
            add(p.pose), add(p.size), add(p.rgba)
            if p.vertices is not None:
                add(np.array(sorted(map(tuple, np.round(p.vertices, 9)))))
    for j in obj.joints:
        h.update(j.name.encode() + j.type.label.encode() + j.parent.encode() + j.child.encode())
        add(j.axis), add(j.origin)
        add([np.nan if v is None else v for v in (j.lower, j.upper, j.damping, j.friction)])
    return h.hexdigest()[:16]


def flaps(obj):
    """(joint, hinge) of every horizontally hinged door: hinge 'top' when the axis lies above the door's centre."""
    out = []
    for joint in obj.movable_parts():
        if joint.type == JointType.REVOLUTE and abs(joint.axis[2]) < 1e-9:
            link = obj.link(joint.child)
            centre = np.concatenate([p.world_vertices(link.pose) for p in link.pieces]).mean(axis=0)
            out.append((joint, "top" if joint.origin[2] > centre[2] else "bottom"))
    return out


def find(category: str, predicate):
    """The first variety-1 object of `category` over SEARCH seeds that satisfies `predicate`."""
    for seed in SEARCH:
        obj = generate(category, seed, 1)
        if predicate(obj):
            return obj
    pytest.fail(f"no {category} seed in {SEARCH} has the variant")


def _is_oven(obj) -> bool:
    return obj.category == "microwave" and any(hinge == "bottom" for _, hinge in flaps(obj))


VARIANTS = {
    "cabinet flip-up": ("cabinet", lambda o: any(h == "top" for _, h in flaps(o)), "top"),
    "cabinet drop-down": ("cabinet", lambda o: any(h == "bottom" for _, h in flaps(o)), "bottom"),
    "oven, controls above": ("microwave", lambda o: _is_oven(o) and any(p.name == "cavity_roof"
                                                                       for p in o.root.pieces), "bottom"),
    "oven, controls beside": ("microwave", lambda o: _is_oven(o) and any(p.name == "divider"
                                                                        for p in o.root.pieces), "bottom"),
}


@pytest.mark.parametrize("category", CATEGORIES)
def test_level_0_is_the_original_generator(category):
    for seed, digest in zip((0, 1), LEVEL_0_DIGESTS[category]):
        assert object_digest(generate(category, seed)) == digest
        assert object_digest(generate(category, seed, 0)) == digest


@pytest.mark.parametrize("category", UNSEEN_CATEGORIES)
def test_unseen_categories_have_no_variants(category, tmp_path):
    with pytest.raises(ValueError, match="unseen"):
        generate(category, 0, 1)
    with pytest.raises(ValueError, match="unseen"):
        generate_folders(category, 1, 0, tmp_path, variety=1)
    with pytest.raises(ValueError, match="variety must be"):
        generate("cabinet", 0, 7)


def test_object_variety_reaches_training_categories_only():
    plain = get("data", "smoke")
    varied = get("data", "smoke", {"object_variety": 1})
    for split in ("train", "validation", "unseen-instances", "unseen-categories"):
        for a, b in zip(split_objects(plain, split), split_objects(varied, split)):
            assert (a.category, a.seed, a.variety) == (b.category, b.seed, 0)
            if b.category in TRAINING_CATEGORIES:
                assert b.variety == 1 and b.name == a.name + "_v1"
            else:
                assert b.variety == 0 and b.name == a.name
    assert all("variety" not in o for objects in split_record(plain).values() for o in objects)
    with pytest.raises(ValueError, match="object_variety"):
        get("data", "smoke", {"object_variety": 2})


def _geom_points(model, data, body: int) -> np.ndarray:
    """World AABB corners of every geom of a body (what moved, as MuJoCo sees it)."""
    points = []
    for g in np.flatnonzero(model.geom_bodyid == body):
        rot = data.geom_xmat[g].reshape(3, 3)
        centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        corners = np.array([[a, b, c] for a in (-1, 1) for b in (-1, 1) for c in (-1, 1)]) * half + centre
        points.append(corners @ rot.T + data.geom_xpos[g])
    return np.concatenate(points)


@pytest.mark.parametrize("variant", VARIANTS)
def test_variant_compiles_and_its_hinge_moves_the_door_as_labelled(variant, tmp_path):
    category, predicate, hinge = VARIANTS[variant]
    obj = find(category, predicate)
    joint = next(j for j, h in flaps(obj) if h == hinge)
    model = convert(obj, tmp_path / obj.name, workers=1).model
    data = mujoco.MjData(model)
    j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, joint.name)
    assert model.jnt_type[j] == mujoco.mjtJoint.mjJNT_HINGE and model.jnt_limited[j]
    assert 75 <= math.degrees(model.jnt_range[j][1]) <= 90 + 1e-9
    mujoco.mj_forward(model, data)
    axis = data.xaxis[j]
    assert abs(axis[2]) < 1e-9 and abs(abs(axis[1]) - 1) < 1e-9  # horizontal, along the front (Y)
    body = model.jnt_bodyid[j]
    closed = _geom_points(model, data, body)
    data.qpos[model.jnt_qposadr[j]] = math.radians(60)
    mujoco.mj_forward(model, data)
    opened = _geom_points(model, data, body)
    front = closed[:, 0].min()
    assert opened[:, 0].min() < front - 0.2 * (closed[:, 2].max() - closed[:, 2].min())  # swings out toward -X
    if hinge == "bottom":  # the door front rotates outward-down: its top edge comes down
        assert opened[:, 2].max() < closed[:, 2].max() - 0.05
    else:  # a flip-up door rises: its bottom edge goes up
        assert opened[:, 2].min() > closed[:, 2].min() + 0.05
    depth, where = worst_collision(obj, joint)
    assert depth <= 1e-3, f"{obj.name}: {where} overlaps by {depth * 1000:.1f} mm"


@pytest.mark.parametrize("variant", VARIANTS)
def test_variant_labels_round_trip_through_partnet_folders(variant, tmp_path):
    category, predicate, _ = VARIANTS[variant]
    obj = find(category, predicate)
    loaded = load_partnet(write_partnet(obj, tmp_path / obj.name))
    before = {j.child: j for j in obj.movable_parts()}
    after = {j.child: j for j in loaded.movable_parts()}
    assert set(after) == set(before)
    for name, joint in before.items():
        assert after[name].type == joint.type and loaded.link(name).label == obj.link(name).label
        np.testing.assert_allclose(after[name].axis, joint.axis, atol=1e-9)
        assert after[name].upper == pytest.approx(joint.upper)
    assert sorted(h for _, h in flaps(loaded)) == sorted(h for _, h in flaps(obj))


def test_unequal_drawer_stacks_and_static_oven_clutter():
    """Level 1 makes drawer columns with a deep drawer at least twice a shallow one's height; an oven's dials are
    continuous knob links and its rack is body geometry (static for labels)."""
    def unequal(obj):
        heights = {}
        for joint in obj.movable_parts():
            if joint.type == JointType.PRISMATIC:
                link = obj.link(joint.child)
                z = np.concatenate([p.world_vertices(link.pose) for p in link.pieces if p.name.startswith("panel")])
                heights.setdefault(round(float(joint.origin[1]), 3), []).append(float(np.ptp(z[:, 2])))
        return any(len(h) >= 3 and max(h) >= 2 * min(h) for h in heights.values())

    find("cabinet", unequal)
    oven = find("microwave", _is_oven)
    dials = [j for j in oven.joints if oven.link(j.child).label == "knob"]
    assert dials and all(j.lower is None for j in dials)
    assert {j.child for j in oven.movable_parts()} == {"door_0"}
    assert any(p.name.startswith("rack") for p in oven.root.pieces)


def test_flaps_never_collide_over_their_range():
    for category in ("cabinet", "microwave"):
        for seed in range(8):
            obj = generate(category, seed, 1)
            for joint, _ in flaps(obj):
                depth, where = worst_collision(obj, joint)
                assert depth <= 1e-3, f"{obj.name}: {where} overlaps by {depth * 1000:.1f} mm"


def test_shard_folders_rendered_before_the_field_existed_still_match():
    """A manifest written before DataConfig.object_variety existed reads as variety 0 (data/generate._filled)."""
    from gamma_jax.configs import to_dict
    from gamma_jax.data.generate import _filled

    config = get("data", "smoke")
    old = {k: v for k, v in to_dict(config).items() if k != "object_variety"}
    assert _filled(old) == to_dict(config)
    assert _filled(old) != to_dict(get("data", "smoke", {"object_variety": 1}))
