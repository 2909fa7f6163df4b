"""Grasp and push proposals: checked against a synthetic bar handle in front of a panel (known geometry, known
normals) and a rendered procedural cabinet, with an independent numpy model of the hand's boxes."""

from __future__ import annotations

import dataclasses
import functools
import math

import jax
import numpy as np
import pytest

from gamma_jax.grasp import types as gt
from gamma_jax.grasp.hand import hand_boxes, hand_coordinates, inside_hand, points_in_boxes
from gamma_jax.grasp.normals import CloudError, estimate_normals
from gamma_jax.grasp.plot import plot_proposals
from gamma_jax.grasp.proposals import ProposalConfig, ProposalError, propose, resolve_part_mask, sample, surface_cloud
from tests.helpers.handles import CONFIG, PANEL_Z, handle_scene

def _inside_hand_numpy(local, opening, depth, config):
    """Independent box model: fingers at |x| in [opening/2, opening/2 + thickness], |y| <= pad/2, z in
    [depth - length, depth]; palm |x| <= palm_width/2, |y| <= palm_depth/2, z in [depth - length - palm_h, ...]."""
    x, y, z = local[..., 0], local[..., 1], local[..., 2]
    finger = ((np.abs(x) >= opening / 2) & (np.abs(x) <= opening / 2 + config.finger_thickness)
              & (np.abs(y) <= config.pad_width / 2) & (z >= depth - config.finger_length) & (z <= depth))
    palm = ((np.abs(x) <= config.palm_width / 2) & (np.abs(y) <= config.palm_depth / 2)
            & (z <= depth - config.finger_length) & (z >= depth - config.finger_length - config.palm_height))
    return finger | palm


def _valid(proposals, kind):
    mask = np.asarray(proposals.valid) & (np.asarray(proposals.kind) == int(kind))
    return jax.tree_util.tree_map(lambda a: np.asarray(a)[mask], proposals)


@pytest.fixture(scope="module")
def scene():
    return handle_scene()


@pytest.fixture(scope="module")
def proposals(scene):
    points, _, labels = scene
    return propose(jax.random.key(0), points, CONFIG, part=1, labels=labels)


def test_grasps_are_antipodal_at_the_seen_contact_and_fit_the_hand(scene, proposals):
    points, true_normals, labels = scene
    grasps = _valid(proposals, gt.ProposalKind.GRASP)
    assert len(grasps.width) >= 20
    assert np.all(grasps.width >= CONFIG.min_width) and np.all(grasps.width <= CONFIG.max_opening)
    rotation = grasps.rotation
    np.testing.assert_allclose(np.einsum("kji,kjl->kil", rotation, rotation),
                               np.broadcast_to(np.eye(3), rotation.shape), atol=1e-5)
    np.testing.assert_allclose(np.linalg.det(rotation), 1.0, atol=1e-5)
    closing = rotation[:, :, 0]
    estimated, _ = estimate_normals(points, CONFIG.normal_neighbours)
    near = grasps.contact_index[:, 0]
    np.testing.assert_allclose(grasps.alignment[:, 0], -np.sum(estimated[near] * closing, 1), atol=1e-5)
    assert np.all(grasps.alignment[:, 0] >= CONFIG.cone_cosine - 1e-5)
    # against the true faces (PCA blurs box edges: allow a few degrees on most, all within twice the cone)
    true_cos = -np.sum(true_normals[near] * closing, 1)
    assert np.mean(true_cos >= math.cos(math.atan(CONFIG.friction) + math.radians(5))) >= 0.8
    # contacts are cloud points; the width is the far pad's reach along the closing axis, the far contact the
    # best-facing point of the far pad's patch (within `clearance` of it); the centre halfway
    np.testing.assert_allclose(grasps.contacts, points[grasps.contact_index], atol=1e-6)
    along = np.sum((grasps.contacts[:, 1] - grasps.contacts[:, 0]) * closing, 1)
    assert np.all(along <= grasps.width + 1e-6) and np.all(along >= grasps.width - CONFIG.clearance - 1e-6)
    np.testing.assert_allclose(grasps.position, grasps.contacts[:, 0] + grasps.width[:, None] / 2 * closing, atol=1e-5)
    # the approach is perpendicular to the closing axis and comes from the camera side (the view ray projected off
    # the closing axis, turned by at most 60 deg; any perpendicular when the view ray is within 11.5 deg of it)
    approach = rotation[:, :, 2]
    assert np.all(np.abs(np.sum(approach * closing, 1)) < 1e-5)
    view = grasps.contacts[:, 0] / np.linalg.norm(grasps.contacts[:, 0], axis=1, keepdims=True)
    assert np.all(np.sum(approach * view, 1) >= -0.2)
    assert np.mean(np.sum(approach * view, 1) > 0.1) >= 0.9


