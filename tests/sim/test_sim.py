"""Scenes, ray-cast rendering and labels: geometry-checked on a small box cabinet with a door and a drawer."""

from __future__ import annotations

import dataclasses
import math

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest

from gamma_jax import kinematics
from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.types import ArticulatedObject, Joint, Link, Piece, pose_from
from gamma_jax.sim import camera as cam
from gamma_jax.sim.polytope import PolytopeError, polytope_caster, polytope_table, raycast_chunked
from gamma_jax.sim.raycast import raycast_native
from gamma_jax.sim.render import RenderConfig, RenderError, make_native_renderer, make_renderer, render_clouds
from gamma_jax.sim.scene import OBJECT_GROUPS, SceneError, build_scene, check_states, sample_states
from gamma_jax.types import JointType

CONFIG = RenderConfig(intrinsics=cam.Intrinsics(64, 64), num_points=512, chunk=1024, backend="native")
# The polytope tests below share one chunk size and three views a batch: each (config, batch size) is one compiled
# program of ~20 s on a 2-core CPU, so equal settings are compiled once.
POLYTOPE = dataclasses.replace(CONFIG, backend="polytope", chunk=256)
VIEWS = 3


def _box(centre, size, name="") -> Piece:
    return Piece(kind="box", pose=pose_from(None, centre), size=tuple(size), name=name)


def box_cabinet() -> ArticulatedObject:
    """0.6 wide, 0.8 tall, 0.4 deep; door on the upper half hinged at y = -0.3, drawer below; front at x = -0.2."""
    body = Link("body", np.eye(4), (
        _box((0.19, 0, 0.4), (0.02, 0.6, 0.8)), _box((0, -0.29, 0.4), (0.4, 0.02, 0.8)),
        _box((0, 0.29, 0.4), (0.4, 0.02, 0.8)), _box((0, 0, 0.01), (0.4, 0.6, 0.02)),
        _box((0, 0, 0.79), (0.4, 0.6, 0.02)), _box((0, 0, 0.4), (0.4, 0.56, 0.02)),
    ), label="body")
    door = Link("door", np.eye(4), (_box((-0.21, 0.0, 0.6), (0.02, 0.58, 0.38)),
                                    _box((-0.25, 0.25, 0.6), (0.02, 0.02, 0.15))), label="door")
    drawer = Link("drawer", np.eye(4), (_box((-0.21, 0, 0.2), (0.02, 0.58, 0.36)),
                                        _box((0.0, 0, 0.05), (0.38, 0.5, 0.01))), label="drawer")
    joints = (
        Joint("door_hinge", "revolute", "body", "door", np.array([0, 0, -1.0]), np.array([-0.21, -0.3, 0.6]),
              0.0, math.pi / 2),
        Joint("drawer_slide", "prismatic", "body", "drawer", np.array([-1.0, 0, 0]), np.array([-0.21, 0, 0.2]),
              0.0, 0.3),
    )
    return ArticulatedObject("box_cabinet", "cabinet", (body, door, drawer), joints)


@pytest.fixture(scope="module")
def scene(tmp_path_factory):
    result = convert(box_cabinet(), tmp_path_factory.mktemp("mjcf"))
    return build_scene(result.xml_path)


@pytest.fixture(scope="module")
def clouds(scene):
    states = sample_states(jax.random.key(0), scene, 3)
    return render_clouds(scene, jax.random.key(1), states, CONFIG)


def _box_surface_distance(model, data, geoms, points):
    """Distance from each world point to the nearest surface of the given box geoms."""
    best = np.full(len(points), np.inf)
    for g in geoms:
        rot, pos, half = data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g], model.geom_size[g]
        local = (points - pos) @ rot
        outside = np.linalg.norm(np.maximum(np.abs(local) - half, 0), axis=1)
        inside_depth = np.maximum(np.min(half - np.abs(local), axis=1), 0)  # 0 unless strictly inside
        best = np.minimum(best, outside + inside_depth)
    return best


def _world(cloud, b):
    rot, pos = np.asarray(cloud.camera_rotation[b]), np.asarray(cloud.camera_position[b])
    return np.asarray(cloud.points[b]) @ rot.T + pos, rot


