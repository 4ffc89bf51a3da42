"""The validation during training: the score on the validation plants, its history and plot."""

import dataclasses

import numpy as np
import pytest

from agents.config import load_train_config
from agents.rollout import CoastPolicy, ScriptedPolicy, rollout
from agents.validation import HISTORY_KEYS, Validator, mean_log, write_training_curve


def _config(path="configs/train/inertia.yaml", n_episodes=4, **env_kwargs):
    config = load_train_config(path, {"env_kwargs": env_kwargs} if env_kwargs else None)
    return dataclasses.replace(config, eval=dataclasses.replace(config.eval, n_episodes=n_episodes))


def test_mean_log_is_log10_or_the_mean_of_two_and_floors_zero():
    np.testing.assert_allclose(mean_log(np.array([10.0, 0.1]), None), [1.0, -1.0])
    np.testing.assert_allclose(mean_log(np.array([10.0]), np.array([1000.0])), [2.0])
    assert mean_log(np.array([0.0]), None)[0] == -12.0  # a zero error is finite


def test_the_score_is_the_median_log_error_and_a_violation_counts_as_100_percent(tmp_path):
    config = _config(rate_limit_deg_s=15.0)  # the triple spin-up passes 15 deg/s
    validator = Validator(config, tmp_path)
    record, improved = validator.evaluate(ScriptedPolicy("triple"), timesteps=123)
    assert set(record) == set(HISTORY_KEYS) and record["timesteps"] == 123
    assert improved and validator.best == record["score"]
    assert record["score"] == 2.0  # every plant over the limit: log10(100 %)
    assert validator.rate_violations == config.eval.n_episodes
    assert np.isnan(record["eps_R_median"]) and np.isnan(record["crlb_I_median"])


def test_the_best_model_is_the_lowest_score_and_the_history_is_appended(tmp_path):
    config = _config()
    validator = Validator(config, tmp_path)
    first, improved = validator.evaluate(ScriptedPolicy("triple"), timesteps=0)
    results = rollout(ScriptedPolicy("triple"), validator.env, seed=config.eval.seed)
    assert improved
    assert first["score"] == pytest.approx(float(np.median(np.log10(results.eps_I))), rel=1e-12)
    assert first["eps_I_median"] == float(np.median(results.eps_I))
    again, improved = validator.evaluate(ScriptedPolicy("triple"), timesteps=10)
    assert again["score"] == first["score"] and not improved  # the same plants, no better
    worse, improved = validator.evaluate(CoastPolicy(), timesteps=20)
    assert worse["score"] > first["score"] and not improved
    history = np.load(tmp_path / "evaluations.npz")
    assert set(history.files) == set(HISTORY_KEYS)
    np.testing.assert_array_equal(history["timesteps"], [0, 10, 20])
    assert np.all(np.diff(history["wall_seconds"]) >= 0)


def test_the_validation_of_a_crlb_run_scores_its_cramer_rao_bound(tmp_path):
    config = _config("configs/train/inertia_information.yaml")
    validator = Validator(config, tmp_path)
    record, _ = validator.evaluate(ScriptedPolicy("triple"), timesteps=0)
    results = rollout(ScriptedPolicy("triple"), validator.env, seed=config.eval.seed)
    expected = float(np.median(np.log10(results.crlb_I)))
    assert record["score"] == pytest.approx(expected, rel=1e-12)
    assert record["crlb_I_median"] == float(np.median(results.crlb_I))


def test_the_validation_of_a_posterior_run_scores_its_posterior_bound(tmp_path):
    """A "posterior" run keeps the model whose validation plants have the lowest median of
    the mean log10 posterior bound (what the reward pays), and the history records it."""
    config = _config("configs/train/flight_information.yaml")
    validator = Validator(config, tmp_path)
    record, improved = validator.evaluate(ScriptedPolicy("triple"), timesteps=0)
    results = rollout(ScriptedPolicy("triple"), validator.env, seed=config.eval.seed)
    expected = 0.5 * (np.log10(results.posterior_I) + np.log10(results.posterior_shape))
    assert improved and record["score"] == pytest.approx(float(np.median(expected)), rel=1e-12)
    assert record["posterior_I_median"] == pytest.approx(float(np.median(results.posterior_I)))
    assert 0.8 < record["posterior_I_median"] < 2.0  # near the thrust prior, not the clean bound
    history = np.load(tmp_path / "evaluations.npz")
    assert history["posterior_shape_median"][0] == record["posterior_shape_median"]


def test_the_training_curve_is_drawn_from_the_history(tmp_path):
    config = _config(n_episodes=2)
    assert write_training_curve(tmp_path, config) is None  # nothing validated yet
    validator = Validator(config, tmp_path)
    validator.evaluate(ScriptedPolicy("triple"), timesteps=0)
    validator.evaluate(ScriptedPolicy("single"), timesteps=100)
    out = write_training_curve(tmp_path, config)
    assert out == tmp_path / "training_curve.png"
    assert out.read_bytes().startswith(b"\x89PNG")
