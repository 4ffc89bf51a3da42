"""The compiled estimator loop estimates what the core estimates."""

from massprops.bench import estimator
from massprops_env.config import EnvConfig
from massprops_env.core.estimation.metrics import relative_error
from massprops_env.core.physics.params import inertia_to_theta
from massprops_env.core.physics.safer import TABLE2_INERTIA

TABLE2_THETA = inertia_to_theta(TABLE2_INERTIA)


def test_compiled_estimator_loop_recovers_table_2():
    measured, start, moment = estimator._triple_record(None, EnvConfig())
    args = estimator._estimator_args(measured, start, moment, measured.shape[0], True, 0.02)
    estimator._estimator_loop(*args)
    theta = args[-1].theta[0]  # the Solution
    assert relative_error(theta, TABLE2_THETA) < 1e-3
