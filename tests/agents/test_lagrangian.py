"""PPO-Lagrangian (agents/lagrangian.py): the penalized reward, the episode costs, the dual
ascent, the ``lagrangian`` config section, and a tiny constrained run on the unshielded crew
world."""

import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from gymnasium import spaces
from stable_baselines3.common.logger import Logger
from stable_baselines3.common.vec_env import VecEnv, VecNormalize

from agents.config import LagrangianSettings, load_train_config, parse_train_config
from agents.lagrangian import LagrangianCallback, LagrangianVecEnv, dual_ascent, step_costs
from agents.train import build_training_env, train

CREW_LAGRANGIAN = "configs/train/crew_lagrangian.yaml"
SETTINGS = LagrangianSettings(cost_limit=0.01, multiplier_lr=2.0, initial_multiplier=1.0)


class ScriptedVecEnv(VecEnv):
    """A VecEnv that replays scripted (rewards, costs, dones), one row per step."""

    def __init__(self, rewards, costs, dones):
        self.script = [np.asarray(a) for a in (rewards, costs, dones)]
        self.t = 0
        n = self.script[0].shape[1]
        box = spaces.Box(-1.0, 1.0, shape=(2,), dtype=np.float32)
        super().__init__(n, box, spaces.Discrete(3))

    def reset(self):
        return np.zeros((self.num_envs, 2), dtype=np.float32)

    def step_async(self, actions):
        pass

    def step_wait(self):
        rewards, costs, dones = (a[self.t] for a in self.script)
        self.t += 1
        infos = [{"cost": float(c), "other": i} for i, c in enumerate(costs)]
        obs = np.zeros((self.num_envs, 2), dtype=np.float32)
        return obs, rewards.astype(np.float32), dones.astype(bool), infos

    def close(self):
        pass

    def get_attr(self, attr_name, indices=None):
        return [None] * self.num_envs

    def set_attr(self, attr_name, value, indices=None):
        pass

    def env_method(self, method_name, *args, indices=None, **kwargs):
        return [None] * self.num_envs

    def env_is_wrapped(self, wrapper_class, indices=None):
        return [False] * self.num_envs


REWARDS = [[0.5, -0.25, 1.0], [0.125, 2.0, -3.0], [1.0, 1.0, 1.0]]
COSTS = [[0.0, 1.0, 0.5], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]
DONES = [[False, True, False], [True, False, False], [False, True, True]]


def _wrapped(multiplier=2.5):
    return LagrangianVecEnv(ScriptedVecEnv(REWARDS, COSTS, DONES), multiplier)


def test_the_wrapper_subtracts_the_multiplier_times_the_cost_exactly():
    venv = _wrapped(2.5)
    venv.reset()
    for t in range(3):
        _, rewards, dones, infos = venv.step(np.zeros(3, dtype=int))
        expected = np.asarray(REWARDS[t], dtype=np.float32) - np.float32(2.5) * np.asarray(
            COSTS[t], dtype=np.float32
        )
        np.testing.assert_array_equal(rewards, expected)
        assert rewards.dtype == np.float32
        np.testing.assert_array_equal(dones, DONES[t])
        assert [info["other"] for info in infos] == [0, 1, 2]  # the infos pass through
    assert venv.multiplier == 2.5


def test_a_zero_multiplier_leaves_the_reward_alone():
    venv = _wrapped(0.0)
    venv.reset()
    _, rewards, _, _ = venv.step(np.zeros(3, dtype=int))
    np.testing.assert_array_equal(rewards, np.asarray(REWARDS[0], dtype=np.float32))


def test_the_wrapper_sums_each_episodes_cost_and_hands_the_finished_ones_over_once():
    venv = _wrapped()
    venv.reset()
    venv.step(np.zeros(3, dtype=int))  # env 1 ends with cost 1; env 2 runs at 0.5
    np.testing.assert_array_equal(venv.running_costs, [0.0, 0.0, 0.5])
    assert venv.episode_costs() == [1.0]
    venv.step(np.zeros(3, dtype=int))  # env 0 ends with 0 + 1
    venv.step(np.zeros(3, dtype=int))  # env 1 ends with 0, env 2 with 0.5 + 0 + 1
    assert venv.pop_episode_costs() == [1.0, 1.0, 0.0, 1.5]
    assert venv.pop_episode_costs() == []
    np.testing.assert_array_equal(venv.running_costs, [0.0, 0.0, 0.0])


def test_a_reset_drops_the_unfinished_episodes_costs():
    venv = _wrapped()
    venv.reset()
    venv.step(np.zeros(3, dtype=int))
    venv.pop_episode_costs()
    venv.reset()
    np.testing.assert_array_equal(venv.running_costs, 0.0)
    assert venv.episode_costs() == []


