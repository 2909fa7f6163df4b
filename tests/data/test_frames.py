"""The gravity-levelled input frame: rotations are proper, up becomes +z, and a level-frame network's outputs come
back to the camera frame exactly."""

import dataclasses

import jax
import numpy as np
import pytest

from gamma_jax.data.frames import arrays_in_frame, input_rotation, level_rotation, up_in_camera
from gamma_jax.data.loader import from_arrays, in_input_frame
from gamma_jax.sim.camera import look_at


@pytest.fixture(scope="module")
def level_net(tmp_path_factory):
    """(config, fresh variables, checkpoint folder) of an untrained 512-point level-frame cpu network, shared by the
    two predictor tests: one init, and the checkpoint-loaded predictor compiles once for both of them."""
    from gamma_jax.model.config import cpu_config
    from gamma_jax.model.network import init_model
    from gamma_jax.training.checkpoint import save_inference_checkpoint

    net = dataclasses.replace(cpu_config(), num_points=512, input_frame="level")
    variables = init_model(net, jax.random.key(0))
    checkpoint = save_inference_checkpoint(tmp_path_factory.mktemp("level") / "level", net, variables, {"test": 1})
    return net, variables, checkpoint


def random_cameras(count, seed=0):
    rng = np.random.default_rng(seed)
    poses = []
    for _ in range(count):
        yaw, pitch, dist = rng.uniform(-np.pi / 2, np.pi / 2), rng.uniform(np.pi / 6, np.pi / 3), rng.uniform(1, 3)
        position = dist * np.array([-np.cos(pitch) * np.cos(yaw), np.cos(pitch) * np.sin(yaw), np.sin(pitch)])
        poses.append(np.asarray(look_at(jax.numpy.asarray(position), jax.numpy.zeros(3)).rotation, np.float64))
    return np.stack(poses)


def test_level_rotation_is_proper_and_puts_up_on_z():
    rotations = random_cameras(16)
    level = level_rotation(up_in_camera(rotations))
    np.testing.assert_allclose(level @ np.swapaxes(level, -1, -2), np.broadcast_to(np.eye(3), level.shape), atol=1e-12)
    np.testing.assert_allclose(np.linalg.det(level), 1.0, atol=1e-12)
    # world up, seen from the camera, lands on +z of the level frame
    world_up_in_camera = np.einsum("bij,i->bj", rotations, np.array([0.0, 0.0, 1.0]))
    np.testing.assert_allclose(np.einsum("bij,bj->bi", level, world_up_in_camera), np.tile([0, 0, 1.0], (16, 1)),
                               atol=1e-6)
    # x is the camera's forward direction, levelled: no up component, and a positive forward one
    assert np.all(level[:, 0, 2] > 0)


def test_vertical_world_lines_are_vertical_in_the_level_frame():
    rotations = random_cameras(8, seed=1)
    for rotation in rotations:
        vertical_in_camera = rotation.T @ np.array([0.0, 0.0, 1.0])
        level = level_rotation(up_in_camera(rotation))
        np.testing.assert_allclose(level @ vertical_in_camera, [0, 0, 1], atol=1e-6)


def test_degenerate_and_bad_up_vectors():
    straight_down_camera = level_rotation(np.array([0.0, 0.0, -1.0]))  # camera looking straight up the up axis
    np.testing.assert_allclose(straight_down_camera @ straight_down_camera.T, np.eye(3), atol=1e-12)
    with pytest.raises(ValueError, match="non-zero"):
        level_rotation(np.zeros(3))
    with pytest.raises(ValueError, match="pass `up`"):
        input_rotation("level", None, (2,))
    with pytest.raises(ValueError, match="input_frame"):
        input_rotation("world", None)
    np.testing.assert_array_equal(input_rotation("camera", None, (2,)), np.broadcast_to(np.eye(3), (2, 3, 3)))


