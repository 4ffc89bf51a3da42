"""The observation's names and bounds."""

import numpy as np

from massprops_env.core.engine.observation import (
    OBS_ESTIMATE_BOUND,
    OBS_RATE_BOUND,
    observation_bounds,
    observation_names,
)
from tests.core.engine.test_params import _params


def test_names_and_bounds_agree_in_length_and_order():
    for observe in (False, True):
        params = _params(observe_estimator=observe)
        names = observation_names(params)
        low, high = observation_bounds(params)
        assert len(names) == low.size == high.size and (low <= high).all()
        assert names[:2] == ["wx_last", "wy_last"] and names[6] == "elapsed_fraction"
        assert low[0] == -OBS_RATE_BOUND and high[0] == OBS_RATE_BOUND
        assert low.dtype == np.float32


def test_the_estimator_adds_its_condition_estimates_and_sds():
    params = _params(observe_estimator=True)
    n = params.estimator.n_params
    names = observation_names(params)
    assert len(names) == 8 + 1 + 2 * n
    assert names[8] == "log10_cond_scaled" and names[9].endswith("_hat")
    assert names[-1].endswith("_sd")
    _, high = observation_bounds(params)
    assert high[-1] == OBS_ESTIMATE_BOUND
