"""Time to quality: checkpoints timed by the validation history, held-out medians that are
the evaluation's own, and errors for folders that cannot be timed."""

import numpy as np
import pytest
from stable_baselines3 import PPO

from agents.config import load_train_config, parse_train_config
from agents.rollout import SB3Policy, rollout
from agents.time_to_quality import format_table, run_checkpoints, time_to_quality, write_outputs
from agents.train import train
from massprops_env.vector_env import SaferVectorEnv

SEEDS = (100000, 6)


@pytest.fixture(scope="module")
def timed_run(tmp_path_factory):
    config = load_train_config(
        overrides={"total_timesteps": 2048, "n_envs": 4, "checkpoint_freq": 1024}
    )
    data = config.as_dict()
    data["ppo"].update(n_steps=256, batch_size=256, n_epochs=2)
    data["eval"].update(freq=1024, n_episodes=4)
    run = tmp_path_factory.mktemp("timed")
    train(parse_train_config(data), run, command="test")
    return run


def test_the_validation_history_records_increasing_wall_times(timed_run):
    history = np.load(timed_run / "evaluations.npz")
    seconds = history["wall_seconds"]
    assert len(seconds) == len(history["timesteps"]) >= 2
    assert np.all(seconds > 0) and np.all(np.diff(seconds) > 0)


def test_checkpoints_are_timed_by_interpolating_the_validation_history(timed_run):
    points = run_checkpoints(timed_run)
    history = np.load(timed_run / "evaluations.npz")
    assert [p[0] for p in points] == sorted(p[0] for p in points)
    assert points[-1][2].name == "final_model.zip"
    for steps, seconds, _ in points:
        expected = np.interp(steps, history["timesteps"], history["wall_seconds"])
        assert seconds == pytest.approx(expected)
        assert 0 < seconds <= history["wall_seconds"][-1]


def test_time_to_quality_scores_each_checkpoint_as_the_evaluation_does(timed_run, tmp_path):
    summary = time_to_quality([timed_run], SEEDS, levels=("triple",), generations=(1,))
    curve = summary["ppo"][timed_run.name]
    assert len(curve) == len(run_checkpoints(timed_run))
    env = SaferVectorEnv(num_envs=SEEDS[1], observe_estimator=True, autoreset_mode="SameStep")
    final = SB3Policy(PPO.load(timed_run / "final_model.zip", device="cpu"))
    assert curve[-1]["eps_I_median"] == pytest.approx(
        float(np.median(rollout(final, env, seed=SEEDS[0]).eps_I)), rel=1e-12
    )
    assert summary["openloop"][0]["generations"] == 1 and summary["openloop"][0]["seconds"] > 0
    assert set(summary["levels"]) == {"triple"}
    table = format_table(summary)
    assert f"PPO {timed_run.name}" in table and "openloop (CEM)" in table
    write_outputs(summary, tmp_path)
    for name in ("time_to_quality.json", "time_to_quality.md", "time_to_quality.png"):
        assert (tmp_path / name).stat().st_size > 0


def test_folders_without_timed_history_are_refused_before_any_work(tmp_path, timed_run):
    with pytest.raises(ValueError, match=r"no evaluations\.npz"):
        run_checkpoints(tmp_path)
    history = dict(np.load(timed_run / "evaluations.npz"))
    history.pop("wall_seconds")
    old = tmp_path / "old"
    old.mkdir()
    np.savez(old / "evaluations.npz", **history)
    with pytest.raises(ValueError, match="no wall times"):
        run_checkpoints(old)
    with pytest.raises(ValueError, match="unknown policy"):
        time_to_quality([timed_run], SEEDS, levels=("no_such_policy",))
