"""The open-loop optimizer's settings: validated whole, taken whole or as keywords."""

import dataclasses

import pytest

from agents.openloop import OPENLOOP_SETTINGS, OpenLoopSettings, optimize_openloop
from massprops_env.config import INERTIA_ENV_ID
from tests.helpers import TINY_OPENLOOP


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"n_plants": 0}, "n_plants=0"),
        ({"population": 4, "elite": 5}, "elite=5"),
        ({"smoothing": 0.0}, "smoothing=0.0"),
        ({"rate_margin": 1.5}, "rate_margin=1.5"),
        ({"initial_coast_prob": 1.0}, "initial_coast_prob=1.0"),
        ({"seed": -1}, "seed=-1"),
        ({"plant_seed_base": 1.5}, "plant_seed_base=1.5"),
        ({"objective": "eps"}, "objective='eps'"),
        ({"objective": "crlb", "priors": "flight"}, "only the 'posterior' objective"),
    ],
)
def test_the_settings_name_the_bad_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        OpenLoopSettings(**kwargs)


def test_the_optimizer_takes_its_settings_whole_or_as_keywords(tiny_plan):
    settings = OpenLoopSettings(**TINY_OPENLOOP)
    again = optimize_openloop(INERTIA_ENV_ID, {}, settings, seed=3)  # a keyword over them
    assert {**again.to_dict(), "wall_time_s": 0} == {**tiny_plan.to_dict(), "wall_time_s": 0}
    # The plan records every setting but the priors (those only for the posterior bound).
    assert list(again.settings) == [f for f in OPENLOOP_SETTINGS if f != "priors"]
    recorded = {k: v for k, v in dataclasses.asdict(settings).items() if k != "priors"}
    assert again.settings == {**recorded, "seed": 3}
    with pytest.raises(TypeError, match=r"unknown open-loop settings \['colour'\]"):
        optimize_openloop(INERTIA_ENV_ID, {}, colour=1)
    with pytest.raises(TypeError, match="must be an OpenLoopSettings"):
        optimize_openloop(INERTIA_ENV_ID, {}, dict(TINY_OPENLOOP))