def test_a_step_without_a_cost_or_with_a_bad_one_is_a_clear_error():
    with pytest.raises(ValueError, match="info has no 'cost' entry"):
        step_costs([{"cost": 0.0}, {"rate_limit_exceeded": True}])
    with pytest.raises(ValueError, match=r"must be finite and >= 0, got \[0.0, -1.0\]"):
        step_costs([{"cost": 0.0}, {"cost": -1.0}])
    with pytest.raises(ValueError, match="must be finite"):
        step_costs([{"cost": float("nan")}])
    np.testing.assert_array_equal(step_costs([{"cost": True}, {"cost": 0.0}]), [1.0, 0.0])


def test_the_multiplier_cannot_be_set_negative():
    venv = _wrapped(1.0)
    with pytest.raises(ValueError, match=r"multiplier=-0.5: must be finite and >= 0"):
        venv.multiplier = -0.5
    with pytest.raises(ValueError, match="multiplier=inf"):
        venv.multiplier = float("inf")
    with pytest.raises(ValueError, match=r"multiplier=-1\.0"):
        LagrangianVecEnv(ScriptedVecEnv(REWARDS, COSTS, DONES), -1.0)
    assert venv.multiplier == 1.0


# ------------------------------------------------------------------------------ dual ascent
def test_dual_ascent_moves_the_multiplier_by_the_step_times_the_excess_cost():
    assert dual_ascent(1.0, 0.26, SETTINGS) == pytest.approx(1.5)  # 1 + 2 x 0.25
    assert dual_ascent(0.3, 0.0, SETTINGS) == pytest.approx(0.28)  # 0.3 - 2 x 0.01
    assert dual_ascent(0.5, 0.01, SETTINGS) == 0.5  # at the limit: no move
    assert dual_ascent(0.01, 0.0, SETTINGS) == 0.0  # would be -0.01: clipped at 0
    assert dual_ascent(0.0, 0.0, SETTINGS) == 0.0


def _callback_on(venv, settings=SETTINGS, penalized=None):
    """A LagrangianCallback initialized on a stand-in model whose env is ``venv``."""
    logger = Logger(folder=None, output_formats=[])
    model = SimpleNamespace(get_env=lambda: venv, logger=logger, num_timesteps=0)
    callback = LagrangianCallback(settings, penalized=penalized)
    callback.init_callback(model)
    return callback, logger


def test_the_callback_ascends_on_the_rollouts_finished_episodes_and_logs():
    venv = _wrapped(1.0)
    callback, logger = _callback_on(venv)
    venv.reset()
    for _ in range(3):
        venv.step(np.zeros(3, dtype=int))
    callback.on_rollout_end()  # finished: 1, 1, 0, 1.5 -> mean 0.875
    assert venv.multiplier == pytest.approx(1.0 + 2.0 * (0.875 - 0.01))
    assert logger.name_to_value["lagrangian/episode_cost"] == pytest.approx(0.875)
    assert logger.name_to_value["lagrangian/multiplier"] == pytest.approx(venv.multiplier)
    assert callback.multiplier == venv.multiplier
    logger.dump()
    callback.on_rollout_end()  # no episode finished: no update, no cost logged
    assert venv.multiplier == pytest.approx(2.73)
    assert "lagrangian/episode_cost" not in logger.name_to_value
    assert logger.name_to_value["lagrangian/multiplier"] == pytest.approx(2.73)
    assert [h[2] for h in callback.history] == [pytest.approx(0.875), None]


def test_the_multiplier_falls_to_zero_and_stays_there_while_nothing_violates():
    settings = LagrangianSettings(cost_limit=0.25, multiplier_lr=1.0, initial_multiplier=0.6)
    safe = ScriptedVecEnv([[0.0, 0.0]] * 5, [[0.0, 0.0]] * 5, [[True, True]] * 5)
    venv = LagrangianVecEnv(safe, settings.initial_multiplier)
    callback, _ = _callback_on(venv, settings)
    venv.reset()
    seen = []
    for _ in range(5):
        venv.step(np.zeros(2, dtype=int))
        callback.on_rollout_end()
        seen.append(venv.multiplier)
    np.testing.assert_allclose(seen, [0.35, 0.1, 0.0, 0.0, 0.0])
    assert min(seen) >= 0.0


def test_the_callback_finds_the_wrapper_under_vecnormalize_and_refuses_an_env_without_one():
    venv = _wrapped(1.0)
    callback, _ = _callback_on(VecNormalize(venv, norm_reward=False))
    assert callback.penalized is venv
    with pytest.raises(ValueError, match="has no LagrangianVecEnv"):
        _callback_on(ScriptedVecEnv(REWARDS, COSTS, DONES))
    with pytest.raises(ValueError, match="must be a LagrangianSettings"):
        LagrangianCallback({"cost_limit": 0.01})


