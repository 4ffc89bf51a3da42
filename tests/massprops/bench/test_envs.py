"""The compiled floor loop does the engine's work."""

import numpy as np

from massprops.bench import envs
from massprops_env.config import EnvConfig
from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.physics.maneuvers import MANEUVERS


def test_compiled_floor_loop_steps_exactly_as_the_engine():
    """The floor does the engine's per-step work: the same state after the same actions."""
    config = EnvConfig()
    engines = [EpisodeBatch(config.episode_params(), 1) for _ in range(2)]
    for engine in engines:
        engine.reset([0], [np.random.default_rng(3)])
    rows = MANEUVERS["triple"].command_per_interval(1.0)[:40]
    for row in rows:
        engines[0].step(np.array([row]))
    initial = engines[1].initial_sample[0].copy()
    assert envs._floor_loop(rows, initial, engines[1].kernel_groups()) == 0
    for name in ("w_true", "theta_hat", "theta_sd", "cond", "score", "jet_seconds", "rates_obs"):
        np.testing.assert_array_equal(getattr(engines[1], name), getattr(engines[0], name))
    # Past the episode's end the loop resets the body as the env's reset does, and goes on.
    more = np.zeros(config.max_episode_steps - rows.size + 5, dtype=np.int64)
    assert envs._floor_loop(more, initial, engines[1].kernel_groups()) == 1
    assert engines[1].steps[0] == 5
    restarted = EpisodeBatch(config.episode_params(), 1)
    restarted.reset([0], [np.random.default_rng(3)])
    for _ in range(5):
        restarted.step(np.zeros(1, dtype=np.int64))
    for name in ("w_true", "theta_hat", "cond", "score", "rates_obs", "eps"):
        np.testing.assert_array_equal(getattr(engines[1], name), getattr(restarted, name))
