"""The step's info: which scalar entries an episode set carries, and their columns."""

import numpy as np

from massprops_env.core.engine import info
from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.info import INFO_SCALARS, present_info_scalars
from massprops_env.core.estimation.lse import EstimatorSpec
from tests.core.engine.test_params import _params


def test_every_column_constant_is_the_column_of_its_key():
    for name, key in [
        ("INFO_EPS_I", "eps_I"),
        ("INFO_COND", "cond"),
        ("INFO_PEAK_RATE", "peak_rate_deg_s"),
        ("INFO_CRLB_R", "crlb_R"),
        ("INFO_JETS_ALLOWED", "_jets_allowed"),
    ]:
        assert INFO_SCALARS[getattr(info, name)].key == key
    assert info.N_INFO_SCALARS == len(INFO_SCALARS)
    assert len({entry.key for entry in INFO_SCALARS}) == len(INFO_SCALARS)


def test_the_present_entries_follow_the_episodes():
    keys = {entry.key for _, entry in present_info_scalars(_params())}
    assert {"eps_I", "cond", "jets_fired", "rate_limit_exceeded"} <= keys
    assert not keys & {"eps_R", "compensated", "crlb_I", "crlb_R", "_jets_allowed"}
    full = _params(estimator=EstimatorSpec(estimate_com=True), track_information=True)
    keys = {entry.key for _, entry in present_info_scalars(full)}
    assert {"eps_R", "crlb_I", "crlb_R"} <= keys and "_jets_allowed" not in keys


def test_the_info_of_one_body_is_python_scalars_and_of_many_arrays():
    engine = EpisodeBatch(_params(), 2)
    engine.reset([0, 1], [np.random.default_rng(s) for s in range(2)])
    engine.step(np.array([1, 0]))
    one, many = engine.info_one(0), engine.info([0, 1])
    assert type(one["jets_fired"]) is int and type(one["firing_refused"]) is bool
    assert one["jets_fired"] == engine.fired[0] > 0
    np.testing.assert_array_equal(many["jets_fired"], engine.fired)
    assert many["eps_I"][0] == one["eps_I"] == engine.eps[0, 0]
    assert set(one) == set(many)
