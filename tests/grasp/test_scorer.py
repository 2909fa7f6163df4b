"""The part-aware affordance scorer: it learns a rule that lives in its features, round-trips its checkpoint, and
refuses malformed inputs."""

import numpy as np
import pytest

from gamma_jax.grasp.features import ScorerInputs, motion_tangent
from gamma_jax.grasp.local import LOCAL_WIDTH
from gamma_jax.grasp.scorer import ScorerConfig, evaluate_scores, load_scorer, save_scorer, score, train_scorer
from gamma_jax.types import JointType


def _random_inputs(rng, count, global_width=16, part_width=8):
    rotation = np.stack([np.linalg.qr(rng.normal(size=(3, 3)))[0] for _ in range(count)]).astype(np.float32)
    axis = rng.normal(size=(count, 3))
    axis /= np.linalg.norm(axis, axis=1, keepdims=True)
    return ScorerInputs(
        global_feature=rng.normal(size=(count, global_width)).astype(np.float32),
        part_feature=rng.normal(size=(count, part_width)).astype(np.float32),
        joint_type=rng.choice([int(JointType.REVOLUTE), int(JointType.PRISMATIC)], size=count).astype(np.int32),
        axis=axis.astype(np.float32), origin=rng.normal(scale=0.3, size=(count, 3)).astype(np.float32),
        part_centre=rng.normal(scale=0.1, size=(count, 3)).astype(np.float32),
        position=rng.normal(scale=0.3, size=(count, 3)).astype(np.float32), rotation=rotation,
        width=rng.uniform(0.01, 0.08, size=count).astype(np.float32), scale=np.full(count, 0.6, np.float32),
        local=rng.normal(size=(count, LOCAL_WIDTH)).astype(np.float32))


def _rule(inputs):
    """A physically shaped label: the grasp succeeds when the closing axis is across the motion direction."""
    tangent = np.asarray(motion_tangent(inputs.joint_type, inputs.axis, inputs.origin, inputs.position))
    closing = np.asarray(inputs.rotation)[:, :, 0]
    return (np.abs(np.sum(closing * tangent, -1)) < 0.5).astype(np.float32)


@pytest.mark.slow
def test_scorer_learns_a_feature_rule_and_round_trips(tmp_path):
    rng = np.random.default_rng(0)
    train, val = _random_inputs(rng, 768), _random_inputs(rng, 256)
    config = ScorerConfig(epochs=25, batch_size=64, learning_rate=3e-3)
    seen = []
    params, history = train_scorer(config, train, _rule(train), val_inputs=val, val_labels=_rule(val),
                                   progress_fn=lambda epoch, metrics: seen.append(epoch))
    assert seen == list(range(1, 26))
    assert history[-1]["loss"] < 0.6 * history[0]["loss"]
    assert history[-1]["val_roc_auc"] > 0.9
    folder = save_scorer(tmp_path / "scorer", config, params, {"note": "test"})
    loaded_config, loaded = load_scorer(folder, val)
    assert loaded_config == config
    np.testing.assert_allclose(np.asarray(score(config, params, val)), np.asarray(score(loaded_config, loaded, val)),
                               rtol=1e-6)


def test_evaluate_scores_and_bad_inputs():
    metrics = evaluate_scores(np.array([0.9, 0.8, 0.2, 0.1]), np.array([1, 1, 0, 0]))
    assert metrics["roc_auc"] == 1.0 and metrics["accuracy"] == 1.0
    assert evaluate_scores(np.array([0.9, 0.2]), np.array([1, 1]))["roc_auc"] is None
    rng = np.random.default_rng(1)
    inputs = _random_inputs(rng, 8)
    with pytest.raises(ValueError, match="labels must have shape"):
        train_scorer(ScorerConfig(epochs=1), inputs, np.zeros(3))
    bad = inputs.replace(position=np.full((8, 3), np.nan, np.float32))
    with pytest.raises(ValueError, match="position has NaN"):
        train_scorer(ScorerConfig(epochs=1), bad, np.zeros(8))
    with pytest.raises(ValueError, match="ScorerConfig.batch_size"):
        ScorerConfig(batch_size=0)


def test_the_local_branch_learns_what_only_the_local_feature_knows():
    """A label that lives in the local geometry alone (the pads' occupancy): the paper's three features cannot see
    it, the f_lg branch can."""
    rng = np.random.default_rng(2)
    train, val = _random_inputs(rng, 2048), _random_inputs(rng, 256)
    rule = lambda inputs: (np.asarray(inputs.local)[:, :8].sum(1) > 0).astype(np.float32)  # noqa: E731
    aucs = {}
    for width in (0, 16):
        config = ScorerConfig(epochs=10, batch_size=128, learning_rate=3e-3, local_width=width)
        _, history = train_scorer(config, train, rule(train), val_inputs=val, val_labels=rule(val))
        aucs[width] = history[-1]["val_roc_auc"]
    assert aucs[16] > 0.8 and aucs[0] < 0.65, aucs
