"""The greedy planner's scorers: their settings, and the interface every scorer keeps."""

import numpy as np
import pytest

from agents.greedy_scorers import SCORERS, GreedySettings, nominal_model
from agents.openloop import resolve_env_kwargs
from massprops_env.config import INERTIA_ENV_ID
from massprops_env.core.engine.objective import OBJECTIVES
from massprops_env.vector_env import SaferVectorEnv


def test_there_is_one_scorer_per_objective():
    assert tuple(SCORERS) == OBJECTIVES
    assert GreedySettings().objective == "lse"


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"objective": "kalman"}, "objective='kalman'"),
        ({"criterion": "a_opt"}, "criterion='a_opt'"),
        ({"lookahead": "forever"}, "lookahead='forever'"),
        ({"coast_dt": 0.0}, "coast_dt=0.0"),
        ({"rate_margin": 0.0}, "rate_margin=0.0"),
        ({"prior_sd": float("nan")}, "prior_sd=nan"),
        ({"wait_steps": 1.5}, "wait_steps=1.5"),
        ({"priors": "flight"}, "only the posterior planner takes priors"),
        ({"objective": "posterior", "priors": "clean"}, "priors='clean'"),
    ],
)
def test_the_settings_name_the_bad_field(kwargs, message):
    with pytest.raises(ValueError, match=message):
        GreedySettings(**kwargs)


@pytest.mark.parametrize("objective", OBJECTIVES)
def test_every_scorer_scores_every_candidate_of_every_env(objective):
    env = SaferVectorEnv(
        num_envs=2,
        autoreset_mode="SameStep",
        **resolve_env_kwargs(INERTIA_ENV_ID, {"episode_duration": 10.0}),
    )
    env.reset(seed=100_000)
    settings = GreedySettings(objective=objective)
    model = nominal_model(env, settings.coast_dt)
    scorer = SCORERS[objective](settings)
    scorer.reset(env, model)
    after = env.config.max_episode_steps - env.engine.steps - 1
    score, peak = scorer.score(env, after)
    assert score.shape == peak.shape == (2, model.rows.size) == (2, 13)
    assert np.isfinite(score).all() and (peak >= 0.0).all()
    scorer.commit(env, model.rows[np.argmax(score, axis=1)])
    waits = list(scorer.after_coasting(env, after))
    assert len(waits) == scorer.wait_steps == (1 if objective == "lse" else 0)
