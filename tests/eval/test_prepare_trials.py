"""Trials of one object prepared as one batch (one renderer call, one network call) give what preparing them one by
one gives: the same clouds, the same chosen part and grasp."""

from __future__ import annotations

import dataclasses
import tempfile
from pathlib import Path

import jax
import numpy as np
import pytest

from gamma_jax import configs
from gamma_jax.data.generate import render_samples, render_scene, view_keys
from gamma_jax.eval.manipulation import ManipBenchConfig, choice_stream, prepare_trial_details, prepare_trials
from gamma_jax.grasp.proposals import ProposalConfig
from gamma_jax.manip.tasks import parse_tasks, sample_trial
from gamma_jax.objects.mjcf import convert
from gamma_jax.objects.procedural import generate
from gamma_jax.sim.gripper import GripperConfig, build_gripper_scene
from gamma_jax.sim.scene import SceneError

CHEAP = ManipBenchConfig(trials=1, proposal=ProposalConfig(num_grasps=32, grasp_candidates=256, grasp_screened=128,
                                                           num_pushes=16, push_candidates=64))
CHEAP_DEVICE = dataclasses.replace(CHEAP, proposal=dataclasses.replace(CHEAP.proposal, device_batch=True))


@pytest.fixture(scope="module")
def cabinet_scene():
    with tempfile.TemporaryDirectory() as work:
        result = convert(generate("cabinet", 0), Path(work) / "cabinet")
        yield build_gripper_scene(result.xml_path, GripperConfig.cpu())


def render_config(points=2048):
    return dataclasses.replace(configs.get("render", "cpu"), num_points=points)


def small_predictor():
    """The shipped cpu-preset network (2048 points): the batching under test is the same for any network, and this
    one compiles and runs in a fraction of the default's time on a CPU."""
    from gamma_jax.assets import checkpoint
    from gamma_jax.infer.predict import load_predictor

    return load_predictor(checkpoint("gamma_cpu"))


def predictor_and_fresh_scorer(seed: int):
    """The small predictor and an untrained scorer for its features (its scores differ from grasp to grasp)."""
    from gamma_jax.grasp.features import example_inputs
    from gamma_jax.grasp.scorer import ScorerConfig, init_scorer

    predictor = small_predictor()
    net, config = predictor.net_config, ScorerConfig.cpu()
    example = example_inputs(net.sa_levels[-1].out_features, net.head_width)
    return predictor, (config, init_scorer(config, example, jax.random.key(seed)))


def draw_trials(gscene, tasks: str, seed: int, first_key: int, stream_seed: int) -> list:
    """One drawn trial a task on the scene: (task, setup, key, choice stream) tuples, as `run_object` draws them."""
    scene, model = gscene.scene, gscene.model
    adr = model.jnt_qposadr[scene.part_joints]
    rng = np.random.default_rng(seed)
    drawn = []
    for t, task in enumerate(parse_tasks(tasks)):
        setup = sample_trial(rng, task, scene.part_type, adr, scene.state_low, scene.state_high, model.qpos0,
                             2 * scene.radius)
        assert setup is not None, task.name
        drawn.append((task, setup, jax.random.key(first_key + t), choice_stream(stream_seed, t, 0)))
    return drawn


def test_render_samples_gives_each_key_the_cloud_render_scene_gives_it(cabinet_scene):
    scene = cabinet_scene.scene
    states = np.stack([scene.model.qpos0, (scene.state_low + scene.state_high) / 2])
    keys = [jax.random.key(3), jax.random.key(4)]
    batch = render_samples(scene, jax.numpy.concatenate([view_keys(k, 1) for k in keys]), states, render_config())
    for i, key in enumerate(keys):
        one = render_scene(scene, key, 1, 1, render_config(), joint_states=states[i:i + 1])
        np.testing.assert_allclose(batch["points"][i], one["points"][0], atol=1e-5)
        np.testing.assert_array_equal(batch["instance"][i], one["instance"][0])
        np.testing.assert_allclose(batch["camera_position"][i], one["camera_position"][0], atol=1e-6)


def test_render_samples_names_a_key_count_mismatch_and_a_state_outside_the_limits(cabinet_scene):
    scene = cabinet_scene.scene
    with pytest.raises(ValueError, match="2 keys for 1 joint states"):
        render_samples(scene, view_keys(jax.random.key(0), 2), scene.model.qpos0[None], render_config())
    bad = scene.state_high + 1.0
    with pytest.raises(SceneError, match="outside its limits"):
        render_samples(scene, view_keys(jax.random.key(0), 1), bad[None], render_config())


