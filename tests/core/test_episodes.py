"""The episode engine on its own parameters, without the Gymnasium layer."""

import math

import numpy as np
import pytest

from massprops_env.core.episodes import EpisodeBatch, EpisodeParams, RewardParams
from massprops_env.core.estimator import EstimatorSpec, estimate_batch
from massprops_env.core.maneuvers import MANEUVERS
from massprops_env.core.params import GyroParams
from massprops_env.core.plants import PlantDistribution
from massprops_env.core.safer import SaferModel
from massprops_env.core.simulate import simulate_maneuver


def _params(noise_sd=0.0, **overrides) -> EpisodeParams:
    model = SaferModel(gyro=GyroParams(noise_sd=noise_sd))
    fields = {
        "model": model,
        "estimator": EstimatorSpec(),
        "plants": PlantDistribution(model.nominal),
        "plant": "nominal",
        **overrides,
    }
    return EpisodeParams(**fields)


def test_derived_sizes():
    params = _params(decision_interval=0.5, duration=30.0)
    assert params.samples_per_step == 25 and params.max_steps == 60


def test_triple_spin_up_through_the_engine_equals_the_batch_estimator():
    """The engine's step (jets, RK4, rows, block fold, solve) gives the estimate of the batch
    LSE on the simulator's record of the same maneuver: one core, two callers."""
    params = _params()
    engine = EpisodeBatch(params, 1)
    engine.reset([0], [np.random.default_rng(0)])
    commands = MANEUVERS["triple"].command_per_interval(params.decision_interval)
    for command in commands:
        out = engine.step(np.array([command]))
    assert out.truncated[0] and not out.terminated[0]
    record = simulate_maneuver(MANEUVERS["triple"], params.model.nominal, model=params.model)
    batch = estimate_batch(EstimatorSpec(), record.dt, record.measured, record.moment_cm)
    np.testing.assert_allclose(engine.theta_hat, batch.theta, rtol=1e-9)
    np.testing.assert_allclose(engine.w_true, record.true_rates[:, -1], rtol=1e-12)
    assert engine.jet_seconds[0] == pytest.approx(30.0)


def test_the_return_is_a_function_of_the_final_cond_and_error():
    reward = RewardParams(cond_weight=0.7, error_weight=1.3)
    params = _params(noise_sd=math.radians(0.1), reward=reward)
    engine = EpisodeBatch(params, 1)
    engine.reset([0], [np.random.default_rng(0)])
    total = 0.0
    for command in MANEUVERS["triple"].command_per_interval(1.0):
        total += engine.step(np.array([command])).reward[0]
    expected = 0.7 * (reward.log10_cond_cap - math.log10(engine.cond[0]))
    final_error = engine.eps[0, 0]
    assert final_error > reward.error_floor_percent  # not clipped
    expected += 1.3 * (math.log10(reward.error_cap_percent) - math.log10(final_error))
    assert total == pytest.approx(expected, rel=1e-9)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"plant": "random"}, "plant='random'"),
        ({"action_mode": "continuous"}, "action_mode='continuous'"),
        ({"decision_interval": 0.015}, "decision_interval=0.015: must be a whole number"),
        ({"duration": 60.5}, "duration=60.5: must be a whole number"),
        ({"rate_limit": 0.0}, "rate_limit=0.0: must be positive"),
        ({"jet_budget": -1.0}, "jet_budget=-1.0"),
        ({"n_substeps": 0}, "n_substeps=0"),
    ],
)
def test_bad_params_name_the_field(overrides, message):
    with pytest.raises(ValueError, match=message):
        _params(**overrides)


def test_bad_reward_params_name_the_field():
    with pytest.raises(ValueError, match="error_floor_percent"):
        RewardParams(error_floor_percent=200.0)
    with pytest.raises(ValueError, match="cond_weight=-1"):
        RewardParams(cond_weight=-1)
