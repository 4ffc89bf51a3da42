"""The PPO measurement: a short run of a training config's recipe and where its time goes."""

import numba
import pytest
import torch

from massprops.bench.ppo import bench_ppo
from massprops.bench.timing import QUICK


@pytest.mark.slow  # trains
def test_a_short_run_accounts_for_all_its_wall_time_and_restores_the_threads():
    saved = torch.get_num_threads(), numba.get_num_threads()
    result = bench_ppo(QUICK, "small_batch")
    assert (torch.get_num_threads(), numba.get_num_threads()) == saved
    assert result["train_config"] == "small_batch" and result["n_steps"] == QUICK.ppo_n_steps
    assert result["timesteps"] == QUICK.ppo_rollouts * result["n_envs"] * QUICK.ppo_n_steps
    assert result["batch_size"] <= QUICK.ppo_n_steps * result["n_envs"]
    assert result["steps_per_s"] == pytest.approx(result["timesteps"] / result["wall_s"])
    assert 0 < result["env_time_fraction"] < 1
    # The layers telescope: kernel, the Python around it, the adapter, PPO's update and the
    # rest of the rollout collection make up the whole run.
    shares = result["profile_share"]
    assert sum(shares.values()) == pytest.approx(1.0)
    assert all(share > 0 for key, share in shares.items() if not key.startswith("rollout"))