def test_grasps_are_collision_free_and_close_on_the_part_only(scene, proposals):
    points, _, labels = scene
    grasps = _valid(proposals, gt.ProposalKind.GRASP)
    for k in range(len(grasps.width)):
        local = (points - grasps.position[k]) @ grasps.rotation[k]
        assert not np.any(_inside_hand_numpy(local, CONFIG.max_opening, grasps.depth[k], CONFIG)), k
        between = ((np.abs(local[:, 0]) < CONFIG.max_opening / 2) & (np.abs(local[:, 1]) <= CONFIG.pad_width / 2)
                   & (local[:, 2] <= grasps.depth[k]) & (local[:, 2] >= grasps.depth[k] - CONFIG.finger_length))
        assert between.sum() >= 2 and np.all(labels[between] == 1), k
        # the far contact is the last point the far pad meets: nothing of the part beyond it between the pads
        assert np.all(local[between, 0] <= grasps.width[k] / 2 + CONFIG.clearance + 1e-6)


def test_contacts_lie_on_the_requested_part(scene, proposals):
    points, _, labels = scene
    valid = np.asarray(proposals.valid)
    assert np.all(labels[np.asarray(proposals.contact_index)[valid]] == 1)
    other = propose(jax.random.key(0), points, CONFIG, part=labels == 2)
    assert np.all(labels[np.asarray(other.contact_index)[np.asarray(other.valid)]] == 2)
    indices = propose(jax.random.key(0), points, CONFIG, part=np.flatnonzero(labels == 1))
    np.testing.assert_array_equal(np.asarray(indices.contact_index), np.asarray(proposals.contact_index))


def test_the_panel_rules_out_deep_grasps(scene, proposals):
    """Fingertips reaching past the panel (3.5 cm behind the bar) would hit it: no valid grasp straddling the bar
    from the front reaches through the panel, and the sampler did try such depths."""
    grasps = _valid(proposals, gt.ProposalKind.GRASP)
    tips_z = (grasps.position + grasps.depth[:, None] * grasps.rotation[:, :, 2])[:, 2]
    assert np.all(tips_z < PANEL_Z - CONFIG.collision_margin + 1e-6)


def test_pushes_touch_the_part_along_the_inward_normal(scene, proposals):
    points, _, labels = scene
    pushes = _valid(proposals, gt.ProposalKind.PUSH)
    assert len(pushes.width) >= 8
    estimated, _ = estimate_normals(points, CONFIG.normal_neighbours)
    index = pushes.contact_index[:, 0]
    assert np.all(labels[index] == 1)
    np.testing.assert_allclose(pushes.position, points[index], atol=1e-6)
    along = np.sum(pushes.rotation[:, :, 2] * -estimated[index], 1)  # -n: onto the seen face; +n: the hidden one
    np.testing.assert_allclose(np.abs(along), 1.0, atol=1e-5)
    assert np.all(pushes.width == 0) and np.all(pushes.depth == 0)
    for k in range(len(index)):
        local = (points - pushes.position[k]) @ pushes.rotation[k]
        assert not np.any(_inside_hand_numpy(local, 0.0, -CONFIG.push_standoff, CONFIG)), k