# ------------------------------------------------------------------------------ settings
@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"cost_limit": 1.5}, r"cost_limit=1.5: must lie in \[0, 1\]"),
        ({"cost_limit": -0.01}, r"cost_limit=-0.01: must lie in \[0, 1\]"),
        ({"multiplier_lr": 0}, r"multiplier_lr=0.0: must be positive"),
        ({"initial_multiplier": -1.0}, r"initial_multiplier=-1.0: must be non-negative"),
        ({"multiplier_lr": "fast"}, r"multiplier_lr='fast': must be a finite number"),
        ({"cost_limit": float("nan")}, r"cost_limit=nan: must be a finite number"),
    ],
)
def test_settings_validation_names_the_key(kwargs, message):
    good = {"cost_limit": 0.01, "multiplier_lr": 1.0, "initial_multiplier": 1.0}
    with pytest.raises(ValueError, match=message):
        LagrangianSettings(**{**good, **kwargs})
    with pytest.raises(ValueError, match=rf"crew_lagrangian.yaml: lagrangian: {message}"):
        load_train_config(CREW_LAGRANGIAN, {"lagrangian": {**good, **kwargs}})


def test_the_config_section_refuses_unknown_missing_and_non_mapping_keys():
    with pytest.raises(ValueError, match=r"unknown key in lagrangian 'cost_limt' \(did you mean"):
        load_train_config(
            CREW_LAGRANGIAN,
            {"lagrangian": {"cost_limt": 0.1, "multiplier_lr": 1.0, "initial_multiplier": 0.0}},
        )
    with pytest.raises(ValueError, match="lagrangian: missing key 'multiplier_lr'"):
        load_train_config(CREW_LAGRANGIAN, {"lagrangian": {"cost_limit": 0.1}})
    with pytest.raises(ValueError, match=r"lagrangian must be a mapping, got 0\.01"):
        load_train_config(CREW_LAGRANGIAN, {"lagrangian": 0.01})


def test_the_constrained_recipe_loads_and_a_plain_config_has_no_section():
    config = load_train_config(CREW_LAGRANGIAN)
    assert config.lagrangian == LagrangianSettings(0.01, 1.0, 1.0)
    assert config.env_id == "MassProps/SaferInertiaCrew-v0"
    kwargs = config.env_kwargs
    assert kwargs["rate_shield"] is False and kwargs["rate_limit_penalty"] == 0.0
    assert kwargs["plant"] == "population" and kwargs["reward_mode"] == "crlb"
    assert kwargs["observe_estimator"] is True
    assert parse_train_config(config.as_dict()) == config
    assert config.as_dict()["lagrangian"]["cost_limit"] == 0.01
    plain = load_train_config("configs/train/population_large_batch.yaml")
    assert plain.lagrangian is None and "lagrangian" not in plain.as_dict()
    assert parse_train_config({**plain.as_dict(), "lagrangian": None}) == plain


def test_only_a_constrained_config_wraps_the_training_env():
    plain = build_training_env(load_train_config(None, {"n_envs": 2}))
    assert not isinstance(plain, LagrangianVecEnv)
    plain.close()
    config = load_train_config(CREW_LAGRANGIAN, {"n_envs": 2})
    venv = build_training_env(config)
    assert isinstance(venv, LagrangianVecEnv) and venv.multiplier == 1.0
    venv.reset()
    _, _, _, infos = venv.step(np.zeros(2, dtype=int))
    assert all(info["cost"] in (0.0, 1.0) for info in infos)
    venv.close()


# ------------------------------------------------------------------------------ a tiny run
def _scalars(run_dir, tag):
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    (events,) = {p.parent for p in (run_dir / "tb").rglob("events.out.tfevents.*")}
    accumulator = EventAccumulator(str(events))
    accumulator.Reload()
    if tag not in accumulator.Tags()["scalars"]:
        return []
    return [(e.step, e.value) for e in accumulator.Scalars(tag)]


def test_a_tiny_constrained_run_trains_and_logs_the_multiplier(tmp_path):
    base = load_train_config(CREW_LAGRANGIAN, {"n_envs": 4, "total_timesteps": 1024})
    data = base.as_dict()
    data["ppo"].update(n_steps=128, batch_size=256, n_epochs=1)
    data["eval"].update(freq=1024, n_episodes=4)
    data["checkpoint_freq"] = 0
    config = parse_train_config(data)
    config = dataclasses.replace(config, lagrangian=SETTINGS)
    summary = train(config, tmp_path / "run", progress_bar=False)
    assert summary["timesteps"] == 1024
    multipliers = _scalars(tmp_path / "run", "lagrangian/multiplier")
    costs = dict(_scalars(tmp_path / "run", "lagrangian/episode_cost"))
    assert [step for step, _ in multipliers] == [512, 1024]  # one per rollout of 4 x 128
    before = SETTINGS.initial_multiplier
    for step, value in multipliers:  # each logged value is the dual step from the last
        expected = before if step not in costs else dual_ascent(before, costs[step], SETTINGS)
        assert value == pytest.approx(expected, rel=1e-6) and value >= 0
        before = value
    assert costs and all(0.0 <= c <= 1.0 for c in costs.values())
    assert summary["lagrange_multiplier"] == pytest.approx(before, rel=1e-6)
    saved = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert saved["lagrange_multiplier"] == summary["lagrange_multiplier"]
    frozen = yaml.safe_load((tmp_path / "run" / "config.yaml").read_text())
    assert frozen["lagrangian"] == dataclasses.asdict(SETTINGS)
