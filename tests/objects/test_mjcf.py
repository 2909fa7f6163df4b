"""ArticulatedObject -> MJCF: structure, joints read back from MuJoCo, physics of doors and drawers, hulls, cache,
bad input, and the real and procedural objects."""

from __future__ import annotations

import dataclasses
import json
import shutil
import warnings
from pathlib import Path

import mujoco
import numpy as np
import pytest

import coacd
from gamma_jax.objects.hull_cache import default_cache_dir
from gamma_jax.objects.mjcf import ConversionError, convert, geom_link, load_converted
from gamma_jax.objects.types import ALL_CATEGORIES, ArticulatedObject, Joint, Link, Piece, pose_from, rpy_matrix

mjx = pytest.importorskip("mujoco.mjx")


def l_mesh(scale=0.1):
    """An L-shaped closed slab (2 x 2 x 0.5 `scale`), 12 vertices: concave, CoACD takes ~0.3 s on it."""
    poly = np.array([(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)], float) * scale
    n = len(poly)
    v = np.concatenate([np.c_[poly, np.zeros(n)], np.c_[poly, np.full(n, 0.5 * scale)]])
    fan = [(0, i, i + 1) for i in range(1, n - 1)]
    faces = [(a, c, b) for a, b, c in fan] + [(a + n, b + n, c + n) for a, b, c in fan]
    for i in range(n):
        j = (i + 1) % n
        faces += [(i, j, j + n), (i, j + n, i + n)]
    return v, np.asarray(faces)


def box(centre, size, name=""):
    return Piece("box", pose_from(translation=centre), size=tuple(size), name=name)


def cabinet(extra_body_pieces=(), extra_door_pieces=()) -> ArticulatedObject:
    """A 0.4 x 0.6 x 0.8 m box cabinet facing -X: a revolute door (upper half) and a prismatic drawer (lower half).

    The door's hinge is its left edge (y = -0.3): axis +z opens it toward -X. The drawer slides along -X. The door
    touches the body's front edges at rest (self-contacts would exist without the excludes). The body is rotated
    15 degrees about z and lifted, so frames are not all identity.
    """
    rot = pose_from(rpy_matrix(0, 0, np.radians(15)), (0.1, -0.2, 0.0))
    body = Link("body", pose_from(translation=(0, 0, 0.4)), label="furniture_body", pieces=(
        box((0.19, 0, 0), (0.02, 0.6, 0.8), "back"), box((0, 0.29, 0), (0.4, 0.02, 0.8), "left"),
        box((0, -0.29, 0), (0.4, 0.02, 0.8), "right"), box((0, 0, 0.39), (0.4, 0.6, 0.02), "top"),
        box((0, 0, -0.39), (0.4, 0.6, 0.02), "bottom"), box((0, 0, 0.0), (0.4, 0.6, 0.02), "shelf"),
        Piece("cylinder", pose_from(translation=(0.1, 0, 0.44)), size=(0.03, 0.1), name="lamp"),
        Piece("sphere", pose_from(translation=(0.1, 0.2, 0.43)), size=(0.03,), name="ball"),
        *extra_body_pieces))
    door = Link("door", pose_from(translation=(-0.21, -0.3, 0.6)), label="door", pieces=(
        box((0, 0.3, 0), (0.02, 0.6, 0.4), "panel"), box((-0.03, 0.55, 0), (0.02, 0.02, 0.15), "handle"),
        *extra_door_pieces))
    drawer = Link("drawer", pose_from(translation=(-0.2, 0, 0.2)), label="drawer", pieces=(
        box((0, 0, 0), (0.02, 0.56, 0.36), "front"), box((0.18, 0, -0.17), (0.34, 0.5, 0.02), "floor"),
        box((-0.03, 0, 0.1), (0.02, 0.15, 0.02), "handle")))
    knob = Link("knob", pose_from(translation=(-0.22, 0.2, 0.9)), label="knob", pieces=(
        Piece("cylinder", pose_from(rpy_matrix(0, np.pi / 2, 0)), size=(0.02, 0.02), name="dial"),))
    joints = (
        Joint("door_hinge", "revolute", "body", "door", np.array([0, 0, 1.0]), np.array([-0.21, -0.3, 0.6]),
              0.0, 1.6, damping=0.5, friction=0.02),
        Joint("drawer_slide", "prismatic", "body", "drawer", np.array([-2.0, 0, 0]), np.array([-0.2, 0, 0.2]),
              0.0, 0.35, damping=2.0, friction=0.1),
        Joint("knob_spin", "revolute", "body", "knob", np.array([-1.0, 0, 0]), np.array([-0.22, 0.2, 0.9]),
              None, None),
    )
    obj = ArticulatedObject("test_cabinet", "cabinet", (body, door, drawer, knob), joints, source="test")
    return obj.transformed(rot)


