"""The test-time permutation ensemble: the mean over orderings, put back in the cloud's own order, deterministic."""

from __future__ import annotations

import jax
import numpy as np
import pytest

from gamma_jax.infer.predict import Predictor
from gamma_jax.model.network import init_model
from tests.helpers.tiny import tiny_net


@pytest.fixture(scope="module")
def tiny_predictors():
    net = tiny_net()
    variables = init_model(net, jax.random.key(3))
    return net, Predictor(net, variables, "test"), Predictor(net, variables, "test", permutations=3)


def test_ensemble_is_the_mean_over_orderings_in_the_clouds_order(tiny_predictors):
    net, single, ensemble = tiny_predictors
    rng = np.random.default_rng(0)
    clouds = rng.uniform(-0.4, 0.4, (2, net.num_points, 3)).astype(np.float32)
    out = ensemble(clouds)
    first = single(clouds)
    # the orderings the ensemble uses, rebuilt the same way: each run on its ordering, its outputs put back
    orders = [np.arange(net.num_points)] + [np.asarray(jax.random.permutation(
        jax.random.fold_in(jax.random.key(0), k), net.num_points)) for k in (1, 2)]
    runs = []
    for order in orders:
        run = single(clouds[:, order])
        inverse = np.argsort(order)
        runs.append((np.asarray(run.seg_logits)[:, inverse], np.asarray(run.direction)[:, inverse]))
    seg = np.mean([r[0] for r in runs], axis=0)
    direction = np.mean([r[1] for r in runs], axis=0)
    np.testing.assert_allclose(out.seg_logits, seg, atol=2e-5)
    np.testing.assert_allclose(out.direction, direction, atol=2e-5)
    np.testing.assert_array_equal(out.offset, first.offset)  # lengths stay the first ordering's
    np.testing.assert_array_equal(out.projection, first.projection)
    assert not np.allclose(out.seg_logits, first.seg_logits)  # the orderings do differ
    np.testing.assert_array_equal(ensemble(clouds).seg_logits, out.seg_logits)  # deterministic


def test_bad_permutation_counts_are_refused(tiny_predictors):
    net, single, _ = tiny_predictors
    for bad in (0, -1, 2.0, True):
        with pytest.raises(ValueError, match="Predictor.permutations must be an int >= 1"):
            Predictor(net, single.variables, "test", permutations=bad)
