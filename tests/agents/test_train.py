"""Training: a tiny run end to end, determinism, save/load/resume, env seeding (the training
config itself: tests/agents/test_config.py)."""

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from stable_baselines3 import PPO

from agents.config import load_train_config
from agents.train import (
    TRAINING_SEED_OFFSET,
    build_training_env,
    seed_training_env,
    train,
    training_env_seeds,
)

TINY = {"total_timesteps": 2048, "n_envs": 4, "checkpoint_freq": 1024}


def _tiny(**extra):
    overrides = {**TINY, **extra}
    config = load_train_config(overrides={k: v for k, v in overrides.items() if k != "eval"})
    data = config.as_dict()
    data["ppo"].update(n_steps=256, batch_size=256, n_epochs=2)
    data["eval"].update(freq=1024, n_episodes=8)
    from agents.config import parse_train_config

    return parse_train_config(data)


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("run")
    train(_tiny(), run, command="massprops train (test)", progress_bar=False)
    return run


def test_tiny_run_writes_the_run_folder(tiny_run):
    for name in (
        "config.yaml",
        "command.txt",
        "final_model.zip",
        "best_model.zip",
        "evaluations.npz",
        "training_curve.png",
        "summary.json",
    ):
        assert (tiny_run / name).exists(), name
    assert list((tiny_run / "checkpoints").glob("*.zip"))
    assert list((tiny_run / "tb").rglob("events.out.tfevents.*"))
    frozen = yaml.safe_load((tiny_run / "config.yaml").read_text())
    assert frozen["total_timesteps"] == 2048 and frozen["env_id"] == "MassProps/SaferInertia-v0"
    curve = np.load(tiny_run / "evaluations.npz")
    assert curve["timesteps"][-1] >= 2048 and np.all(curve["eps_I_median"] > 0)
    summary = json.loads((tiny_run / "summary.json").read_text())
    assert summary["timesteps"] == 2048
    assert summary["training_env_seeds"] == training_env_seeds(0, 4)
    assert (tiny_run / "massprops.json").exists()


def test_same_seed_same_training_run(tiny_run, tmp_path):
    again = tmp_path / "again"
    train(_tiny(), again, progress_bar=False)
    first = PPO.load(tiny_run / "final_model.zip", device="cpu").policy.state_dict()
    second = PPO.load(again / "final_model.zip", device="cpu").policy.state_dict()
    for key in first:
        np.testing.assert_array_equal(first[key].numpy(), second[key].numpy())
    other = tmp_path / "other"
    train(_tiny(seed=1), other, progress_bar=False)
    third = PPO.load(other / "final_model.zip", device="cpu").policy.state_dict()
    assert any(not np.array_equal(first[k].numpy(), third[k].numpy()) for k in first)


def test_resume_continues_the_step_count_and_the_validation_history(tiny_run, tmp_path):
    resumed = tmp_path / "resumed"
    summary = train(_tiny(total_timesteps=3072), resumed, resume=tiny_run, progress_bar=False)
    model = PPO.load(resumed / "final_model.zip", device="cpu")
    assert model.num_timesteps == 3072 and summary["resumed_from_timesteps"] == 2048
    before = np.load(tiny_run / "evaluations.npz")
    after = np.load(resumed / "evaluations.npz")
    count = len(before["timesteps"])
    np.testing.assert_array_equal(after["score"][:count], before["score"])
    assert after["timesteps"][-1] == 3072 and len(after["timesteps"]) > count
    # The best of the whole run: the old best model came along unless a new one beat it.
    assert (resumed / "best_model.zip").exists()
    assert json.loads((resumed / "summary.json").read_text())["best_validation_score"] == (
        pytest.approx(float(np.min(after["score"])))
    )
    # The resumed part draws new env streams instead of replaying the first plants.
    assert set(summary["training_env_seeds"]).isdisjoint(
        json.loads((tiny_run / "summary.json").read_text())["training_env_seeds"]
    )
    with pytest.raises(ValueError, match="trained 2048 steps already"):
        train(_tiny(total_timesteps=2048), tmp_path / "again", resume=tiny_run, progress_bar=False)


def test_saved_model_loads_and_acts(tiny_run):
    model = PPO.load(tiny_run / "best_model.zip", device="cpu")
    action, _ = model.predict(
        np.zeros(model.observation_space.shape, dtype=np.float32), deterministic=True
    )
    assert 0 <= int(action) < 13


