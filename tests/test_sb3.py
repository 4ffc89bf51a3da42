"""The SB3 adapter: SaferSB3VecEnv against SB3's DummyVecEnv of single envs, and PPO on it."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor

import massprops_env  # noqa: F401
from massprops_env.config import FULL_ENV_ID, INERTIA_ENV_ID
from massprops_env.sb3 import SaferSB3VecEnv, make_sb3_vec_env

IDS = [INERTIA_ENV_ID, FULL_ENV_ID]


@pytest.mark.parametrize("env_id", IDS)
def test_sb3_adapter_equals_dummy_vec_env(env_id):
    n = 3
    ours = make_sb3_vec_env(env_id, n)
    reference = DummyVecEnv([lambda: gym.make(env_id) for _ in range(n)])
    ours.seed(11)
    reference.seed(11)
    assert np.array_equal(ours.reset(), reference.reset())
    assert data_equivalence(ours.reset_infos, reference.reset_infos)
    rng = np.random.default_rng(0)
    saw_end = False
    for _ in range(140):
        actions = rng.integers(0, 13, n)
        a, b = ours.step(actions), reference.step(actions)
        assert data_equivalence(a, b, exact=True)
        if a[2].any():
            saw_end = True
            assert all("terminal_observation" in a[3][i] for i in np.flatnonzero(a[2]))
            assert all(a[3][i]["TimeLimit.truncated"] for i in np.flatnonzero(a[2]))
            assert data_equivalence(ours.reset_infos, reference.reset_infos)
    assert saw_end


def test_sb3_adapter_can_end_episodes_at_the_time_limit_without_a_bootstrap():
    """With time_limit_terminal the time limit is a plain end (no TimeLimit.truncated), while
    everything else the adapter returns stays the same; a rate-limit end is terminal either
    way."""
    plain, terminal = (
        make_sb3_vec_env(INERTIA_ENV_ID, 3, seed=5, time_limit_terminal=flag)
        for flag in (False, True)
    )
    assert np.array_equal(plain.reset(), terminal.reset())
    ends = 0
    for _ in range(62):  # one 60-step episode, coasting: it ends on the time limit
        a, b = plain.step(np.zeros(3, dtype=int)), terminal.step(np.zeros(3, dtype=int))
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
        assert np.array_equal(a[2], b[2])
        for i in np.flatnonzero(a[2]):
            ends += 1
            assert a[3][i]["TimeLimit.truncated"] and not b[3][i]["TimeLimit.truncated"]
            assert np.array_equal(a[3][i]["terminal_observation"], b[3][i]["terminal_observation"])
    assert ends == 3


def test_sb3_adapter_reaches_the_env():
    venv = make_sb3_vec_env(INERTIA_ENV_ID, 4, seed=0, jet_budget=1.5)
    venv.reset()
    masks = venv.env_method("action_masks")
    # 1.5 jet-seconds pay for one jet over a 1 s interval, not for a couple's two.
    assert len(masks) == 4 and masks[0].shape == (13,) and not masks[0][1] and masks[0][7]
    assert venv.get_attr("config", indices=[1])[0].jet_budget == 1.5
    assert venv.env_is_wrapped(gym.Wrapper) == [False] * 4
    with pytest.raises(AttributeError, match="frozen config"):
        venv.set_attr("config", None)
    with pytest.raises(ValueError, match="SAME_STEP"):
        SaferSB3VecEnv(gym.make_vec(INERTIA_ENV_ID, num_envs=2, vectorization_mode="sync"))


@pytest.mark.slow  # trains
def test_ppo_trains_through_the_adapter():
    venv = VecMonitor(make_sb3_vec_env(INERTIA_ENV_ID, 8, seed=0))
    model = PPO("MlpPolicy", venv, n_steps=64, batch_size=128, n_epochs=2, seed=0, device="cpu")
    model.learn(total_timesteps=3072)
    assert model.num_timesteps >= 3072
    assert len(model.ep_info_buffer) == 8 * (3072 // 8 // 60)  # every finished episode logged
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert action.shape == (8,)


@pytest.mark.slow  # trains
def test_maskable_ppo_trains_on_the_shielded_env_and_never_sends_a_masked_action():
    from sb3_contrib import MaskablePPO
    from stable_baselines3.common.callbacks import BaseCallback

    class Count(BaseCallback):
        shielded = violations = masked_entries = 0

        def _on_step(self):
            for info in self.locals["infos"]:
                Count.shielded += int(info["shielded"])
                Count.violations += int(info["rate_limit_exceeded"])
                Count.masked_entries += int(np.sum(~info["action_mask"]))
            return True

    # A 15 deg/s limit and a large budget: the shield masks often, from the first episode.
    venv = VecMonitor(
        make_sb3_vec_env(
            INERTIA_ENV_ID,
            4,
            seed=0,
            plant="population",
            rate_shield=True,
            rate_limit_deg_s=15.0,
            jet_budget=200.0,
        )
    )
    model = MaskablePPO(
        "MlpPolicy", venv, n_steps=64, batch_size=64, n_epochs=2, seed=0, device="cpu"
    )
    model.learn(total_timesteps=512, callback=Count())
    assert model.num_timesteps >= 512
    assert Count.masked_entries > 0  # the masks restricted the agent
    assert Count.shielded == 0 and Count.violations == 0  # and it kept to them


def test_seed_each_gives_every_env_its_own_seed():
    ours = make_sb3_vec_env(INERTIA_ENV_ID, 3)
    assert ours.seed_each([7, 70, 700]) == [7, 70, 700]
    first = ours.reset()
    single = gym.make(INERTIA_ENV_ID)
    for i, seed in enumerate((7, 70, 700)):
        np.testing.assert_array_equal(first[i], single.reset(seed=seed)[0])
    # The seeds are used once: the next reset draws on from the envs' generators.
    assert not np.array_equal(ours.reset(), first)
    for seeds in ([1, 2], [1, -2, 3]):
        with pytest.raises(ValueError, match="seed_each needs 3 non-negative seeds"):
            ours.seed_each(seeds)


def test_reset_options_reach_the_vector_env_once():
    from massprops_env.core.physics.safer import SaferModel

    venv = make_sb3_vec_env(INERTIA_ENV_ID, 2, seed=0)
    venv.set_options({"plant": "nominal"})
    venv.reset()
    for info in venv.reset_infos:
        np.testing.assert_allclose(info["true_theta"][:6], SaferModel().nominal.theta[:6])
    venv.reset()  # the options were used up: the configured randomized plants again
    assert not np.allclose(venv.reset_infos[0]["true_theta"][:6], SaferModel().nominal.theta[:6])
    venv.set_options([{"plant": "nominal"}, {}])
    with pytest.raises(ValueError, match="per-env reset options differ"):
        venv.reset()


def test_step_needs_actions_and_an_empty_info_keys_copies_nothing():
    venv = make_sb3_vec_env(INERTIA_ENV_ID, 2, seed=0, info_keys=())
    venv.reset()
    with pytest.raises(RuntimeError, match="without step_async"):
        venv.step_wait()
    obs, rewards, _, infos = venv.step(np.zeros(2, dtype=int))
    assert obs.shape == (2, *venv.observation_space.shape) and rewards.dtype == np.float32
    assert infos == [{"TimeLimit.truncated": False}] * 2
    assert venv.get_images() == [None, None]
    venv.close()
