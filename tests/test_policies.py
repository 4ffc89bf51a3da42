"""The scripted policies: the paper's maneuvers replayed through the env's own actions."""

import gymnasium as gym
import numpy as np
import pytest

import massprops_env  # noqa: F401  (registers the ids)
from massprops_env.config import FULL_ENV_ID, INERTIA_ENV_ID, EnvConfig
from massprops_env.core.physics.jet_select import command_to_multidiscrete
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.safer import COMMAND_NAMES
from massprops_env.policies import ELAPSED_INDEX, ManeuverPolicy, scripted_policy

MODES = ["discrete", "multidiscrete"]


def _episode(env, policy, seed=0):
    """(observations, actions, last info) of one episode of ``policy`` in ``env``."""
    obs, info = env.reset(seed=seed)
    observations, actions = [obs], []
    done = False
    while not done:
        action, _ = policy.predict(obs)
        actions.append(action)
        obs, _, terminated, truncated, info = env.step(action)
        observations.append(obs)
        done = terminated or truncated
    return np.array(observations), np.array(actions), info


@pytest.mark.parametrize("mode", MODES)
@pytest.mark.parametrize("name", sorted(MANEUVERS))
def test_every_action_lies_in_the_action_space_and_follows_the_timeline(name, mode):
    env = gym.make(INERTIA_ENV_ID, action_mode=mode)
    config = env.unwrapped.config
    policy = scripted_policy(name, config)
    _, actions, _ = _episode(env, policy)
    assert len(actions) == config.max_episode_steps
    assert all(env.action_space.contains(a) for a in actions)
    commands = MANEUVERS[name].command_per_interval(config.decision_interval)
    for step, action in enumerate(actions):
        command = COMMAND_NAMES[commands[step]] if step < commands.size else "coast"
        if mode == "discrete":
            assert action == COMMAND_NAMES.index(command)
        else:
            np.testing.assert_array_equal(action, command_to_multidiscrete(command))


@pytest.mark.parametrize("env_id", [INERTIA_ENV_ID, FULL_ENV_ID])
def test_the_env_flies_the_maneuvers_propellant(env_id):
    """The jets the env fires under the policy are the maneuver's: its jet-seconds."""
    env = gym.make(env_id, jet_budget=1000.0)
    for name in ("single", "triple"):
        _, _, info = _episode(env, scripted_policy(name, env.unwrapped.config))
        assert info["jet_seconds_used"] == pytest.approx(MANEUVERS[name].jet_seconds())


def test_the_policy_reads_the_step_from_the_elapsed_fraction_of_the_observation():
    env = gym.make(INERTIA_ENV_ID)
    config = env.unwrapped.config
    assert env.unwrapped.observation_names[ELAPSED_INDEX].startswith("elapsed")
    policy = scripted_policy("thrusting", config)
    observations, actions, _ = _episode(env, policy, seed=3)
    steps = np.arange(observations.shape[0])
    np.testing.assert_allclose(
        observations[:, ELAPSED_INDEX], steps / config.max_episode_steps, atol=1e-6
    )
    # A batch of observations (a vector env's) gives the actions one by one; state passes.
    batch, state = policy.predict(observations[:-1], state="kept")
    assert state == "kept"
    np.testing.assert_array_equal(batch, actions)
    np.testing.assert_array_equal(policy.action_at(steps[:-1]), actions)


def test_past_the_maneuvers_end_the_policy_coasts():
    config = EnvConfig.from_kwargs(action_mode="multidiscrete")
    policy = ManeuverPolicy(MANEUVERS["single"], config)
    late = policy.action_at([10, config.max_episode_steps, config.max_episode_steps + 50])
    np.testing.assert_array_equal(late, np.zeros((3, 6), dtype=np.int64))
    np.testing.assert_array_equal(policy.action_at(-1), command_to_multidiscrete("+roll"))


def test_an_unknown_maneuver_is_named_with_the_known_ones():
    with pytest.raises(ValueError, match="unknown maneuver 'spin'; known: single, "):
        scripted_policy("spin", EnvConfig.from_kwargs())