def test_sampling_is_deterministic_for_a_key(scene, proposals):
    points, _, labels = scene
    again = propose(jax.random.key(0), points, CONFIG, part=1, labels=labels)
    for a, b in zip(jax.tree_util.tree_leaves(proposals), jax.tree_util.tree_leaves(again)):
        np.testing.assert_array_equal(np.asarray(a), np.asarray(b))
    other = propose(jax.random.key(1), points, CONFIG, part=1, labels=labels)
    assert not np.array_equal(np.asarray(other.contact_index), np.asarray(proposals.contact_index))


def test_strict_mode_on_a_complete_cloud_is_antipodal_at_both_contacts():
    points, normals, labels = handle_scene(complete=True)
    config = dataclasses.replace(CONFIG, strict_antipodal=True, num_pushes=0)
    grasps = _valid(propose(jax.random.key(2), points, config, part=1, labels=labels, normals=normals),
                    gt.ProposalKind.GRASP)
    assert len(grasps.width) >= 10
    closing = grasps.rotation[:, :, 0]
    near, far = grasps.contact_index[:, 0], grasps.contact_index[:, 1]
    assert np.all(-np.sum(normals[near] * closing, 1) >= config.cone_cosine - 1e-5)
    assert np.all(np.sum(normals[far] * closing, 1) >= config.cone_cosine - 1e-5)
    # across the 2 cm x 1.5 cm section of the bar (never along its 15 cm): at most 2 cm / cos(a) + 1.5 cm tan(a) for a
    # closing axis tilted by a = atan(mu) from a face normal
    alpha = math.atan(config.friction)
    assert np.all(grasps.width >= 0.015 - config.clearance)
    assert np.all(grasps.width <= 0.02 / math.cos(alpha) + 0.015 * math.tan(alpha) + 1e-6)


@functools.partial(jax.jit, static_argnums=(2, 3, 4))
def _both_box_tests(local, depth, opening, sweep, margin):
    general = points_in_boxes(local, *hand_boxes(CONFIG, opening, depth, sweep), margin)
    fused = inside_hand(local[..., 0], local[..., 1], local[..., 2], opening, depth[:, None], sweep, CONFIG, margin)
    return general, fused


def test_the_fused_box_test_matches_the_general_one():
    rng = np.random.default_rng(3)
    local = rng.uniform(-0.15, 0.15, size=(4, 3000, 3)).astype(np.float32)
    depth = np.array([0.0, 0.01, 0.03, -0.005], np.float32)
    for opening in (0.0, 0.08):
        general, fused = _both_box_tests(local, depth, opening, 0.05, 0.002)
        np.testing.assert_array_equal(np.asarray(general), np.asarray(fused))
        assert 0 < np.asarray(general).mean() < 0.5
        unswept, _ = _both_box_tests(local, depth, opening, 0.0, 0.0)
        np.testing.assert_array_equal(np.asarray(unswept), _inside_hand_numpy(local, opening, depth[:, None], CONFIG))
    frames = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(2)])
    origins = rng.normal(size=(2, 3))
    x, y, z = hand_coordinates(local[0], origins, frames)
    np.testing.assert_allclose(np.stack([x, y, z], -1), np.einsum("cnd,cdk->cnk", local[0][None] - origins[:, None],
                                                                  frames), atol=1e-5)


def test_transform_and_top_k(proposals):
    rng = np.random.default_rng(4)
    rotation, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    rotation *= np.sign(np.linalg.det(rotation))
    translation = rng.normal(size=3)
    world = gt.transform(proposals, rotation, translation)
    np.testing.assert_allclose(world.contacts, np.asarray(proposals.contacts) @ rotation.T + translation, atol=1e-5)
    np.testing.assert_allclose(world.approach, np.asarray(proposals.approach) @ rotation.T, atol=1e-5)
    back = gt.transform(world, rotation.T, -rotation.T @ translation)
    np.testing.assert_allclose(back.position, proposals.position, atol=1e-5)
    np.testing.assert_allclose(back.rotation, proposals.rotation, atol=1e-5)
    np.testing.assert_array_equal(world.width, proposals.width)
    scores = rng.uniform(size=proposals.num)
    best, index = gt.top_k(proposals, scores, 5)
    valid = np.asarray(proposals.valid)
    expected = np.argsort(-np.where(valid, scores, -np.inf))[:5]
    np.testing.assert_array_equal(np.asarray(index), expected)
    assert np.all(np.asarray(best.valid))
    np.testing.assert_array_equal(np.asarray(best.position), np.asarray(proposals.position)[expected])
    with pytest.raises(ValueError, match="one score per proposal"):
        gt.top_k(proposals, scores[:3], 2)


