"""The open-loop baseline: one jet timeline optimized by the cross-entropy method on training
plants, its plan file and its blind replay (the `tiny_plan` fixture: tests/conftest.py)."""

import json

import numpy as np
import pytest

from agents.openloop import (
    OpenLoopPlan,
    OpenLoopPolicy,
    decision_steps,
    final_scores,
    optimize_openloop,
    resolve_env_kwargs,
)
from agents.rollout import CoastPolicy, RandomPolicy, rollout
from massprops_env.config import ENV_DEFAULTS, FULL_ENV_ID, INERTIA_ENV_ID, EnvConfig
from tests.helpers import HELD_OUT, TINY_OPENLOOP, evaluation_env


def test_resolve_env_kwargs_puts_the_overrides_over_the_registered_defaults():
    kwargs = resolve_env_kwargs(FULL_ENV_ID, {"jet_budget": 12.0})
    assert kwargs == {**ENV_DEFAULTS[FULL_ENV_ID].as_kwargs(), "jet_budget": 12.0}
    with pytest.raises(ValueError, match="env_id='MassProps/Nope-v0': must be one of"):
        resolve_env_kwargs("MassProps/Nope-v0")


def test_decision_steps_read_the_elapsed_fraction_of_the_observations():
    env = evaluation_env(INERTIA_ENV_ID, 2)
    obs, _ = env.reset(seed=HELD_OUT)
    for step in range(3):
        np.testing.assert_array_equal(decision_steps(obs, env.config), [step, step])
        obs, *_ = env.step(np.zeros(2, dtype=np.int64))


def test_openloop_same_seed_same_plan_other_seed_other_plan(tiny_plan):
    again = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, **TINY_OPENLOOP)
    np.testing.assert_array_equal(again.actions, tiny_plan.actions)
    assert again.objective == tiny_plan.objective
    other = optimize_openloop(INERTIA_ENV_ID, {}, seed=4, **TINY_OPENLOOP)
    assert not np.array_equal(other.actions, tiny_plan.actions)


def test_openloop_plan_records_what_it_was_optimized_for(tiny_plan):
    assert tiny_plan.actions.shape == (60,)
    assert tiny_plan.plant_seeds == (900_000, 900_001, 900_002, 900_003)
    assert len(tiny_plan.history) == TINY_OPENLOOP["generations"]
    assert list(tiny_plan.history) == sorted(tiny_plan.history, reverse=True)  # elite kept
    assert tiny_plan.objective == tiny_plan.history[-1]
    assert tiny_plan.env_kwargs["jet_budget"] == 30.0


def test_openloop_replay_respects_budget_and_beats_coast_and_random(tiny_plan):
    env = evaluation_env(INERTIA_ENV_ID, 8)
    plan = rollout(OpenLoopPolicy(tiny_plan), env, seed=HELD_OUT)
    coast = rollout(CoastPolicy(), env, seed=HELD_OUT)
    random = rollout(RandomPolicy(0), env, seed=HELD_OUT)
    assert (plan.jet_seconds <= 30.0).all()
    assert not plan.rate_violation.any()
    assert np.median(plan.eps_I) < np.median(random.eps_I) < np.median(coast.eps_I)


def test_openloop_objective_is_the_median_training_score(tiny_plan):
    env = evaluation_env(INERTIA_ENV_ID, 4)
    results = rollout(OpenLoopPolicy(tiny_plan), env, seed=900_000)
    margin = results.peak_rate_deg_s > 0.95 * env.config.rate_limit_deg_s
    scores = final_scores(env.config, results.eps_I, None, results.rate_violation | margin)
    assert np.median(scores) == pytest.approx(tiny_plan.objective, rel=1e-12)


def test_plan_json_round_trip(tiny_plan, tmp_path):
    path = tmp_path / "plan.json"
    tiny_plan.save(path)
    loaded = OpenLoopPlan.load(path)
    np.testing.assert_array_equal(loaded.actions, tiny_plan.actions)
    assert loaded.to_dict() == tiny_plan.to_dict()
    assert json.loads(path.read_text())["env_id"] == INERTIA_ENV_ID


def test_bad_plans_are_rejected(tiny_plan, tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        OpenLoopPlan.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        OpenLoopPlan.load(tmp_path / "bad.json")
    data = tiny_plan.to_dict()
    with pytest.raises(ValueError, match="shape"):
        OpenLoopPlan.from_dict({**data, "actions": data["actions"][:-1]})
    with pytest.raises(ValueError, match="lie in"):
        OpenLoopPlan.from_dict({**data, "actions": [13] * 60})
    with pytest.raises(ValueError, match="unknown open-loop plan keys"):
        OpenLoopPlan.from_dict({**data, "colour": 1})


def test_openloop_policy_refuses_an_env_of_another_shape(tiny_plan):
    env = evaluation_env(INERTIA_ENV_ID, 2, episode_duration=30.0)
    with pytest.raises(ValueError, match="episode_duration"):
        rollout(OpenLoopPolicy(tiny_plan), env, seed=0)


def test_rate_violations_count_as_the_error_cap():
    config = EnvConfig()
    scores = final_scores(config, np.array([0.1, 0.1]), None, np.array([False, True]))
    np.testing.assert_allclose(scores, [-1.0, 2.0])
    full = final_scores(config, np.array([0.1]), np.array([10.0]), np.array([False]))
    np.testing.assert_allclose(full, [0.0])


def test_openloop_invalid_settings():
    with pytest.raises(ValueError, match="elite"):
        optimize_openloop(INERTIA_ENV_ID, {}, population=4, elite=5)
    with pytest.raises(ValueError, match="env_id"):
        optimize_openloop("MassProps/Nope-v0", {})
