"""The batched rollout and the simple policies behind the `agents.rollout.Policy` interface."""

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

import massprops_env  # noqa: F401  (registers the ids)
from agents.rollout import (
    CoastPolicy,
    RandomPolicy,
    SB3Policy,
    ScriptedPolicy,
    evaluation_plants,
    rollout,
)
from massprops_env.config import INERTIA_ENV_ID
from massprops_env.policies import scripted_policy
from massprops_env.vector_env import SaferVectorEnv
from tests.helpers import HELD_OUT, evaluation_env

EXAMPLE_PLANTS = "configs/plants/example.yaml"


def _fields(results):
    return {
        key: getattr(results, key)
        for key in ("eps_I", "cond", "jet_seconds", "peak_rate_deg_s", "rate_violation", "steps")
    }


def test_episodes_are_reproducible_by_seed():
    env = evaluation_env(n=3)
    first = rollout(RandomPolicy(4), env, seed=HELD_OUT)
    again = rollout(RandomPolicy(4), env, seed=HELD_OUT)
    for key, value in _fields(first).items():
        np.testing.assert_array_equal(value, _fields(again)[key], err_msg=key)
    assert first.trace["fired"] == again.trace["fired"]
    for key in ("t", "samples", "cond", "eps_I"):
        np.testing.assert_array_equal(first.trace[key], again.trace[key], err_msg=key)
    other_plants = rollout(RandomPolicy(4), env, seed=HELD_OUT + 50)
    other_actions = rollout(RandomPolicy(5), env, seed=HELD_OUT)
    assert not np.array_equal(first.eps_I, other_plants.eps_I)
    assert not np.array_equal(first.eps_I, other_actions.eps_I)


@pytest.mark.parametrize("mode", ["SameStep", "NextStep"])
def test_env_i_flies_the_single_env_episode_of_seed_start_plus_i(mode):
    """Whatever the autoreset mode, each env's result is its own first episode: the one a
    single env reset with seed + i flies under the same maneuver."""
    n = 3
    results = rollout(
        ScriptedPolicy("triple"), SaferVectorEnv(num_envs=n, autoreset_mode=mode), HELD_OUT
    )
    single = gym.make(INERTIA_ENV_ID)
    policy = scripted_policy("triple", single.unwrapped.config)
    for i in range(n):
        obs, _ = single.reset(seed=HELD_OUT + i)
        steps, done = 0, False
        while not done:
            obs, _, terminated, truncated, info = single.step(policy.predict(obs)[0])
            steps, done = steps + 1, terminated or truncated
        assert results.eps_I[i] == info["eps_I"]
        assert results.cond[i] == info["cond"]
        assert results.jet_seconds[i] == info["jet_seconds_used"]
        assert results.peak_rate_deg_s[i] == info["peak_rate_deg_s"]
        assert results.steps[i] == steps


def test_coasting_uses_no_propellant_and_stays_at_rest():
    env = evaluation_env(INERTIA_ENV_ID, 2)
    results = rollout(CoastPolicy(), env, seed=HELD_OUT)
    assert np.all(results.jet_seconds == 0.0)
    assert np.all(results.peak_rate_deg_s == 0.0)
    assert not results.rate_violation.any()
    np.testing.assert_array_equal(results.steps, env.config.max_episode_steps)
    assert results.eps_R is None and results.shielded_actions is None  # inertia env, no shield


def test_the_trace_is_the_traced_envs_episode_step_by_step():
    env = evaluation_env(INERTIA_ENV_ID, 3)
    results = rollout(ScriptedPolicy("triple"), env, seed=HELD_OUT, trace_env=2)
    steps = int(results.steps[2])
    assert all(len(column) == steps for column in results.trace.values())
    np.testing.assert_allclose(
        results.trace["t"], env.config.decision_interval * np.arange(1, steps + 1)
    )
    assert results.trace["eps_I"][-1] == results.eps_I[2]
    assert results.trace["cond"][-1] == results.cond[2]
    samples = np.array(results.trace["samples"])
    assert samples.shape == (steps, env.config.samples_per_step, 3)
    assert any(results.trace["fired"][0]) and not any(results.trace["fired"][-1])


def test_the_random_policy_samples_the_action_space():
    env = evaluation_env(INERTIA_ENV_ID, 2)
    policy = RandomPolicy(7)
    policy.reset(env)
    actions = [policy.act(None, env) for _ in range(20)]
    assert all(env.action_space.contains(a) for a in actions)
    policy.reset(env)
    np.testing.assert_array_equal(actions, [policy.act(None, env) for _ in range(20)])


def test_an_sb3_policy_acts_on_normalized_observations():
    seen = []

    class Model:
        def predict(self, obs, deterministic):
            assert deterministic
            seen.append(obs)
            return np.zeros(obs.shape[0], dtype=np.int64), None

    obs = np.array([[1.0, 2.0], [3.0, 400.0]])
    rms = SimpleNamespace(mean=np.array([1.0, 0.0]), var=np.array([4.0, 1.0]))
    action = SB3Policy(Model(), obs_rms=rms, clip_obs=5.0).act(obs, None)
    np.testing.assert_array_equal(action, [0, 0])
    expected = np.array([[0.0, 2.0], [1.0, 5.0]], dtype=np.float32)  # (obs - mean) / sd, clipped
    np.testing.assert_allclose(seen[0], expected, rtol=1e-6)
    assert seen[0].dtype == np.float32
    SB3Policy(Model()).act(obs, None)
    assert seen[1] is obs  # without statistics the observation passes as it is


def test_the_shield_coasts_what_it_masks_and_the_rollout_counts_it():
    # A 15 deg/s limit: the triple spin-up would pass it; the shield holds it back.
    kwargs = {"rate_limit_deg_s": 15.0}
    plain = rollout(
        ScriptedPolicy("triple"), evaluation_env(INERTIA_ENV_ID, 2, **kwargs), seed=HELD_OUT
    )
    shielded = rollout(
        ScriptedPolicy("triple"),
        evaluation_env(INERTIA_ENV_ID, 2, rate_shield=True, **kwargs),
        seed=HELD_OUT,
    )
    assert plain.rate_violation.all() and plain.shielded_actions is None
    assert not shielded.rate_violation.any()
    assert (shielded.shielded_actions > 0).all()
    assert (shielded.peak_rate_deg_s <= 15.0).all()


def test_a_plant_file_gives_env_i_its_plant_i_mod_k():
    from massprops_env.plant_files import load_plants

    plants = load_plants(EXAMPLE_PLANTS)
    env = SaferVectorEnv(
        num_envs=7, plant=EXAMPLE_PLANTS, record_episode=True, autoreset_mode="SameStep"
    )
    for i, plant in enumerate(evaluation_plants(env)):
        np.testing.assert_array_equal(plant.inertia, plants[i % 3].inertia)
    results = rollout(CoastPolicy(), env, seed=100000)
    for i, recording in enumerate(results.recordings):
        np.testing.assert_array_equal(recording.inertia, plants[i % 3].inertia)
        np.testing.assert_array_equal(recording.com, plants[i % 3].com)
    assert evaluation_plants(SaferVectorEnv(num_envs=2)) is None  # drawn from the seeds
    assert results.shielded_actions is None
