"""The kernel's state groups as the builders make them."""

import numpy as np

from massprops_env.core.engine import state
from massprops_env.core.engine.state import (
    N_FLAGS,
    N_SCORES,
    body_state,
    initial_estimates,
    per_body,
    record_state,
    step_consts,
    step_outputs,
    theta_scale,
)
from massprops_env.core.estimation.lse import COND_CAP, EstimatorSpec
from tests.core.engine.test_params import _params


def test_the_parameter_scales_are_the_nominal_group_norms():
    params = _params()
    theta = params.model.nominal.theta
    full = EstimatorSpec(estimate_com=True)
    scale = theta_scale(params.model, full)
    np.testing.assert_allclose(scale[:6], np.linalg.norm(theta[:6]))
    np.testing.assert_allclose(scale[6:], np.linalg.norm(theta[6:9]))
    assert theta_scale(params.model, EstimatorSpec()).shape == (6,)


def test_the_builders_size_the_groups_by_the_params():
    params = _params(record_episode=True, decision_interval=0.5, episode_duration=10.0)
    body = body_state(params, 3)
    assert body.noise.shape == (3, 20, 25, 3) and body.score.shape == (3, N_SCORES)
    assert record_state(params, 3).samples.shape == (3, 20, 25, 3)
    assert record_state(_params(), 3).samples.shape[1] == 0  # not kept
    out = step_outputs(params, 3, 8)
    assert out.flags.shape == (3, N_FLAGS) and out.obs.dtype == np.float32
    estimates = initial_estimates(params.estimator, 3)
    assert (estimates.cond == COND_CAP).all() and (estimates.eps == 100.0).all()
    assert per_body(body.w, 3) and not per_body(np.zeros(2), 3) and not per_body(1.0, 3)


def test_the_consts_carry_the_params_in_si_units():
    params = _params(decision_interval=0.5, episode_duration=10.0, jet_budget=7.0)
    consts = step_consts(params)
    assert consts.interval == 0.5 and consts.max_steps == 20 and consts.jet_budget == 7.0
    assert consts.log_error_cap == np.log10(params.reward.error_cap_percent)
    assert not consts.information and not consts.posterior


def test_the_index_constants_are_distinct_columns():
    flags = {state.FLAG_RATE_LIMIT, state.FLAG_TIME_UP, state.FLAG_REFUSED, state.FLAG_DROPPED}
    assert flags == set(range(N_FLAGS))
    assert {state.SCORE_COND, state.SCORE_ERROR, state.SCORE_BOUND} == set(range(N_SCORES))
