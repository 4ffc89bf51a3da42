"""The compiled step's shared pieces: the jets the budget allows, and the restart of a body."""

import math

import numpy as np
import pytest

from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.kernel import jets_allowed
from massprops_env.core.physics.safer import MAX_JETS_PER_CYCLE
from tests.core.engine.test_params import _params


@pytest.mark.parametrize(
    ("budget", "used", "interval", "expected"),
    [
        (30.0, 0.0, 1.0, MAX_JETS_PER_CYCLE),  # capped at the jet-select's maximum
        (30.0, 28.5, 1.0, 1),  # whole jet-intervals only
        (30.0, 28.0, 0.5, 4),
        (30.0, 31.0, 1.0, 0),  # overdrawn: none
        (3.0, 0.0, 1.0, 3),
    ],
)
def test_jets_allowed_counts_the_whole_intervals_the_propellant_left_buys(
    budget, used, interval, expected
):
    assert jets_allowed.py_func(budget, used, interval) == expected


def test_a_reset_restarts_the_body_as_new():
    """A second reset from the same seed gives the first one's state and observation, however
    far the episode went."""
    engine = EpisodeBatch(_params(noise_sd=math.radians(0.1)), 1)
    first = engine.reset([0], [np.random.default_rng(4)]).obs.copy()
    for command in (1, 3, 5, 0):
        engine.step(np.array([command]))
    assert engine.steps[0] == 4 and engine.jet_seconds[0] > 0
    again = engine.reset([0], [np.random.default_rng(4)]).obs
    np.testing.assert_array_equal(again, first)
    assert engine.steps[0] == 0 and engine.jet_seconds[0] == 0.0
    assert not engine.w_true.any() and (engine.eps == 100.0).all()