@pytest.fixture(scope="module")
def converted(tmp_path_factory):
    out = tmp_path_factory.mktemp("cabinet")
    return cabinet(), convert(cabinet(), out, cache_dir=out / "cache")


def with_probe(xml_path, pos=(-0.5, 0.0, 0.5)) -> mujoco.MjModel:
    """The converted model plus a free box-and-sphere body: something the object's geoms must collide with."""
    spec = mujoco.MjSpec.from_file(str(xml_path))
    probe = spec.worldbody.add_body(name="probe", pos=list(pos))
    probe.add_freejoint()
    probe.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.02, 0.02, 0.02])
    probe.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.02, 0, 0], pos=[0, 0, 0.05])
    return spec.compile()


def put_model_cleanly(model):
    """mjx.put_model, failing on MJX's mesh warnings (coplanar faces of more than 20 corners)."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        mjx.put_model(model)
    assert not [w for w in caught if "Mesh" in str(w.message)], caught[0].message


def step(model, data, steps, body=None, force=None):
    for _ in range(steps):
        if body is not None:
            data.xfrc_applied[body, :3] = force
        mujoco.mj_step(model, data)
    mujoco.mj_forward(model, data)  # positions of the final qpos (mj_step leaves those of the step's start)


def test_model_compiles_reloads_and_passes_mjx(converted):
    obj, result = converted
    assert result.xml_path.name == "test_cabinet.xml" and result.xml_path.exists()
    assert sorted(p.name for p in (result.xml_path.parent / "meshes").glob("*.obj")) == [
        "test_cabinet__body__g6.obj", "test_cabinet__knob__g0.obj"]
    reloaded = load_converted(result.xml_path)
    assert (reloaded.nbody, reloaded.ngeom, reloaded.njnt) == (5, 14, 3)
    assert reloaded.nmat >= 1 and reloaded.opt.timestep == pytest.approx(0.002)
    assert reloaded.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    put_model_cleanly(reloaded)
    # With something else in the scene the object's boxes and hull meshes must form MJX-supported pairs.
    scene = with_probe(result.xml_path)
    assert scene.nbody == reloaded.nbody + 1
    put_model_cleanly(scene)


def test_summary_joints_equal_the_objects_joints(converted):
    obj, result = converted
    summary = result.summary()
    json.dumps(summary)
    assert summary["name"] == "test_cabinet" and summary["category"] == "cabinet"
    assert (summary["n_bodies"], summary["n_geoms"], summary["n_hulls"], summary["n_primitives"]) == (4, 14, 2, 12)
    assert [p["link"] for p in summary["movable_parts"]] == ["door", "drawer"]
    assert [p["joint"] for p in summary["other_joints"]] == ["knob_spin"]
    for part in summary["movable_parts"] + summary["other_joints"]:
        joint = next(j for j in obj.joints if j.name == part["joint"])
        assert part["type"] == joint.type.label
        np.testing.assert_allclose(part["axis"], joint.axis / np.linalg.norm(joint.axis), atol=1e-5)
        np.testing.assert_allclose(part["origin"], joint.origin, atol=1e-5)
        if joint.limited:
            np.testing.assert_allclose(part["range"], [joint.lower, joint.upper], atol=1e-5)
        else:
            assert part["range"] is None
    model = result.model
    jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "drawer_slide")
    assert (model.dof_damping[jid], model.dof_frictionloss[jid], model.dof_armature[jid]) == pytest.approx(
        (2.0, 0.1, 0.01))


def test_geom_names_map_to_links_and_geoms_sit_where_the_pieces_are(converted):
    obj, result = converted
    model = result.model
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    links = [geom_link(model, g) for g in range(model.ngeom)]
    assert {name: links.count(name) for name in set(links)} == {"body": 8, "door": 2, "drawer": 3, "knob": 1}
    for g in range(model.ngeom):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g)
        link = obj.link(links[g])
        piece = link.pieces[int(name.rsplit("__g", 1)[1])]
        expected = (link.pose @ piece.pose)[:3, 3]
        np.testing.assert_allclose(data.geom_xpos[g], expected, atol=1e-5)  # mesh centroids sit on the pose here


def test_drawer_slides_along_its_axis_and_stops_at_the_closed_limit(converted):
    obj, result = converted
    model = result.model
    joint = obj.joint_of("drawer")
    axis = joint.axis / np.linalg.norm(joint.axis)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "drawer")
    qadr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "drawer_slide")]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    start = data.xpos[body].copy()
    step(model, data, 200, body, 5.0 * axis)  # ~3 kg drawer: ~0.1 m in 0.4 s, short of the 0.35 m limit
    opened = data.qpos[qadr]
    moved = data.xpos[body] - start
    assert 0.05 < opened < 0.35
    np.testing.assert_allclose(moved, opened * axis, atol=1e-6)  # parallel to the axis, by the joint value
    closed = mujoco.MjData(model)
    step(model, closed, 200, body, -20.0 * axis)
    assert abs(closed.qpos[qadr]) < 2e-3


def test_door_opens_with_positive_value_when_pushed_open(converted):
    obj, result = converted
    model = result.model
    joint = obj.joint_of("door")
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "door")
    qadr = model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "door_hinge")]
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    lever = data.xipos[body] - joint.origin
    opening = np.cross(joint.axis, lever)
    step(model, data, 200, body, 2.0 * opening / np.linalg.norm(opening))
    assert 0.1 < data.qpos[qadr] <= 1.6 + 1e-2
    assert np.isfinite(data.qpos).all()
    shut = mujoco.MjData(model)
    step(model, shut, 200, body, -2.0 * opening / np.linalg.norm(opening))
    assert abs(shut.qpos[qadr]) < 1e-2


def test_object_never_collides_with_itself_but_collides_with_other_things(converted):
    obj, result = converted
    model = result.model
    assert model.nexclude == 6  # every pair of the 4 bodies
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    assert data.ncon == 0  # the door touches the body's front edges at rest
    spec = mujoco.MjSpec.from_file(str(result.xml_path))
    door_centre = (obj.link("door").pose @ obj.link("door").pieces[0].pose)[:3, 3]
    spec.worldbody.add_body(name="probe", pos=door_centre + [-0.015, 0, 0]).add_geom(
        type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.01, 0.01, 0.01])
    scene = spec.compile()
    probe_data = mujoco.MjData(scene)
    mujoco.mj_forward(scene, probe_data)
    touched = {geom_link(scene, int(c.geom1)) for c in probe_data.contact[:probe_data.ncon]} | {
        geom_link(scene, int(c.geom2)) for c in probe_data.contact[:probe_data.ncon]}
    assert "door" in touched


def test_nested_link_listed_before_its_parent_hangs_under_it(tmp_path):
    obj = cabinet()
    door = obj.link("door")
    flap_origin = (door.pose @ np.array([0.0, 0.3, 0.2, 1.0]))[:3]
    flap = Link("flap", pose_from(door.pose[:3, :3], flap_origin), label="lid", pieces=(
        box((-0.02, 0, -0.05), (0.02, 0.2, 0.1), "flap"),))
    hinge = Joint("flap_hinge", "revolute", "door", "flap", door.pose[:3, :3] @ [0, 1.0, 0], flap_origin, 0.0, 1.0)
    nested = dataclasses.replace(obj, links=(obj.links[0], flap, *obj.links[1:]), joints=obj.joints + (hinge,))
    result = convert(nested, tmp_path, cache_dir=tmp_path / "cache")
    model = result.model
    flap_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "flap")
    assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, model.body_parentid[flap_id]) == "door"
    part = next(p for p in result.summary()["movable_parts"] if p["joint"] == "flap_hinge")
    np.testing.assert_allclose(part["axis"], hinge.axis, atol=1e-5)
    np.testing.assert_allclose(part["origin"], flap_origin, atol=1e-5)


def test_masses_are_realistic_and_never_near_zero(tmp_path):
    quad = Piece("mesh", np.eye(4), vertices=np.array([[0, 0, 0], [0, 0.01, 0], [0, 0.01, 0.01], [0, 0, 0.01]], float),
                 faces=np.array([[0, 1, 2], [0, 2, 3]]), name="sticker")
    obj = cabinet()
    obj = dataclasses.replace(obj, links=obj.links + (Link("tag", obj.root.pose, (quad,), "tag"),))
    result = convert(obj, tmp_path, cache_dir=tmp_path / "cache")
    model = result.model
    mass = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b): model.body_mass[b] for b in range(1, model.nbody)}
    assert 1.0 < mass["door"] < 15.0 and 1.0 < mass["drawer"] < 15.0
    assert mass["knob"] == pytest.approx(0.05, rel=1e-4) and mass["tag"] == pytest.approx(0.05, rel=1e-4)
    assert (model.body_inertia[1:] > 0).all()
    assert any("'tag' has no joint" in n for n in result.notes)


def test_mesh_pieces_become_hulls_with_notes(tmp_path, monkeypatch):
    flat = Piece("mesh", pose_from(translation=(-0.205, 0.3, 0.0)), name="glass",
                 vertices=np.array([[0, -0.2, -0.15], [0, 0.2, -0.15], [0, 0.2, 0.15], [0, -0.2, 0.15]], float),
                 faces=np.array([[0, 1, 2], [0, 2, 3]]))
    sliver = Piece("mesh", np.eye(4), name="sliver", vertices=np.eye(3) * 0.1, faces=np.array([[0, 1, 2]]))
    v, f = l_mesh(scale=0.1)
    bracket = Piece("mesh", pose_from(translation=(0.0, -0.1, 0.1)), vertices=v, faces=f, name="bracket")
    obj = cabinet(extra_body_pieces=(bracket,), extra_door_pieces=(flat, sliver))
    cache = tmp_path / "cache"
    first = convert(obj, tmp_path / "a", cache_dir=cache)
    notes = " | ".join(first.notes)
    assert "piece 'glass': flat, thickened" in notes and "piece 'sliver': dropped" in notes
    assert "piece 'bracket': concave" in notes and "CoACD" in notes
    model = first.model
    links = [geom_link(model, g) for g in range(model.ngeom)]
    assert links.count("door") == 3  # panel, handle, thickened glass; the sliver is gone
    assert first.coacd.coacd_runs == 1 and first.coacd.cache_hits == 0
    assert links.count("body") >= 8 + 2  # the L became at least two hulls
    assert max(model.mesh_vertnum) <= 64

    monkeypatch.setattr(coacd, "run_coacd", lambda *a, **k: (_ for _ in ()).throw(AssertionError("not cached")))
    second = convert(obj, tmp_path / "b", cache_dir=cache)
    assert second.coacd.coacd_runs == 0 and second.coacd.cache_hits == 1
    assert second.summary()["coacd"]["cache_hits"] == 1
    assert second.model.ngeom == model.ngeom


def test_big_convex_mesh_is_capped_at_64_vertices(tmp_path):
    rng = np.random.default_rng(0)
    points = rng.normal(size=(500, 3))
    points = 0.05 * points / np.linalg.norm(points, axis=1, keepdims=True)
    from scipy.spatial import ConvexHull

    ball = Piece("mesh", pose_from(translation=(0, 0, 0.45)), vertices=points, faces=ConvexHull(points).simplices,
                 name="globe")
    result = convert(cabinet(extra_body_pieces=(ball,)), tmp_path, cache_dir=tmp_path / "cache")
    assert result.model.nmesh == 3 and max(result.model.mesh_vertnum) <= 64


def test_bad_input_raises_conversion_error_naming_object_link_and_piece(tmp_path):
    obj = cabinet()
    empty = dataclasses.replace(obj, links=tuple(dataclasses.replace(l, pieces=()) for l in obj.links))
    with pytest.raises(ConversionError, match="test_cabinet.*no geometry"):
        convert(empty, tmp_path)
    v, f = l_mesh()
    v[2] = np.nan
    broken = cabinet(extra_door_pieces=(Piece("mesh", np.eye(4), vertices=v, faces=f, name="warped"),))
    with pytest.raises(ConversionError, match="'test_cabinet', link 'door', piece 'warped'.*NaN"):
        convert(broken, tmp_path)
    dangling = dataclasses.replace(obj, joints=obj.joints + (
        Joint("ghost", "revolute", "body", "lid", np.array([0, 1.0, 0]), np.zeros(3), 0.0, 1.0),))
    with pytest.raises(ConversionError, match="joint 'ghost'.*missing link 'lid'"):
        convert(dangling, tmp_path)
    zero_axis = dataclasses.replace(obj, joints=(dataclasses.replace(obj.joints[0], axis=np.zeros(3)),))
    with pytest.raises(ConversionError, match="door_hinge.*axis"):
        convert(zero_axis, tmp_path)
    door, drawer = obj.joints[0], obj.joints[1]
    looped = dataclasses.replace(obj, joints=(dataclasses.replace(door, parent="drawer"),
                                              dataclasses.replace(drawer, parent="door")))
    with pytest.raises(ConversionError, match="cycle"):
        convert(looped, tmp_path)
    unread = Piece("mesh", np.eye(4), name="unread")
    unloaded = dataclasses.replace(obj, links=tuple(
        dataclasses.replace(l, pieces=l.pieces + (unread,)) if l.name == "door" else l for l in obj.links))
    with pytest.raises(ConversionError, match="link 'door', piece 'unread'.*without vertices"):
        convert(unloaded, tmp_path)
    with pytest.raises(ConversionError, match="missing.xml"):
        load_converted(tmp_path / "missing.xml")
    assert issubclass(ConversionError, ValueError)


def simulate_stably(model, steps=300):
    data = mujoco.MjData(model)
    step(model, data, steps)
    assert np.isfinite(data.qpos).all() and np.isfinite(data.qvel).all()
    assert np.abs(data.qvel).max() < 1.0
    return data


COACD_SEED = Path(__file__).parent / "coacd_seed"


def seed_hull_cache() -> Path:
    """The default CoACD cache, holding CoACD's results for the four costliest concave pieces of sample 7236.

    Cold, those four take ~3.5 of the ~4 CPU minutes CoACD spends on 7236 on a 2-core machine (the 867-vertex one
    alone ~2.5); its two cheapest concave pieces (24 and 47 vertices, ~8 s) are still decomposed by CoACD in the
    test. The files are what `hull_cache.coacd_decompose` wrote for them (CoACD is deterministic here: two cold runs
    gave identical arrays), named by the hash of mesh + CoACD settings + cache version, so a change to any of
    those misses them and CoACD simply runs again."""
    cache = default_cache_dir()
    cache.mkdir(parents=True, exist_ok=True)
    for seed in COACD_SEED.glob("*.npz"):
        if not (cache / seed.name).exists():
            shutil.copyfile(seed, cache / seed.name)
    return cache


@pytest.mark.slow
def test_real_partnet_objects_convert_compile_and_simulate(shared_samples, tmp_path):
    from gamma_jax.objects.partnet import load_partnet

    seed_hull_cache()
    for folder, kinds in (("7236", ["revolute"]), ("46236", ["revolute", "prismatic"])):
        obj = load_partnet(shared_samples / folder)
        result = convert(obj, tmp_path / folder)  # default cache: $GAMMA_JAX_CACHE/coacd (seeded above)
        summary = result.summary()
        assert [p["type"] for p in summary["movable_parts"]] == kinds
        for part in summary["movable_parts"]:
            joint = next(j for j in obj.joints if j.name == part["joint"])
            np.testing.assert_allclose(part["axis"], joint.axis / np.linalg.norm(joint.axis), atol=1e-5)
            np.testing.assert_allclose(part["origin"], joint.origin, atol=1e-5)
            np.testing.assert_allclose(part["range"], [joint.lower, joint.upper], atol=1e-5)
        assert max(result.model.mesh_vertnum) <= 64
        put_model_cleanly(with_probe(result.xml_path))
        simulate_stably(result.model)


def test_every_procedural_category_converts_and_passes_mjx(tmp_path):
    procedural = pytest.importorskip("gamma_jax.objects.procedural")
    for category in ALL_CATEGORIES:
        obj = procedural.generate(category, 0)
        result = convert(obj, tmp_path / category, cache_dir=tmp_path / "cache")
        assert result.summary()["movable_parts"], category
        assert result.coacd.coacd_runs == 0, category  # procedural meshes are convex already
        put_model_cleanly(with_probe(result.xml_path))
        simulate_stably(result.model, steps=100)
