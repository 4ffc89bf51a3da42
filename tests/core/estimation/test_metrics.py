"""The error figures: relative error, shape error and the angular accelerations' error see
what they claim to, and refuse bad input naming the argument."""

import numpy as np
import pytest

from massprops_env.core.estimation.metrics import acceleration_error, relative_error, shape_error
from massprops_env.core.physics.params import theta_to_inertia
from massprops_env.core.physics.safer import SaferModel

NOMINAL = SaferModel().nominal


def test_relative_error_is_the_norm_ratio_in_percent_over_the_last_axis():
    truth = np.array([3.0, 4.0])
    np.testing.assert_array_equal(relative_error(truth, truth), 0.0)
    assert relative_error(np.array([3.0, 4.5]), truth) == pytest.approx(10.0)
    batch = relative_error(np.array([[3.0, 4.0], [0.0, 0.0]]), truth)
    np.testing.assert_allclose(batch, [0.0, 100.0])


def test_scores_see_only_the_observables():
    theta = NOMINAL.theta[None, :6]
    inertia = theta_to_inertia(theta)
    moments = np.array([[[1.0, 0.2, 0.0], [0.0, -0.5, 2.0]]])
    valid = np.ones((1, 2), bool)
    assert shape_error(3.0 * theta, theta)[0] < 1e-12
    assert acceleration_error(3 * inertia, 3 * moments, inertia, moments, valid)[0] < 1e-12
    np.testing.assert_allclose(
        acceleration_error(inertia, 1.01 * moments, inertia, moments, valid), [1.0]
    )
    # Invalid slots (padding) are not scored.
    wrong = moments.copy()
    wrong[0, 1] = 100.0
    assert acceleration_error(inertia, wrong, inertia, moments, [[True, False]])[0] < 1e-12


def test_bad_acceleration_input_is_refused_with_the_argument_named():
    inertia, moments = NOMINAL.inertia[None], np.ones((1, 2, 3))
    with pytest.raises(ValueError, match="moments_hat must have shape"):
        acceleration_error(inertia, moments[:, :1], inertia, moments, np.ones((1, 2), bool))
    with pytest.raises(ValueError, match="valid must have shape"):
        acceleration_error(inertia, moments, inertia, moments, np.ones((1, 3), bool))
    with pytest.raises(ValueError, match=r"valid: bodies \[0\] have no valid command"):
        acceleration_error(inertia, moments, inertia, moments, np.zeros((1, 2), bool))
    with pytest.raises(ValueError, match="inertia_hat holds a singular matrix"):
        acceleration_error(0 * inertia, moments, inertia, moments, np.ones((1, 2), bool))


def test_an_estimate_without_a_positive_trace_has_no_shape():
    theta = np.array([NOMINAL.theta[:6], np.zeros(6)])
    np.testing.assert_array_equal(shape_error(theta, NOMINAL.theta[:6]), [0.0, 100.0])