@pytest.mark.slow
@pytest.mark.parametrize("config", [CHEAP, CHEAP_DEVICE], ids=["host", "device-batch"])
def test_a_batch_of_trials_is_prepared_as_one_by_one(cabinet_scene, config):
    """Host proposals (cloud by cloud) and the device batch (one program, padded from 3 trials to 4) alike."""
    predictor = small_predictor()
    render = render_config(predictor.net_config.num_points)
    drawn = draw_trials(cabinet_scene, "push-door,push-drawer,pull-drawer", seed=5, first_key=10, stream_seed=0)
    batch = prepare_trials(drawn, cabinet_scene, predictor, None, render, "no-affordance", config)
    assert len(batch) == len(drawn)
    for t, (task, setup, key, _) in enumerate(drawn):
        one = prepare_trial_details(task, setup, cabinet_scene, predictor, None, render, key, "no-affordance", config,
                                    choice_stream(0, t, 0))
        np.testing.assert_allclose(batch[t].arrays["points"], one.arrays["points"], atol=1e-5)
        assert batch[t].record["failure"] == one.record["failure"], task.name
        if not one.record["failure"]:
            assert batch[t].index == one.index
            np.testing.assert_allclose(batch[t].record["position"], one.record["position"], atol=1e-4)
            np.testing.assert_allclose(batch[t].record["axis"], one.record["axis"], atol=1e-3)
            contact = int(np.asarray(batch[t].proposals.contact_index)[batch[t].index, 0])
            assert contact in set(batch[t].part.point_indices.tolist())  # the chosen contact is on the chosen part
    assert sum(not b.record["failure"] for b in batch) >= 1  # something was prepared, not every trial failed
    # the gpu preset is the device batch; the cpu preset proposes cloud by cloud
    assert ManipBenchConfig.gpu().proposal.device_batch and not ManipBenchConfig.cpu().proposal.device_batch


@pytest.mark.slow
def test_device_clustering_of_the_batch_chooses_what_the_host_chooses(cabinet_scene):
    """`--infer gpu`: the batch's clouds clustered in one device call (with the DBSCAN-made split) give each trial
    the part, failure and grasp that the host clusterer with the same settings gives it."""
    from gamma_jax.infer import gpu_config
    predictor = small_predictor()
    render = render_config(predictor.net_config.num_points)
    drawn = draw_trials(cabinet_scene, "push-door,pull-door,pull-drawer", seed=7, first_key=20, stream_seed=1)
    device = prepare_trials(drawn, cabinet_scene, predictor, None, render, "no-affordance", CHEAP, gpu_config())
    host = prepare_trials([(t, s, k, choice_stream(1, i, 0)) for i, (t, s, k, _) in enumerate(drawn)], cabinet_scene,
                          predictor, None, render, "no-affordance", CHEAP,
                          dataclasses.replace(gpu_config(), clusterer="sklearn"))
    for ours, theirs in zip(device, host):
        assert ours.record["failure"] == theirs.record["failure"]
        assert len(ours.estimate.parts) == len(theirs.estimate.parts)
        for a, b in zip(ours.estimate.parts, theirs.estimate.parts):
            np.testing.assert_array_equal(a.point_indices, b.point_indices)
        if not theirs.record["failure"]:
            assert ours.index == theirs.index
            np.testing.assert_allclose(ours.record["position"], theirs.record["position"], atol=1e-4)
    assert sum(not d.record["failure"] for d in device) >= 1


@pytest.mark.slow
def test_a_group_of_objects_is_prepared_as_each_object_alone(cabinet_scene):
    """`prepare_groups`: two objects' trials through one network call, one sampler (device batch) and one scorer
    program (a fresh scorer, the full variant) give each object what `prepare_trials` gives it alone: the same
    scores and grasps. (Batched scores against one trial's alone: `tests/grasp/test_batch.py`.)"""
    from gamma_jax.eval.prepare import prepare_groups

    predictor, scorer = predictor_and_fresh_scorer(seed=2)
    render = render_config(predictor.net_config.num_points)
    with tempfile.TemporaryDirectory() as work:
        microwave = build_gripper_scene(convert(generate("microwave", 1), Path(work) / "m").xml_path,
                                        GripperConfig.cpu())
        groups = [(draw_trials(cabinet_scene, "pull-door,push-drawer", seed=3, first_key=40, stream_seed=3),
                   cabinet_scene),
                  (draw_trials(microwave, "pull-door,push-door", seed=4, first_key=50, stream_seed=4), microwave)]
        together = prepare_groups(groups, predictor, scorer, render, "full", CHEAP_DEVICE)
        assert [len(rows) for rows in together] == [2, 2]
        prepared = scored = 0
        for (drawn, gscene), rows in zip(groups, together):
            fresh = [(t, s, k, choice_stream(0, 0, 0)) for t, s, k, _ in drawn]  # "full" draws nothing from these
            alone = prepare_trials(fresh, gscene, predictor, scorer, render, "full", CHEAP_DEVICE)
            for ours, theirs in zip(rows, alone):
                assert ours.record["failure"] == theirs.record["failure"]
                if not theirs.record["failure"]:
                    prepared += 1
                    assert ours.index == theirs.index
                    np.testing.assert_allclose(ours.scores, theirs.scores, atol=1e-5)
                    np.testing.assert_allclose(ours.record["position"], theirs.record["position"], atol=1e-4)
                    if ours.record["task"].startswith("pull"):  # the scorer's grasps: scores that tell them apart
                        scored += 1
                        assert np.ptp(ours.scores[np.asarray(ours.proposals.valid)]) > 1e-4
        assert prepared >= 2 and scored >= 1
