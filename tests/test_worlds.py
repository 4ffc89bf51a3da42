"""The registered worlds: every id is made, checked and trained by a third party's PPO, its
defaults are its world's, and the docs' environment table is the one the worlds give."""

import ast
import json
import math
import subprocess
import sys
import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env

import massprops_env  # noqa: F401  (registers the ids)
from massprops_env import worlds
from massprops_env.config import (
    ENV_DEFAULTS,
    EnvConfig,
    error_preset,
    load_env_config,
)
from massprops_env.vector_env import SaferVectorEnv
from massprops_env.worlds import WORLDS, World, environment_table, world

ROOT = Path(__file__).resolve().parents[1]
IDS = list(WORLDS)


def test_every_world_is_registered_with_its_validated_defaults():
    assert list(ENV_DEFAULTS) == IDS and len(IDS) == 6
    for env_id, w in WORLDS.items():
        assert ENV_DEFAULTS[env_id] == EnvConfig(**w.kwargs)
        spec = gym.spec(env_id)
        assert spec.kwargs == ENV_DEFAULTS[env_id].as_kwargs()
        assert spec.max_episode_steps == ENV_DEFAULTS[env_id].max_episode_steps
        assert spec.vector_entry_point == "massprops_env.vector_env:SaferVectorEnv"
        assert w.history and w.history[0].startswith("v0:")
    for env_id in (worlds.INERTIA_CREW_ID, worlds.FULL_CREW_ID):
        config = ENV_DEFAULTS[env_id]
        assert (config.plant, config.rate_shield, config.reward_mode) == (
            "population",
            True,
            "crlb",
        )
    for env_id in (worlds.INERTIA_FLIGHT_ID, worlds.FULL_FLIGHT_ID):
        config = ENV_DEFAULTS[env_id]
        assert config.reward_mode == "posterior" and config.priors is None
        assert config.calibration_priors() is not None  # the world's own bounds as priors
        assert {f: getattr(config, f) for f in worlds.FLIGHT_ERRORS} == dict(worlds.FLIGHT_ERRORS)


def test_the_flight_errors_are_the_flight_preset():
    assert dict(worlds.FLIGHT_ERRORS) == error_preset("flight")


def test_the_table_defaults_are_the_configs():
    defaults = EnvConfig()
    for name, value in worlds.TABLE_DEFAULTS.items():
        assert getattr(defaults, name) == value, name


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasiums_checker_passes_without_warnings(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        # The renderer is every world's own (tests/test_env.py and test_render.py check it).
        gym_check_env(gym.make("massprops_env:" + env_id).unwrapped, skip_render_check=True)


@pytest.mark.parametrize("env_id", IDS)
def test_the_vector_entry_point_resets_and_steps(env_id):
    env = gym.make_vec(env_id, num_envs=2, vectorization_mode="vector_entry_point")
    assert isinstance(env.unwrapped, SaferVectorEnv)
    obs, info = env.reset(seed=0)
    assert obs.shape == (2, *env.single_observation_space.shape)
    env.action_space.seed(0)
    for _ in range(3):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert np.all(np.isfinite(obs)) and np.all(np.isfinite(reward))
    assert not terminated.any() and not truncated.any()
    assert info["jet_seconds_used"].shape == (2,) and np.all(info["cost"] == 0.0)
    config = ENV_DEFAULTS[env_id]
    assert ("shielded" in info) == config.rate_shield
    assert ("posterior_I" in info) == (config.reward_mode == "posterior")
    assert ("eps_R" in info) == config.estimate_com


def test_a_config_file_names_any_world(tmp_path):
    path = tmp_path / "crew.yaml"
    path.write_text(f"env_id: {worlds.FULL_CREW_ID}\nenv_kwargs:\n  jet_budget: 40\n")
    env_id, kwargs = load_env_config(path)
    assert env_id == worlds.FULL_CREW_ID
    assert kwargs == {**ENV_DEFAULTS[worlds.FULL_CREW_ID].as_kwargs(), "jet_budget": 40.0}
    path.write_text("env_id: MassProps/SaferInertiaCrow-v0\n")
    with pytest.raises(
        ValueError,
        match=r"env_id='MassProps/SaferInertiaCrow-v0' in .*crew.yaml: must be one of the "
        r"registered ids \(did you mean 'MassProps/SaferInertiaCrew-v0'\?\)",
    ):
        load_env_config(path)


def test_an_unknown_world_or_a_bad_world_is_refused():
    assert world("massprops_env:" + worlds.INERTIA_FLIGHT_ID) is WORLDS[worlds.INERTIA_FLIGHT_ID]
    with pytest.raises(ValueError, match=r"unknown world id 'MassProps/SaferFlight-v0'.*known: "):
        world("MassProps/SaferFlight-v0")
    with pytest.raises(ValueError, match=r"World 'X-v0': estimator='mle' must be one of lse, ml"):
        World("X-v0", {"estimate_com": False}, "mle", "crlb", "x")
    with pytest.raises(ValueError, match=r"World 'X-v0': bound='fisher' must be one of crlb"):
        World("X-v0", {"estimate_com": False}, "ml", "fisher", "x")


def test_the_docs_environment_table_is_the_worlds():
    page = (ROOT / "docs/environments.md").read_text()
    table = environment_table()
    assert table in page
    rows = [line for line in page.splitlines() if line.startswith("|")]
    assert rows == table.splitlines()  # the page holds that table and no other
    assert len(rows) == 2 + len(WORLDS)
    for env_id in IDS:
        assert sum(f"`{env_id}`" in row for row in rows) == 1
    assert "environments.md" in (ROOT / "mkdocs.yml").read_text()


CLEANRL = ROOT / "tests/cleanrl_ppo.py"


def test_the_cleanrl_script_imports_only_gymnasium_numpy_torch_and_the_standard_library():
    tree = ast.parse(CLEANRL.read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module:
            imported.add(node.module.split(".")[0])
    third_party = imported - set(sys.stdlib_module_names) - {"__future__"}
    assert third_party == {"gymnasium", "numpy", "torch"}


@pytest.mark.slow  # a fresh process loads the compiled core and certifies the crew's shield
def test_cleanrls_ppo_trains_on_every_world_by_id_alone():
    """A subprocess that imports no project module: the script makes each env by its id."""
    done = subprocess.run(
        [
            sys.executable,
            str(CLEANRL),
            "--env-id",
            *IDS,
            "--total-timesteps",
            "256",
            "--num-envs",
            "2",
            "--num-steps",
            "64",
            "--update-epochs",
            "2",
            "--num-minibatches",
            "2",
            "--seed",
            "3",
        ],
        capture_output=True,
        text=True,
        timeout=600,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr[-4000:]
    runs = [json.loads(line) for line in done.stdout.splitlines()]
    assert [run["env_id"] for run in runs] == IDS
    for run in runs:
        assert run["global_step"] == 256 and run["updates"] == 2, run
        assert run["parameter_change"] > 0, run
        for key in ("policy_loss", "value_loss", "entropy", "approx_kl"):
            assert math.isfinite(run[key]), (key, run)
        assert run["entropy"] > 0, run
        # 128 steps per env, 60- or 64-step episodes: every env finished one at least
        assert len(run["episode_returns"]) >= 2, run
        assert all(math.isfinite(r) for r in run["episode_returns"]), run
