"""`EpisodeParams`: the derived sizes and the validation that names the field."""

import pytest

from massprops_env.core.engine.params import EpisodeParams
from massprops_env.core.estimation.lse import EstimatorSpec
from massprops_env.core.physics.params import GyroParams
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.world.plants import PlantDistribution


def _params(noise_sd=0.0, **overrides) -> EpisodeParams:
    model = SaferModel(gyro=GyroParams(noise_sd=noise_sd))
    fields = {
        "model": model,
        "estimator": EstimatorSpec(),
        "plants": PlantDistribution(model.nominal),
        "plant": "nominal",
        **overrides,
    }
    return EpisodeParams(**fields)


def test_derived_sizes():
    params = _params(decision_interval=0.5, episode_duration=30.0)
    assert params.samples_per_step == 25 and params.max_steps == 60


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"plant": "random"}, "plant='random'"),
        ({"action_mode": "continuous"}, "action_mode='continuous'"),
        ({"decision_interval": 0.015}, "decision_interval=0.015: must be a whole number"),
        ({"episode_duration": 60.5}, "episode_duration=60.5: must be a whole number"),
        ({"rate_limit": 0.0}, "rate_limit=0.0: must be positive"),
        ({"jet_budget": -1.0}, "jet_budget=-1.0"),
        ({"n_substeps": 0}, "n_substeps=0"),
        ({"plant": "population"}, 'population=None: must be given for plant="population"'),
        ({"plant": "list"}, "plant_list=.0 plants.: must hold at least one plant"),
        ({"plant_list": ("table2",)}, "plant_list=.*must hold MassProperties only"),
        ({"rate_shield": 1}, "rate_shield=1: must be true or false"),
    ],
)
def test_bad_params_name_the_field(overrides, message):
    with pytest.raises(ValueError, match=message):
        _params(**overrides)


def test_the_information_rewards_need_the_information_tracked():
    from massprops_env.core.engine.reward import RewardParams

    with pytest.raises(ValueError, match="track_information=False: must be true"):
        _params(reward=RewardParams(mode="posterior"))
    with pytest.raises(ValueError, match="posterior"):
        _params(track_information=True, reward=RewardParams(mode="posterior"))  # no priors
    assert not _params(track_information=True).posterior  # no priors: no posterior followed
