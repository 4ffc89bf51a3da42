"""The greedy planner's parts: its settings, its scorers' common interface, the screen."""

import numpy as np
import pytest

from agents.greedy import GreedyPolicy, best_feasible
from agents.greedy_scorers import (
    SCORERS,
    FisherScorer,
    PosteriorScorer,
    RegressorScorer,
)
from massprops_env.core.engine.objective import OBJECTIVES


def test_each_objective_has_its_scorer_by_name():
    assert tuple(SCORERS) == ("lse", "crlb", "posterior") == OBJECTIVES
    assert SCORERS == {
        "lse": RegressorScorer,
        "crlb": FisherScorer,
        "posterior": PosteriorScorer,
    }
    for objective, scorer in SCORERS.items():
        policy = GreedyPolicy(objective=objective)
        assert isinstance(policy.scorer, scorer)
        assert policy.objective == objective and policy.settings.objective == objective


@pytest.mark.parametrize(
    ("old", "objective"), [("regressor", "lse"), ("fisher", "crlb"), ("posterior", "posterior")]
)
def test_the_earlier_information_argument_still_chooses_the_scorer(old, objective):
    with pytest.warns(DeprecationWarning, match=f"information='{old}'.*objective='{objective}'"):
        policy = GreedyPolicy(information=old)
    assert policy.objective == objective and isinstance(policy.scorer, SCORERS[objective])


def test_the_settings_read_as_the_policys_attributes():
    policy = GreedyPolicy(criterion="logdet", coast_dt=1, wait_steps=2, name="mine")
    assert (policy.criterion, policy.coast_dt, policy.wait_steps) == ("logdet", 1.0, 2)
    assert policy.lookahead == "coast" and policy.name == "mine"
    with pytest.raises(AttributeError, match="no attribute 'colour'"):
        _ = policy.colour


def test_the_screen_picks_the_best_allowed_command_within_the_limit():
    score = np.array([[0.0, 3.0, 2.0, 1.0], [0.0, -1.0, -2.0, -3.0]])
    peak = np.array([[0.0, 2.0, 0.5, 0.5], [9.0, 0.5, 0.5, 0.5]])
    valid = np.array([[True, True, False, True], [False, True, True, True]])
    # env 0: command 1 is too fast, 2 not allowed; env 1: coasting is always possible.
    np.testing.assert_array_equal(best_feasible(score, peak, valid, 1.0), [3, 0])