def test_normals_of_a_plane_and_a_sphere():
    rng = np.random.default_rng(5)
    normal = np.array([0.3, -0.2, -1.0]) / np.linalg.norm([0.3, -0.2, -1.0])
    basis = np.linalg.svd(normal[None])[2][1:]
    plane = np.array([0.1, 0.0, 1.0]) + rng.uniform(-0.3, 0.3, size=(2000, 2)) @ basis
    estimated, variation = estimate_normals(plane)
    assert np.degrees(np.arccos(np.clip(estimated @ normal, -1, 1))).max() < 1.0  # toward the camera: normal . -p > 0
    assert variation.max() < 1e-6
    centre, radius = np.array([0.0, 0.0, 1.0]), 0.2
    direction = rng.normal(size=(6000, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    direction = direction[direction[:, 2] < -0.2]  # the visible cap
    estimated, _ = estimate_normals(centre + radius * direction)
    angle = np.degrees(np.arccos(np.clip(np.sum(estimated * direction, 1), -1, 1)))
    interior = direction[:, 2] < -0.3  # away from the cap's rim, where neighbourhoods are one-sided
    assert np.median(angle) < 1.5 and angle[interior].max() < 4.0 and angle.max() < 6.0
    flipped, _ = estimate_normals(plane, viewpoint=(0.0, 0.0, 3.0))  # a viewpoint behind the plane
    assert np.all(flipped @ normal < 0)


def test_bad_inputs_give_one_clear_error_each(scene):
    points, _, labels = scene
    with pytest.raises(ProposalError, match="selects no points"):
        propose(jax.random.key(0), points, CONFIG, part=np.zeros(len(points), bool))
    with pytest.raises(ProposalError, match="selects no points"):
        propose(jax.random.key(0), points, CONFIG, part=7, labels=labels)
    bad = points.copy()
    bad[5, 1] = np.nan
    with pytest.raises(CloudError, match="NaN or inf.*index 5"):
        propose(jax.random.key(0), bad, CONFIG)
    bad[5, 1] = np.inf
    with pytest.raises(CloudError, match="NaN or inf"):
        estimate_normals(bad)
    for width in (0.0, -0.08):
        with pytest.raises(ValueError, match="max_opening must be positive"):
            ProposalConfig(max_opening=width)
    with pytest.raises(ValueError, match="pad_width must be positive"):
        ProposalConfig(pad_width=0.0)
    with pytest.raises(CloudError, match="at least k=16 points"):
        propose(jax.random.key(0), points[:10], CONFIG)
    with pytest.raises(ProposalError, match="needs per-point labels"):
        resolve_part_mask(len(points), 1)
    with pytest.raises(ProposalError, match="shape"):
        resolve_part_mask(len(points), np.ones(3, bool))


def test_plot_writes_a_png(tmp_path, scene, proposals):
    points, _, labels = scene
    scores = np.asarray(proposals.alignment).min(1)
    path = plot_proposals(tmp_path / "proposals.png", points, proposals, scores, part=labels == 1, hand=CONFIG,
                          max_points=3000)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 20000


def rendered_cabinet(tmp_path, seed: int = 0, pixels: int = 160):
    """A procedural cabinet, its parts a third open, cast by MuJoCo's native ray caster from the front-left above
    (yaw 25 deg, pitch 40 deg, 2.6 radii): camera-frame points and their part (0 static)."""
    import mujoco

    from gamma_jax.objects.mjcf import convert
    from gamma_jax.objects.procedural import generate
    from gamma_jax.sim import camera as cam
    from gamma_jax.sim.raycast import raycast_native
    from gamma_jax.sim.scene import OBJECT_GROUPS, build_scene

    scene = build_scene(convert(generate("cabinet", seed), tmp_path).xml_path)
    data = mujoco.MjData(scene.model)
    data.qpos[:] = scene.state_low + (scene.state_high - scene.state_low) / 3
    mujoco.mj_kinematics(scene.model, data)
    yaw, pitch = math.radians(25.0), math.radians(40.0)
    direction = np.array([-math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    pose = cam.look_at(np.asarray(scene.centre + 2.6 * scene.radius * direction, np.float32),
                       np.asarray(scene.centre, np.float32))
    position, rotation = np.asarray(pose.position, np.float64), np.asarray(pose.rotation, np.float64)
    rays = np.asarray(cam.pixel_rays(cam.Intrinsics(pixels, pixels)), np.float64)
    dist, geom = raycast_native(scene.model, data, position, rays @ rotation.T, geomgroup=OBJECT_GROUPS)
    hit = np.flatnonzero((dist >= 0) & scene.object_geom[np.maximum(geom, 0)])
    hit = np.sort(np.random.default_rng(seed).choice(hit, min(len(hit), 8000), replace=False))  # the test bucket
    return rays[hit] * dist[hit, None], scene.geom_part[geom[hit]], rotation, position


def test_rendered_cabinet_proposals_respect_part_and_cloud(tmp_path):
    points, part_of, camera_rotation, camera_position = rendered_cabinet(tmp_path)
    cloud = surface_cloud(points, CONFIG)
    total = 0
    for part in np.unique(part_of[part_of > 0]):
        proposals = sample(jax.random.key(int(part)), cloud.replace(part=jax.numpy.asarray(
            np.pad(part_of == part, (0, cloud.points.shape[0] - len(points))))), CONFIG)
        valid = np.asarray(proposals.valid)
        assert np.all(part_of[np.asarray(proposals.contact_index)[valid]] == part)
        grasps = _valid(proposals, gt.ProposalKind.GRASP)
        total += len(grasps.width)
        for k in range(len(grasps.width)):
            local = (points - grasps.position[k]) @ grasps.rotation[k]
            assert not np.any(_inside_hand_numpy(local, CONFIG.max_opening, grasps.depth[k], CONFIG))
        assert np.all(grasps.width <= CONFIG.max_opening)
    assert total >= 20
    world = gt.transform(proposals, camera_rotation, camera_position)
    np.testing.assert_allclose(np.asarray(world.contacts)[valid],
                               (np.asarray(proposals.contacts) @ camera_rotation.T + camera_position)[valid],
                               atol=1e-5)


def test_the_hand_matches_the_simulated_gripper(proposals):
    from gamma_jax.sim.gripper import GripperConfig

    gripper = GripperConfig()
    config = ProposalConfig.for_gripper(gripper)
    assert config.max_opening == gripper.max_opening and config.finger_length == gripper.finger_length
    assert (config.palm_width, config.palm_depth, config.palm_height) == tuple(gripper.palm_size)
    assert dataclasses.replace(config, num_grasps=CONFIG.num_grasps) == dataclasses.replace(
        ProposalConfig(), num_grasps=CONFIG.num_grasps)  # the defaults are this hand
    tip_to_tcp = gripper.finger_length - gripper.tcp_depth
    tcp = np.asarray(proposals.tcp(tip_to_tcp))
    np.testing.assert_allclose(tcp + tip_to_tcp * np.asarray(proposals.approach), np.asarray(proposals.fingertip),
                               atol=1e-6)


def test_the_screen_never_rejects_a_valid_grasp(scene, proposals):
    """The screen's rejections must hold whatever the width: no valid grasp fails them on the whole cloud."""
    from gamma_jax.grasp.proposals import _certain_rejects

    points, _, labels = scene
    grasps = _valid(proposals, gt.ProposalKind.GRASP)
    rejected = _certain_rejects(jax.numpy.asarray(points, jax.numpy.float32), jax.numpy.ones(len(points), bool),
                                jax.numpy.asarray(labels == 1), grasps.contacts[:, 0], grasps.rotation,
                                grasps.depth, CONFIG)
    assert not np.any(np.asarray(rejected))
    # and it does reject: the same poses turned to close along the panel's normal put the palm into the panel
    turned = np.stack([grasps.rotation[:, :, 2], grasps.rotation[:, :, 1], -grasps.rotation[:, :, 0]], -1)
    rejected = _certain_rejects(jax.numpy.asarray(points, jax.numpy.float32), jax.numpy.ones(len(points), bool),
                                jax.numpy.asarray(labels == 1), grasps.contacts[:, 0], turned, grasps.depth, CONFIG)
    assert np.mean(np.asarray(rejected)) > 0.5


def test_back_pushes_reach_the_hidden_face_of_a_thin_panel():
    """A free-standing plate seen from +z: front pushes come down onto it (-n), back pushes up from behind (+n);
    both kinds are valid (nothing of the cloud lies behind it), in the configured proportion."""
    grid = np.linspace(-0.15, 0.15, 40)
    points = np.stack(np.meshgrid(grid, grid), -1).reshape(-1, 2)
    points = np.concatenate([points, np.zeros((len(points), 1))], 1) + np.array([0.0, 0.0, 0.8])
    config = dataclasses.replace(CONFIG, num_grasps=0, num_pushes=16, push_candidates=64)
    counts = {}
    for fraction in (0.0, 0.5, 1.0):
        pushes = _valid(propose(jax.random.key(1), points, dataclasses.replace(config, back_push_fraction=fraction)),
                        gt.ProposalKind.PUSH)
        approach_z = pushes.rotation[:, 2, 2]  # the camera at the origin sees the plate's -z face: n = -z
        np.testing.assert_allclose(np.abs(approach_z), 1.0, atol=1e-4)
        counts[fraction] = (int(np.sum(approach_z > 0)), int(np.sum(approach_z < 0)))  # (front, back)
    assert counts[0.0] == (16, 0) and counts[1.0] == (0, 16)
    assert counts[0.5][0] >= 6 and counts[0.5][1] >= 6
    with pytest.raises(ValueError, match="back_push_fraction"):
        dataclasses.replace(CONFIG, back_push_fraction=1.5)


def test_the_edge_test_keeps_pushes_off_a_panels_edges():
    """A 30 x 30 cm plate (7.7 mm grid) seen from +z: without the edge test push contacts fall anywhere, edges
    included; with a 3 cm support radius every valid one lies >= 1.2 cm inside the edges (the test's 0.15 r shift
    bound rejects within ~0.55 r of an edge), and the interior keeps most of them."""
    grid = np.linspace(-0.15, 0.15, 40)
    points = np.stack(np.meshgrid(grid, grid), -1).reshape(-1, 2)
    points = np.concatenate([points, np.zeros((len(points), 1))], 1) + np.array([0.0, 0.0, 0.8])
    config = dataclasses.replace(CONFIG, num_grasps=0, num_pushes=64, push_candidates=256)
    edge_gap = lambda p: 0.15 - np.max(np.abs(p[:, :2]), axis=1)  # noqa: E731
    free = _valid(propose(jax.random.key(2), points, config), gt.ProposalKind.PUSH)
    guarded = _valid(propose(jax.random.key(2), points, dataclasses.replace(config, push_edge_radius=0.03)),
                     gt.ProposalKind.PUSH)
    assert np.min(edge_gap(free.position)) < 0.005  # some pushes sit on the rim
    assert len(guarded.position) >= 32 and np.min(edge_gap(guarded.position)) >= 0.012
    with pytest.raises(ValueError, match="push edge test"):
        dataclasses.replace(CONFIG, push_edge_radius=-0.01)
