"""`RewardParams` and `check`: the reward's settings are validated, naming the field."""

import pytest

from massprops_env.core.engine.reward import REWARD_MODES, RewardParams, check


def test_check_raises_naming_the_field_and_the_value_only_when_not_ok():
    check(True, "x", 1, "never raised")
    with pytest.raises(ValueError, match=r"^x=-1: must be positive$"):
        check(False, "x", -1, "must be positive")
    with pytest.raises(ValueError, match=r"^name='a': why$"):
        check(False, "name", "a", "why")


def test_the_defaults_are_the_lse_reward_with_valid_caps():
    reward = RewardParams()
    assert reward.mode == "lse" and reward.mode in REWARD_MODES
    assert reward.error_floor_percent < reward.error_cap_percent
    assert reward.cond_weight >= 0 and reward.rate_limit_penalty >= 0


@pytest.mark.parametrize("mode", REWARD_MODES)
def test_every_mode_is_accepted(mode):
    assert RewardParams(mode=mode).mode == mode


def test_bad_reward_params_name_the_field():
    with pytest.raises(ValueError, match="error_floor_percent"):
        RewardParams(error_floor_percent=200.0)
    with pytest.raises(ValueError, match="cond_weight=-1"):
        RewardParams(cond_weight=-1)


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"mode": "entropy"}, "mode='entropy'"),
        ({"error_weight": -0.5}, "error_weight=-0.5: must be non-negative"),
        ({"propellant_cost": -1.0}, "propellant_cost=-1.0: must be non-negative"),
        ({"rate_limit_penalty": -2.0}, "rate_limit_penalty=-2.0: must be non-negative"),
        ({"log10_cond_cap": 0.0}, "log10_cond_cap=0.0: must be positive"),
        ({"error_floor_percent": 0.0}, "error_floor_percent=0.0: must be positive"),
        ({"error_cap_percent": -1.0}, "error_cap_percent=-1.0: must be positive"),
        (
            {"error_floor_percent": 5.0, "error_cap_percent": 5.0},
            "error_floor_percent=5.0: must be below error_cap_percent",
        ),
    ],
)
def test_bad_reward_settings_name_the_field(overrides, message):
    with pytest.raises(ValueError, match=message):
        RewardParams(**overrides)
