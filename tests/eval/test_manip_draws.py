"""Every manipulation variant runs the same drawn trials: a variant's own random choices (no-affordance's random
proposal) come from each trial's stream, not from the one that draws the trials."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np

from gamma_jax.eval import manipulation
from gamma_jax.eval.manipulation import ManipBenchConfig, PreparedTrial, VARIANTS, run_object
from gamma_jax.manip.tasks import parse_tasks
from gamma_jax.types import JointType


def _scene():
    """Two doors and a drawer on a 0.6 m object: qpos 0-2 the parts, 3-4 stand for the hand's joints."""
    scene = SimpleNamespace(part_type=np.array([JointType.REVOLUTE, JointType.REVOLUTE, JointType.PRISMATIC]),
                            part_joints=np.array([0, 1, 2]), state_low=np.zeros(5),
                            state_high=np.array([1.6, 1.6, 0.3, 0.0, 0.0]))
    model = SimpleNamespace(jnt_qposadr=np.array([0, 1, 2, 3, 4]), qpos0=np.zeros(5))
    return SimpleNamespace(scene=scene, model=model)


def test_every_variant_draws_the_same_trials(monkeypatch):
    seen: dict[str, list] = {}

    def fake_prepare(groups, predictor, scorer, render_config, variant, config, infer):
        assert len(groups) == 1
        trials, prepared = groups[0][0], []
        for task, setup, key, rng in trials:
            if variant == "no-affordance":
                rng.integers(0, 100, size=7)  # a random proposal among seven: consumes the stream it is given
            seen.setdefault(variant, []).append((task.name, setup.part, setup.delta, setup.start,
                                                 int(rng.integers(1 << 30))))
            prepared.append(PreparedTrial({"failure": "not executed in this test", "part": setup.part}))
        return [prepared]

    monkeypatch.setattr(manipulation, "prepare_groups", fake_prepare)
    tasks = parse_tasks("push-door,pull-door,push-drawer,pull-drawer")
    config = ManipBenchConfig.cpu()
    for variant in VARIANTS:
        out = run_object(_scene(), None, None, None, None, tasks, variant, config, seed=7, diagonal=0.6,
                         category="cabinet")
        assert len(out["trials"]) == 4 * config.trials and out["steps"] == 0
    draws = {variant: [row[:4] for row in rows] for variant, rows in seen.items()}
    for variant in VARIANTS:
        assert draws[variant] == draws["full"], variant
    assert len({row[1:3] for row in draws["full"]}) == len(draws["full"])  # distinct draws, not one repeated
    # each trial's own stream differs between trials (a random proposal is not the same index every time)
    assert len({row[4] for row in seen["full"]}) == len(seen["full"])
