"""`EpisodeBatch`: the episode engine on its own parameters, without the Gymnasium layer."""

import math

import numpy as np
import pytest

from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.reward import RewardParams
from massprops_env.core.estimation.lse import EstimatorSpec, estimate_batch
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.simulate import simulate_maneuver
from tests.core.engine.test_params import _params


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


def test_a_shield_over_a_population_that_is_not_positive_definite_is_refused_naming_it():
    from massprops_env.core.physics.params import MassProperties
    from massprops_env.core.world.population import CrewPopulation

    # A "Table 2" far lighter than the segment model: members that are not positive definite.
    light = CrewPopulation(nominal=MassProperties(np.diag([3.0, 3.0, 2.0]), np.zeros(3)))
    params = _params(plant="population", population=light, rate_shield=True)
    with pytest.raises(ValueError, match=r"'crew population'.*not all positive definite"):
        EpisodeBatch(params, 2)
    EpisodeBatch(_params(plant="population", population=light), 2)  # no shield: no claim


def test_the_shield_masks_from_the_simulated_bodys_momentum_and_rate():
    from massprops_env.core.engine.shield import momentum_certificate
    from massprops_env.core.world.plants import crew_population

    population = crew_population()
    engine = EpisodeBatch(
        _params(plant="population", population=population, rate_shield=True, jet_budget=500.0), 3
    )
    engine.reset([0, 1, 2], [np.random.default_rng(s) for s in range(3)])
    for _ in range(8):
        engine.step(np.array([1, 3, 5]))  # roll, pitch, yaw couples
    lam, limit = engine.shield.envelope.lambda_min, engine.rate_limit
    h = np.linalg.norm(np.einsum("bij,bj->bi", engine.inertia, engine.w_true), axis=1)
    certificate = momentum_certificate(h, lam, np.linalg.norm(engine.w_true, axis=1))
    couples = engine.shield.bounds[1:7, 4]  # all jets allowed
    expected = certificate[:, None] + couples[None, :] * 1.0 <= lam * limit
    np.testing.assert_array_equal(engine.shield_masks()[:, 1:7], expected)
    assert engine.shield_masks()[:, 0].all()  # coasting is always allowed
    assert not expected.all() and expected.any()  # spun up to where it matters


def test_the_serial_and_the_parallel_kernel_step_alike():
    """The threshold between the kernels is the batch's parameter; both give the same
    numbers."""
    params = _params(noise_sd=math.radians(0.1))
    engines = [EpisodeBatch(params, 3, parallel_min_batch=m) for m in (1, 4)]
    actions = np.array([1, 5, 9])
    for engine in engines:
        engine.reset([0, 1, 2], [np.random.default_rng(s) for s in range(3)])
        for _ in range(4):
            out = engine.step(actions)
    np.testing.assert_array_equal(engines[0].theta_hat, engines[1].theta_hat)
    np.testing.assert_array_equal(engines[0].score, engines[1].score)
    assert out.obs.shape == (3, engines[1].obs_size)


def test_action_masks_and_the_info_mask_agree():
    engine = EpisodeBatch(_params(jet_budget=2.0), 2)
    engine.reset([0, 1], [np.random.default_rng(s) for s in range(2)])
    engine.step(np.array([1, 0]))  # body 0 fires, body 1 coasts
    allowed = engine.jets_allowed()
    assert allowed[1] == 2 and allowed[0] < 2
    masks = engine.action_masks()
    expected = engine.table.requested_jets[None, :] <= allowed[:, None]
    np.testing.assert_array_equal(masks, expected)
    np.testing.assert_array_equal(engine.info([0, 1])["action_mask"], masks)
    np.testing.assert_array_equal(engine.info_one(1)["action_mask"], masks[1])