def test_scene_tables(scene):
    assert scene.part_links == ("door", "drawer")
    assert list(scene.part_type) == [JointType.REVOLUTE, JointType.PRISMATIC]
    floor = mujoco.mj_name2id(scene.model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert not scene.object_geom[floor] and scene.geom_part[floor] == 0
    assert scene.object_geom.sum() == scene.model.ngeom - 1
    np.testing.assert_allclose(scene.centre, [-0.03, 0, 0.4], atol=1e-6)


def test_points_lie_on_their_parts_geoms(scene, clouds):
    model, data = scene.model, mujoco.MjData(scene.model)
    for b in range(3):
        data.qpos[:] = np.asarray(clouds.qpos[b])
        mujoco.mj_kinematics(model, data)
        world, _ = _world(clouds, b)
        instance = np.asarray(clouds.labels.instance[b])
        for part in (0, 1, 2):
            mask = instance == part
            geoms = np.nonzero(scene.object_geom & (scene.geom_part == part))[0]
            assert mask.sum() > 5, f"sample {b}: part {part} barely visible"
            assert _box_surface_distance(model, data, geoms, world[mask]).max() < 1e-4


def test_projection_lands_on_axis_and_labels_are_consistent(scene, clouds):
    for b in range(3):
        p, v = np.asarray(clouds.points[b]), np.asarray(clouds.labels.projection[b])
        o, d = np.asarray(clouds.labels.offset[b]), np.asarray(clouds.labels.direction[b])
        instance, cls = np.asarray(clouds.labels.instance[b]), np.asarray(clouds.labels.cls[b])
        assert np.all((cls == 0) == (instance == 0))
        assert np.all(v[instance == 0] == 0) and np.all(o[instance == 0] == 0)
        door = instance == 1
        axis, origin = np.asarray(clouds.part_axis[b, 0]), np.asarray(clouds.part_origin[b, 0])
        r = p[door] + v[door] - origin
        assert np.abs(r - (r @ axis)[:, None] * axis).max() < 1e-5  # p + v on the door's hinge line
        assert np.abs(v[door] @ axis).max() < 1e-5
        np.testing.assert_allclose(d[door], np.broadcast_to(axis, d[door].shape), atol=1e-6)
        # offsets point at the visible centroid of the part
        np.testing.assert_allclose((p[door] + o[door]).std(axis=0), 0, atol=1e-5)
        np.testing.assert_allclose(p[door] + o[door], np.broadcast_to(p[door].mean(0), p[door].shape), atol=1e-4)
        # the world-frame axis is the converter's oriented axis, rotated by the door's parent (the static body)
        np.testing.assert_allclose(np.asarray(clouds.part_axis_world[b, 0]), [0, 0, -1], atol=1e-6)
        np.testing.assert_allclose(np.asarray(clouds.part_axis_world[b, 1]), [-1, 0, 0], atol=1e-6)


def test_moving_a_joint_moves_exactly_its_points(scene, clouds):
    """Points of the door, carried by the door's joint motion, stay on the door; nothing else moves."""
    model, data = scene.model, mujoco.MjData(scene.model)
    b, delta = 0, -0.3
    qpos = np.asarray(clouds.qpos[b], dtype=np.float64)
    qpos[scene.model.jnt_qposadr[scene.part_joints[0]]] = max(qpos[0] + delta, 0.0)
    world, _ = _world(clouds, b)
    instance = np.asarray(clouds.labels.instance[b])
    axis_w, origin_w = np.asarray(clouds.part_axis_world[b, 0]), np.asarray(clouds.part_origin_world[b, 0])
    angle = qpos[0] - float(clouds.qpos[b, 0])
    moved = np.asarray(kinematics.revolute_trajectory(jnp.asarray(world[instance == 1]), axis_w, origin_w,
                                                      jnp.asarray([angle]))[0])
    data.qpos[:] = qpos
    mujoco.mj_kinematics(model, data)
    door_geoms = np.nonzero(scene.geom_part == 1)[0]
    others = np.nonzero(scene.object_geom & (scene.geom_part != 1))[0]
    assert _box_surface_distance(model, data, door_geoms, moved).max() < 1e-4
    assert _box_surface_distance(model, data, others, world[instance != 1]).max() < 1e-4
    # and the door points did not stay behind: at the new state they are off the door's surfaces
    assert np.median(_box_surface_distance(model, data, door_geoms, world[instance == 1])) > 1e-3


@pytest.mark.parametrize("backend", ["mjx", "polytope"])
def test_backends_agree(scene, backend):
    """Every backend sees the native image: same geoms (grazing edge pixels aside), same depth, same labels."""
    states = sample_states(jax.random.key(3), scene, VIEWS)
    keys = jax.random.split(jax.random.key(4), VIEWS)
    native = make_native_renderer(scene, CONFIG)(keys, states)
    other_config = POLYTOPE if backend == "polytope" else dataclasses.replace(CONFIG, backend=backend)
    full_cast = dataclasses.replace(other_config, stop_at_enough_hits=False)  # num_hits of every ray
    other = make_renderer(scene, full_cast)(keys, states)
    np.testing.assert_allclose(np.asarray(native.camera_position), np.asarray(other.camera_position), atol=1e-6)
    hits_n, hits_o = np.asarray(native.num_hits), np.asarray(other.num_hits)
    assert np.all(np.abs(hits_n - hits_o) <= 0.002 * hits_n + 2)
    for field in ("qpos", "part_type", "part_axis_world", "part_origin_world", "part_state"):
        np.testing.assert_allclose(np.asarray(getattr(native, field)), np.asarray(getattr(other, field)),
                                   atol=1e-5, err_msg=field)
    for b in range(VIEWS):
        a, c = np.asarray(native.points[b]), np.asarray(other.points[b])
        nearest = np.min(np.linalg.norm(a[:, None] - c[None], axis=-1), axis=1)
        assert np.median(nearest) < 0.02  # same surfaces even where one edge pixel shifts the selection
        if hits_n[b] == hits_o[b]:
            np.testing.assert_allclose(a, c, atol=1e-4)
            assert np.array_equal(np.asarray(native.labels.instance[b]), np.asarray(other.labels.instance[b]))
            np.testing.assert_allclose(np.asarray(native.labels.projection[b]),
                                       np.asarray(other.labels.projection[b]), atol=1e-4)


def test_polytope_caster_matches_native_rays_exactly(scene):
    """Per pixel, before any resampling: geom ids and depths of the polytope caster equal mj_multiRay's."""
    model, data = scene.model, mujoco.MjData(scene.model)
    data.qpos[:] = np.asarray(sample_states(jax.random.key(7), scene, 1))[0]
    mujoco.mj_kinematics(model, data)
    camera = cam.sample_camera(jax.random.key(8), jnp.asarray(scene.centre, jnp.float32), jnp.float32(scene.radius),
                               cam.CameraRanges())
    directions = cam.world_rays(camera, cam.pixel_rays(cam.Intrinsics(96, 96)))
    dist_n, geom_n = raycast_native(model, data, np.asarray(camera.position), np.asarray(directions),
                                    geomgroup=OBJECT_GROUPS)
    geoms = np.nonzero(scene.object_geom)[0]
    table = polytope_table(model, geoms, num_geoms=len(geoms) + 5, num_planes=12)  # padding must not matter
    pos = np.concatenate([data.geom_xpos[geoms], np.zeros((5, 3))])
    rot = np.concatenate([data.geom_xmat[geoms].reshape(-1, 3, 3), np.tile(np.eye(3), (5, 1, 1))])
    cast = polytope_caster(table, jnp.asarray(pos, jnp.float32), jnp.asarray(rot, jnp.float32), camera.position)
    dist_p, geom_p = raycast_chunked(cast, directions, chunk=1000)
    dist_p, geom_p = np.asarray(dist_p), np.asarray(geom_p)
    assert (geom_n >= 0).sum() > 1000
    assert np.mean((geom_n >= 0) == (geom_p >= 0)) > 0.999
    # Where two geoms share a face (the fixture's walls overlap at the corners) either may win the tie: compare the
    # part each hit belongs to, and the depth.
    part = lambda g: np.where(g >= 0, scene.geom_part[np.clip(g, 0, None)], -1)
    assert np.mean(part(geom_n) == part(geom_p)) > 0.999
    both = (geom_n >= 0) & (geom_p >= 0)
    np.testing.assert_allclose(dist_p[both], dist_n[both], atol=1e-4)


def test_polytope_table_rejects_other_geoms():
    spec = mujoco.MjSpec()
    spec.worldbody.add_geom(name="ball", type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[0.1, 0, 0])
    model = spec.compile()
    with pytest.raises(PolytopeError, match="ball"):
        polytope_table(model, np.array([0]))


def test_invisible_object_is_a_clear_error(tmp_path):
    """Every ray missing the object (here: its geoms moved out of the rendered groups) is an error, not a cloud."""
    result = convert(box_cabinet(), tmp_path)

    def hide(spec):
        for geom in spec.geoms:
            if geom.name != "floor":
                geom.group = 5

    scene = build_scene(result.xml_path, extras=(hide,))
    with pytest.raises(RenderError, match="every ray missed"):
        render_clouds(scene, jax.random.key(0), sample_states(jax.random.key(0), scene, 1), CONFIG)


def test_states_outside_limits_are_rejected(scene):
    bad = np.zeros((1, scene.model.nq))
    bad[0, 0] = 3.0
    with pytest.raises(SceneError, match="door_hinge"):
        check_states(scene, bad)
    check_states(scene, np.asarray(sample_states(jax.random.key(0), scene, 4)))


def test_nearly_closed_states_follow_their_share(scene):
    """closed_fraction 0 is the uniform draw bit for bit; 0.5 puts about half of each joint's states (and all of
    the extra ones) in the bottom closed_span of its range, still within the limits; bad values are refused."""
    key = jax.random.key(11)
    uniform = np.asarray(sample_states(key, scene, 2000))
    np.testing.assert_array_equal(np.asarray(sample_states(key, scene, 2000, 0.0)), uniform)
    mixed = np.asarray(sample_states(key, scene, 2000, 0.5, 0.1))
    check_states(scene, mixed)
    low, high = scene.state_low, scene.state_high
    bottom = (mixed - low) <= 0.1 * (high - low) + 1e-9
    moved = mixed != uniform
    for j in range(scene.model.nq):
        share = bottom[:, j].mean()
        assert 0.5 < share < 0.6, (j, share)  # 0.5 drawn near closed + 10 % of the uniform half
        assert bottom[moved[:, j], j].all()  # every redrawn state lies in the bottom span
        assert 0.4 < moved[:, j].mean() < 0.6
    with pytest.raises(ValueError, match="closed_fraction"):
        sample_states(key, scene, 4, 1.5)
    with pytest.raises(ValueError, match="closed_span"):
        sample_states(key, scene, 4, 0.5, 0.0)


@pytest.mark.parametrize("num_points", [512, 4000])  # 4000 > the object's pixels: every ray cast, then filled
def test_stopping_at_enough_hits_changes_nothing(scene, num_points):
    """Casting rays in selection order and stopping at N hits gives exactly the points and labels of a full cast."""
    config = dataclasses.replace(POLYTOPE, num_points=num_points)
    states = sample_states(jax.random.key(5), scene, VIEWS)
    keys = jax.random.split(jax.random.key(6), VIEWS)
    full = make_renderer(scene, dataclasses.replace(config, stop_at_enough_hits=False))(keys, states)
    early = make_renderer(scene, config)(keys, states)
    for name, a, b in zip(*zip(*jax.tree_util.tree_leaves_with_path(full)), jax.tree.leaves(early)):
        if "num_hits" in jax.tree_util.keystr(name):
            continue
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=jax.tree_util.keystr(name))
    hits_full, hits_early = np.asarray(full.num_hits), np.asarray(early.num_hits)
    assert np.all(hits_early <= hits_full) and np.all(hits_early >= min(num_points, hits_full.min()))
    if num_points == 512:
        assert np.all(hits_early < hits_full)  # it really stopped early
    else:
        np.testing.assert_array_equal(hits_early, hits_full)


