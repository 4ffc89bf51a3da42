import dataclasses
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import massprops_env  # noqa: F401  (registers the ids)
from massprops_env.config import (
    CONFIG_DIR,
    ENV_DEFAULTS,
    ERROR_FIELDS,
    ERROR_PRESETS,
    FULL_ENV_ID,
    INERTIA_ENV_ID,
    SINGLE_SOURCE_PRESETS,
    EnvConfig,
    config_names,
    config_path,
    error_preset,
    load_env_config,
)

ENV_FILES = sorted((CONFIG_DIR / "env").glob("*.yaml"))


def test_config_names_and_paths_resolve_alike(tmp_path):
    """A shipped config by its bare name, and a user's file by its path, wherever a name goes."""
    assert {"flight", "paper", "nominal"} <= set(config_names("env"))
    assert {"default", "inertia_information"} <= set(config_names("train"))
    assert config_path("flight", "env") == CONFIG_DIR / "env" / "flight.yaml"
    own = tmp_path / "my_world.yaml"
    own.write_text("env_id: MassProps/SaferInertia-v0\nenv_kwargs: {thrust_error: 0.02}\n")
    assert config_path(own, "env") == own
    assert load_env_config(str(own))[1]["thrust_error"] == 0.02
    with pytest.raises(ValueError, match=r"unknown env config 'fligt' \(did you mean 'flight'"):
        config_path("fligt", "env")
    with pytest.raises(ValueError, match=r"env config file '.*nothere.yaml' does not exist"):
        config_path(tmp_path / "nothere.yaml", "env")
    with pytest.raises(ValueError, match="unknown config kind 'envs'"):
        config_names("envs")


def test_the_configs_are_installed_as_package_data():
    import importlib.resources

    packaged = importlib.resources.files("massprops_env.configs")
    assert (packaged / "env" / "flight.yaml").is_file()
    assert (packaged / "train" / "default.yaml").read_text() == (
        CONFIG_DIR / "train" / "default.yaml"
    ).read_text()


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


# ---------------------------------------------------------------- error presets (realism)


def test_every_error_preset_loads_and_validates():
    for name in ERROR_PRESETS:
        env_id, kwargs = load_env_config(name)
        assert env_id == "MassProps/SaferInertia-v0"
        config = EnvConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in kwargs.items()})
        assert config.error_sources().any == (name != "paper")
    assert not any(error_preset("paper").values())


def test_each_single_source_preset_is_one_flight_value_alone():
    flight = error_preset("flight")
    assert all(flight[f] > 0 for f in ERROR_FIELDS)
    seen = set()
    for name in SINGLE_SOURCE_PRESETS:
        on = {f: v for f, v in error_preset(name).items() if v}
        assert len(on) == 1, name
        ((field, value),) = on.items()
        assert value == flight[field], name
        seen.add(field)
    assert seen == set(ERROR_FIELDS)


def test_the_robust_training_run_trains_on_the_flight_preset():
    from agents.config import load_train_config

    config = load_train_config("configs/train/robust.yaml")
    assert {f: config.env_kwargs[f] for f in ERROR_FIELDS} == error_preset("flight")


def test_the_flight_information_run_trains_on_the_flight_preset_with_the_posterior_reward():
    from agents.config import load_train_config

    config = load_train_config("configs/train/flight_information.yaml")
    assert {f: config.env_kwargs[f] for f in ERROR_FIELDS} == error_preset("flight")
    assert config.env_kwargs["reward_mode"] == "posterior"
    assert config.env_kwargs["priors"] is None  # the world's own bounds
    assert EnvConfig(**config.env_kwargs).calibration_priors() is not None


def test_unknown_error_preset_names_it():
    with pytest.raises(ValueError, match=r"unknown error preset 'flihgt'.*did you mean 'flight'"):
        error_preset("flihgt")


@pytest.mark.parametrize(
    "field, value, message",
    [
        ("thrust_error", -0.01, "non-negative"),
        ("thrust_error", 1.0, "below 1"),
        ("gyro_scale_error", 2.0, "below 1"),
        ("jet_misalignment_deg", 91.0, "at most 90"),
        ("gyro_misalignment_deg", 120.0, "at most 90"),
        ("gyro_bias_range_deg_s", -0.05, "non-negative"),
        ("gyro_quantization_deg_s", -1.0, "non-negative"),
        ("aero_torque_nm", -7e-4, "non-negative"),
    ],
)
def test_bad_error_fields_name_the_field(field, value, message):
    with pytest.raises(ValueError, match=rf"{field}=.*{message}"):
        EnvConfig(**{field: value})


def test_error_fields_reach_the_core_in_si_units():
    config = EnvConfig(jet_misalignment_deg=1.0, gyro_quantization_deg_s=0.025, aero_torque_nm=7e-4)
    sources = config.episode_params().errors
    assert sources.jet_misalignment == pytest.approx(math.radians(1.0))
    assert sources.gyro_quantization == pytest.approx(math.radians(0.025))
    assert sources.aero_torque == 7e-4 and sources.thrust_error == 0.0
