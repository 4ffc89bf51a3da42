"""The time limit as a terminal end: the same episode, ended by termination."""

import gymnasium as gym
import numpy as np

import massprops_env  # noqa: F401
from massprops_env.config import INERTIA_ENV_ID
from massprops_env.wrappers import TerminalTimeLimit


def test_the_time_limit_ends_the_episode_as_termination_and_nothing_else_changes():
    plain = gym.make(INERTIA_ENV_ID)
    wrapped = TerminalTimeLimit(gym.make(INERTIA_ENV_ID))
    a, _ = plain.reset(seed=3)
    b, _ = wrapped.reset(seed=3)
    assert np.array_equal(a, b)
    for step in range(1, 61):
        a, ra, ta, ua, _ = plain.step(0)
        b, rb, tb, ub, _ = wrapped.step(0)
        assert np.array_equal(a, b) and ra == rb and not ub
        if step < 60:
            assert not (ta or ua or tb)
    assert ua and not ta  # the env truncates at 60 s ...
    assert tb  # ... and the wrapper says terminated
