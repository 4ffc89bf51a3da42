import dataclasses
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import massprops_env  # noqa: F401  (registers the ids)
from massprops_env.config import (
    CONFIG_DIR,
    ENV_DEFAULTS,
    FULL_ENV_ID,
    INERTIA_ENV_ID,
    EnvConfig,
    load_env_config,
)

ENV_FILES = sorted((CONFIG_DIR / "env").glob("*.yaml"))


def test_there_are_env_variant_files():
    names = {path.stem for path in ENV_FILES}
    assert {"nominal", "randomized", "bias_compensated", "full"} <= names


@pytest.mark.parametrize("path", ENV_FILES, ids=lambda p: p.stem)
def test_every_shipped_variant_loads_and_makes_an_env(path):
    env_id, kwargs = load_env_config(path)
    env = gym.make(env_id, **kwargs)
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    assert env.unwrapped.config == EnvConfig(
        **{**kwargs, "gyro_bias_deg_s": tuple(kwargs["gyro_bias_deg_s"])}
    )


def test_variant_values_reach_the_env():
    env_id, kwargs = load_env_config("nominal")
    assert env_id == INERTIA_ENV_ID and kwargs["plant"] == "nominal"
    env_id, kwargs = load_env_config("full")
    assert env_id == FULL_ENV_ID and kwargs["estimate_com"] and kwargs["jet_budget"] == 68.0


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "variant.yaml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        (
            "env_kwargs:\n  jet_budjet: 10\n",
            "unknown env kwarg 'jet_budjet' \\(did you mean 'jet_budget'\\?\\)",
        ),
        ("env_kwargs:\n  plant: huge\n", "plant='huge': must be one of"),
        (
            "env_kwargs:\n  decision_interval: 0.013\n",
            "decision_interval=0.013: must be a whole number of gyro samples",
        ),
        ("env_kwargs:\n  episode_duration: 60.5\n", "episode_duration=60.5"),
        ("env_kwargs:\n  jet_budget: -1\n", "jet_budget=-1.0: must be non-negative"),
        ("env_kwargs:\n  observe_estimator: 3\n", "observe_estimator=3: must be true or false"),
        ("env_kwargs:\n  n_substeps: 0\n", "n_substeps=0: must be a positive integer"),
        ("env_kwargs:\n  gyro_bias_deg_s: [0, 1]\n", "gyro_bias_deg_s"),
        ("env_kwargs:\n  cond_weight: .nan\n", "cond_weight=nan: must be a finite number"),
        ("env_id: MassProps/Other-v0\n", "env_id='MassProps/Other-v0'"),
        ("envkwargs: {}\n", "unknown key in .* 'envkwargs'"),
        ("- a\n- b\n", "must hold a mapping"),
        ("env_kwargs: [\n", "not valid YAML"),
    ],
)
def test_bad_files_name_the_field(tmp_path, text, message):
    with pytest.raises(ValueError, match=message):
        load_env_config(_write(tmp_path, text))


def test_missing_file_is_named(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        load_env_config(tmp_path / "nope.yaml")


def test_registered_defaults_are_the_configs():
    for env_id, config in ENV_DEFAULTS.items():
        spec = gym.spec(env_id)
        assert spec.kwargs == config.as_kwargs()
        assert spec.max_episode_steps == config.max_episode_steps
    assert ENV_DEFAULTS[INERTIA_ENV_ID].max_episode_steps == 60
    assert ENV_DEFAULTS[FULL_ENV_ID].max_episode_steps == 64


def test_config_fields_have_docs():
    doc = EnvConfig.__doc__
    for field in dataclasses.fields(EnvConfig):
        assert f"{field.name}:" in doc


def test_derived_quantities():
    config = EnvConfig(decision_interval=0.5, episode_duration=60.0)
    assert config.samples_per_step == 25 and config.max_episode_steps == 120
    assert np.isclose(EnvConfig().samples_per_step, 50)


def test_episode_params_are_the_config_in_si_units():
    config = EnvConfig(
        rate_limit_deg_s=45.0, axis_tilt_deg=5.0, gyro_noise_deg_s=0.2, estimator="bias_compensated"
    )
    params = config.episode_params()
    assert np.isclose(params.rate_limit, np.deg2rad(45.0))
    assert np.isclose(params.plants.axis_tilt, np.deg2rad(5.0))
    assert np.isclose(params.model.gyro.noise_sd, np.deg2rad(0.2))
    assert (
        params.estimator.compensate_bias and params.estimator.noise_sd == params.model.gyro.noise_sd
    )
    assert params.max_steps == config.max_episode_steps
    assert params.samples_per_step == config.samples_per_step