def test_coarser_padding_changes_nothing(scene):
    """The split-wide padding of the gpu data preset (one compiled program for most objects) renders exactly the
    clouds of the default padding: padded rows are never hit."""
    from gamma_jax.data.config import SPLIT_PADDING

    config = POLYTOPE
    states = sample_states(jax.random.key(7), scene, VIEWS)
    keys = jax.random.split(jax.random.key(8), VIEWS)
    default = make_renderer(scene, config)(keys, states)
    coarse = make_renderer(scene, dataclasses.replace(config, padding=SPLIT_PADDING))(keys, states)
    for name, a, b in zip(*zip(*jax.tree_util.tree_leaves_with_path(default)), jax.tree.leaves(coarse)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b), err_msg=jax.tree_util.keystr(name))


def test_native_renderer_reuses_its_programs_for_a_scene_of_seen_sizes(scene, tmp_path):
    """Another object with a different geom count (same padded size, same parts) compiles no new label program,
    and its clouds come back at its own sizes, labelled by its own parts."""
    from gamma_jax.sim import render

    keys, states = jax.random.split(jax.random.key(4), 2), sample_states(jax.random.key(5), scene, 2)
    make_native_renderer(scene, CONFIG)(keys, states)
    programs = render._native_finish._cache_size()
    base = box_cabinet()
    shelf = _box((0.0, 0.0, 0.6), (0.38, 0.56, 0.02), name="shelf")
    body = dataclasses.replace(base.links[0], pieces=base.links[0].pieces + (shelf,))
    other = build_scene(convert(dataclasses.replace(base, links=(body,) + base.links[1:]), tmp_path).xml_path)
    assert other.model.ngeom != scene.model.ngeom
    cloud = make_native_renderer(other, CONFIG)(keys, sample_states(jax.random.key(5), other, 2))
    assert render._native_finish._cache_size() == programs
    assert cloud.qpos.shape == (2, other.model.nq) and cloud.part_type.shape == (2, other.num_parts)
    instance = np.asarray(cloud.labels.instance)
    assert set(np.unique(instance)) <= set(range(other.num_parts + 1)) and (instance > 0).any()
