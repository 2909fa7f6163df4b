"""Whole-pipeline throughput of the manipulation benchmark: the first object (all compiles) is left out."""

from __future__ import annotations

import pytest

from gamma_jax.eval.manip_bench import steady_state


def test_steady_state_leaves_out_the_first_object_and_empty_ones():
    timing = [{"trials": 10, "steps": 5000, "seconds": 200.0, "prepare_s": 150.0, "execute_s": 50.0},
              {"trials": 10, "steps": 6000, "seconds": 20.0, "prepare_s": 5.0, "execute_s": 15.0},
              {"trials": 0, "steps": 0, "seconds": 1.0, "prepare_s": 1.0, "execute_s": 0.0},
              {"trials": 20, "steps": 10000, "seconds": 40.0, "prepare_s": 10.0, "execute_s": 30.0}]
    steady = steady_state(timing)
    assert steady["steady_trials_per_minute"] == pytest.approx(60.0 * 30 / 60.0)
    assert steady["steady_prepare_fraction"] == pytest.approx(15.0 / 60.0)
    assert steady["steps_per_trial"] == pytest.approx(16000 / 30)


def test_steady_state_needs_a_second_object():
    assert steady_state([{"trials": 5, "steps": 1, "seconds": 1.0, "prepare_s": 0.5, "execute_s": 0.5}]) == {
        "steady_trials_per_minute": None, "steady_prepare_fraction": None, "steps_per_trial": None}