def test_arrays_in_level_frame_keep_lengths_and_labels():
    rng = np.random.default_rng(2)
    samples, points = 3, 50
    arrays = {key: rng.normal(size=(samples, points, 3)).astype(np.float32)
              for key in ("points", "offset", "projection", "direction")}
    arrays.update(cls=rng.integers(0, 3, (samples, points)).astype(np.int8),
                  instance=rng.integers(0, 2, (samples, points)).astype(np.int8),
                  camera_rotation=random_cameras(samples, seed=3).astype(np.float32))
    levelled = arrays_in_frame(arrays, "level")
    for key in ("points", "offset", "projection", "direction"):
        np.testing.assert_allclose(np.linalg.norm(levelled[key], axis=-1), np.linalg.norm(arrays[key], axis=-1),
                                   rtol=1e-5)
    # pairwise geometry is kept: p + v stays the foot of p on the axis, now in the level frame
    rotation = input_rotation("level", up_in_camera(arrays["camera_rotation"]), (samples,))
    np.testing.assert_allclose(levelled["points"] + levelled["projection"],
                               np.einsum("bij,bnj->bni", rotation, arrays["points"] + arrays["projection"]), atol=1e-5)
    data = in_input_frame(from_arrays(arrays), "level")
    assert "camera_rotation" not in data.arrays
    np.testing.assert_allclose(data.arrays["points"], levelled["points"])
    with pytest.raises(ValueError, match="camera_rotation"):
        in_input_frame(from_arrays({k: v for k, v in arrays.items() if k != "camera_rotation"}), "level")


@pytest.mark.slow
def test_level_frame_predictor_returns_camera_frame_outputs(level_net):
    """A level-frame network given a cloud and its up vector equals the same weights run by hand on the levelled
    cloud, with the vector outputs turned back."""
    from gamma_jax.data.normalize import denormalize_lengths, normalize_cloud
    from gamma_jax.infer.predict import load_predictor
    from gamma_jax.model.network import apply_model

    net, variables, checkpoint = level_net
    rng = np.random.default_rng(4)
    cloud = rng.uniform(-0.5, 0.5, (512, 3)).astype(np.float32)
    rotation = random_cameras(1, seed=5)[0]
    up = up_in_camera(rotation)
    predictor = load_predictor(checkpoint)  # the saved weights, as `gamma-jax predict` loads them
    assert predictor.net_config == net
    out = predictor(cloud, up=up)
    level = level_rotation(up).astype(np.float32)
    normalised, _, scale = normalize_cloud(jax.numpy.asarray((cloud @ level.T)[None]))
    manual = apply_model(net, variables, np.asarray(normalised))  # the plain network (jitted) on the levelled cloud
    np.testing.assert_allclose(out.direction, np.asarray(manual.direction[0]) @ level, atol=1e-4)
    np.testing.assert_allclose(out.offset, np.asarray(denormalize_lengths(manual.offset, scale)[0]) @ level,
                               atol=1e-4)
    with pytest.raises(ValueError, match="pass `up`"):
        predictor(cloud)
    with pytest.raises(ValueError, match="shape"):
        predictor(cloud, up=np.ones(2))


def test_predict_command_with_a_level_frame_checkpoint(level_net, tmp_path, capsys):
    """`gamma-jax predict` feeds a level-frame network the up vector from the file's camera_rotation (or --up),
    and says what is missing for a bare cloud."""
    from gamma_jax.cli import main

    _, _, checkpoint = level_net
    rng = np.random.default_rng(6)
    points = rng.uniform(-0.4, 0.4, (512, 3)).astype(np.float32) + np.array([0, 0, 2.0], np.float32)
    np.savez(tmp_path / "cloud.npz", points=points, camera_rotation=random_cameras(1, seed=7)[0])
    assert main(["predict", str(tmp_path / "cloud.npz"), "--checkpoint", str(checkpoint),
                 "--out", str(tmp_path / "p.json")]) == 0
    np.save(tmp_path / "bare.npy", points)
    assert main(["predict", str(tmp_path / "bare.npy"), "--checkpoint", str(checkpoint),
                 "--out", str(tmp_path / "q.json")]) == 2
    assert "pass `up`" in capsys.readouterr().err
    assert main(["predict", str(tmp_path / "bare.npy"), "--checkpoint", str(checkpoint), "--up", "0", "-1", "0",
                 "--out", str(tmp_path / "r.json")]) == 0
