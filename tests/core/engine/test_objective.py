import warnings

import numpy as np
import pytest

from massprops_env.config import EnvConfig
from massprops_env.core.engine.objective import (
    DEPRECATED_SPELLINGS,
    OBJECTIVES,
    Objective,
    objective_name,
)
from massprops_env.core.engine.reward import REWARD_MODES, RewardParams


def test_the_objectives_are_the_reward_modes():
    assert OBJECTIVES == ("lse", "crlb", "posterior") == REWARD_MODES
    assert [str(o) for o in Objective] == list(OBJECTIVES)


@pytest.mark.parametrize("value", [*OBJECTIVES, *Objective])
def test_a_current_name_passes_without_a_warning(value):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert objective_name(value, "reward_mode") == str(value)


@pytest.mark.parametrize(("old", "new"), sorted(DEPRECATED_SPELLINGS.items()))
def test_an_earlier_spelling_warns_and_names_its_successor(old, new):
    with pytest.warns(DeprecationWarning, match=f"reward_mode='{old}'.*reward_mode='{new}'"):
        assert objective_name(old, "reward_mode") == new


@pytest.mark.parametrize("value", ["crlb_I", "", None, 3])
def test_anything_else_is_refused_with_the_field_and_choices(value):
    with pytest.raises(ValueError, match=r"reward_mode=.*must be one of \('lse', 'crlb'"):
        objective_name(value, "reward_mode")


def test_the_config_and_the_reward_store_the_current_name():
    with pytest.warns(DeprecationWarning):
        config = EnvConfig(reward_mode="information")
    assert config.reward_mode == "crlb" and config.information_tracked
    assert config == EnvConfig(reward_mode="crlb")
    assert RewardParams(mode="crlb").mode == "crlb"
    with pytest.raises(ValueError, match="mode='bound'"):
        RewardParams(mode="bound")


def test_the_earlier_spelling_flies_the_same_episode():
    import gymnasium as gym

    import massprops_env  # noqa: F401

    def rewards(mode):
        env = gym.make("MassProps/SaferInertia-v0", reward_mode=mode)
        env.reset(seed=3)
        out = [env.step(i % 13)[1] for i in range(6)]
        env.close()
        return np.array(out)

    with pytest.warns(DeprecationWarning):
        old = rewards("information")
    np.testing.assert_array_equal(old, rewards("crlb"))