def test_observation_normalization_is_saved_and_used_by_evaluation(tmp_path):
    from agents.evaluate import make_policy

    run = tmp_path / "normalized"
    config = _tiny(normalize_observations=True)
    train(config, run, progress_bar=False)
    assert (run / "vecnormalize.pkl").exists() and (run / "best_vecnormalize.pkl").exists()
    policy = make_policy(str(run), config.env_id, config.env_kwargs)
    assert policy.obs_rms is not None and np.all(policy.obs_rms.var > 0)


def test_a_time_limit_ends_training_early_and_finishes_the_run(tmp_path):
    config = load_train_config(
        None,
        {"total_timesteps": 10_000_000, "n_envs": 4, "time_limit_minutes": 0.05},
    )
    config = dataclasses.replace(config, eval=dataclasses.replace(config.eval, n_episodes=4))
    train(config, tmp_path / "run", progress_bar=False)
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["stopped_by_time_limit"] is True
    assert 0 < summary["timesteps"] < 10_000_000 and summary["wall_seconds"] < 60
    assert (tmp_path / "run" / "final_model.zip").exists()
    with pytest.raises(ValueError, match="time_limit_minutes=-1"):
        load_train_config(None, {"time_limit_minutes": -1})


# ------------------------------------------------------------------------------ env seeding
VALIDATION = range(500_000, 500_000 + 64)  # EvalParams: seed, n_episodes
HELD_OUT = range(100_000, 100_200)  # the evaluation's test plants
OPEN_LOOP = range(900_000, 1_000_000)  # the open-loop optimizer's training plants and beyond


def test_sequence_seeding_gives_runs_of_nearby_seeds_no_common_stream():
    streams = [training_env_seeds(seed, 16) for seed in range(5)]
    assert all(len(set(s)) == 16 for s in streams)
    assert len(set().union(*streams)) == 5 * 16
    every = set().union(*streams)
    assert min(every) >= TRAINING_SEED_OFFSET
    assert not every & (set(VALIDATION) | set(HELD_OUT) | set(OPEN_LOOP))
    assert training_env_seeds(3, 16) == training_env_seeds(3, 16)  # same seed, same streams
    assert training_env_seeds(3, 8) == training_env_seeds(3, 16)[:8]
    assert set(training_env_seeds(3, 16, resumed_at=2048)).isdisjoint(training_env_seeds(3, 16))
    # SB3's s + i: seeds 0-4 of a 16-env run share most of their streams.
    consecutive = [set(training_env_seeds(seed, 16, "consecutive")) for seed in range(5)]
    assert len(consecutive[0] & consecutive[1]) == 15
    with pytest.raises(ValueError, match="env_seeding='random'"):
        training_env_seeds(0, 4, "random")


@pytest.mark.parametrize("env_seeding", ["consecutive", "sequence"])
def test_the_training_envs_are_reset_with_the_run_seeds(env_seeding):
    """After PPO's constructor (which seeds the env SB3's way), the next reset uses the
    run's env seeds: consecutive seeds s + i as before, sequence seeds the derived ones."""
    from massprops_env.vector_env import SaferVectorEnv

    config = _tiny(seed=3, env_seeding=env_seeding)
    venv = build_training_env(config)
    PPO("MlpPolicy", venv, seed=config.seed, device="cpu", n_steps=64, batch_size=64)
    seeds = seed_training_env(venv, config)
    venv.reset()
    expected = [3, 4, 5, 6] if env_seeding == "consecutive" else training_env_seeds(3, 4)
    assert seeds == expected
    reference = SaferVectorEnv(num_envs=4, autoreset_mode="SameStep", **config.env_kwargs)
    reference.reset(seed=expected)
    engine = venv.unwrapped.vector_env.unwrapped.engine
    np.testing.assert_array_equal(engine.inertia, reference.engine.inertia)
    venv.close()


@pytest.mark.parametrize(
    "path",
    sorted(Path(__file__).resolve().parents[2].glob("results/*/config.yaml")),
    ids=lambda p: p.parent.name,
)
def test_committed_runs_say_how_their_env_seeds_were_drawn(path):
    """The runs trained before the independent streams say "consecutive" (so they can be
    reproduced); the later ones "sequence", and their summary lists the seeds that gives."""
    config = yaml.safe_load(path.read_text())
    assert config["env_seeding"] in ("consecutive", "sequence")
    summary_path = path.with_name("summary.json")
    if config["env_seeding"] == "sequence" and summary_path.exists():
        summary = json.loads(summary_path.read_text())
        expected = training_env_seeds(config["seed"], config["n_envs"], "sequence")
        assert summary["training_env_seeds"] == expected
