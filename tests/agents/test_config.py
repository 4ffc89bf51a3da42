"""The training config: YAML to frozen, validated dataclasses, and back."""

import re

import numba
import pytest
import torch

from agents.config import (
    CONFIG_DIR,
    DEFAULT_TRAIN_CONFIG,
    EvalParams,
    PPOParams,
    load_train_config,
    parse_train_config,
    set_threads,
)


def test_the_run_config_round_trips_through_its_dict():
    config = load_train_config("configs/train/full.yaml")
    assert parse_train_config(config.as_dict()) == config
    assert isinstance(config.as_dict()["ppo"]["net_arch"], list)  # YAML-friendly


def test_overrides_replace_top_level_keys_and_merge_the_env_kwargs():
    base = load_train_config("configs/train/inertia.yaml")
    config = load_train_config(
        "inertia", {"seed": 9, "n_envs": 2, "env_kwargs": {"jet_budget": 12.0}}
    )
    assert (config.seed, config.n_envs, config.env_kwargs["jet_budget"]) == (9, 2, 12.0)
    assert config.env_kwargs["observe_estimator"] == base.env_kwargs["observe_estimator"]
    assert load_train_config() == load_train_config(DEFAULT_TRAIN_CONFIG)


def test_an_error_names_the_file_it_came_from(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("eval: [1, 2]\n")
    with pytest.raises(ValueError, match=f"^{re.escape(str(path))}: eval must be a mapping"):
        load_train_config(path)
    with pytest.raises(ValueError, match="n_episodes=-1"):
        EvalParams(n_episodes=-1)
    with pytest.raises(ValueError, match=r"^config: n_envs=0: must be at least 1"):
        parse_train_config({"n_envs": 0})


def test_set_threads_gives_torch_and_numba_the_configs_threads():
    saved = torch.get_num_threads(), numba.get_num_threads()
    try:
        set_threads(load_train_config(None, {"torch_threads": 1, "env_threads": 1}))
        assert (torch.get_num_threads(), numba.get_num_threads()) == (1, 1)
    finally:
        torch.set_num_threads(saved[0])
        numba.set_num_threads(saved[1])


def test_unknown_config_keys_and_values_are_named(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("env_id: MassProps/SaferInertia-v0\nppo:\n  learning_rat: 0.1\n")
    with pytest.raises(ValueError, match="unknown key in ppo 'learning_rat'"):
        load_train_config(path)
    path.write_text("ppo:\n  gamma: 1.5\n")
    with pytest.raises(ValueError, match=r"gamma=1\.5"):
        load_train_config(path)
    path.write_text("n_envs: two\n")
    with pytest.raises(ValueError, match="n_envs='two'"):
        load_train_config(path)
    with pytest.raises(ValueError, match="net_arch"):
        PPOParams(net_arch=[64, 0])


def test_linear_learning_rate_schedule():
    kwargs = PPOParams(learning_rate=1e-3, learning_rate_schedule="linear").sb3_kwargs()
    schedule = kwargs["learning_rate"]
    assert schedule(1.0) == 1e-3 and schedule(0.25) == pytest.approx(2.5e-4)
    assert PPOParams().sb3_kwargs()["learning_rate"] == 3e-4
    with pytest.raises(ValueError, match="learning_rate_schedule='cosine'"):
        PPOParams(learning_rate_schedule="cosine")


def test_kl_early_stopping_reaches_ppo_only_when_asked_for():
    assert PPOParams().sb3_kwargs()["target_kl"] is None
    assert PPOParams(target_kl=0.02).sb3_kwargs()["target_kl"] == 0.02
    with pytest.raises(ValueError, match=r"target_kl=-0\.1: must be >= 0"):
        PPOParams(target_kl=-0.1)


@pytest.mark.parametrize(
    "path", sorted((CONFIG_DIR / "train").glob("*.yaml")), ids=lambda p: p.stem
)
def test_every_shipped_training_config_loads(path):
    config = load_train_config(path)
    assert config.total_timesteps >= 1_000_000 and config.torch_threads == 1


def test_env_seeding_is_validated_and_frozen_in_the_run_config():
    with pytest.raises(ValueError, match="env_seeding='spaced'"):
        load_train_config(None, {"env_seeding": "spaced"})
    assert load_train_config().env_seeding == "sequence"
    assert load_train_config(None, {"env_seeding": "consecutive"}).as_dict()["env_seeding"] == (
        "consecutive"
    )
