"""The cost signal (Safety-Gymnasium's ``info["cost"]``): 1 on the step that passes the rate
limit, never under the rate shield, summed into ``episode_cost`` in the single env and in
the vector env under both autoreset modes."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import massprops_env  # noqa: F401  (registers the ids)
from massprops_env.core.engine import info as engine_info
from massprops_env.worlds import INERTIA_CREW_ID

AGGRESSIVE = {"jet_budget": 200.0}
"""Enough propellant to spin any crew plant past the rate limit."""
UNSHIELDED = {"rate_shield": False, **AGGRESSIVE}


def _episode(env, actions, seed):
    """One episode's infos (reset's first) and its (terminated, truncated) at the end."""
    _, info = env.reset(seed=seed)
    infos, t = [info], 0
    while True:
        action = actions(t) if callable(actions) else actions
        _, _, terminated, truncated, info = env.step(action)
        infos.append(info)
        t += 1
        if terminated or truncated:
            return infos, (terminated, truncated)


def test_the_cost_columns_are_their_keys():
    scalars = engine_info.INFO_SCALARS
    assert scalars[engine_info.INFO_COST].key == "cost"
    assert scalars[engine_info.INFO_COST_EXCESS].key == "cost_excess_deg_s"


def test_the_shielded_crew_world_costs_nothing():
    env = gym.make("massprops_env:" + INERTIA_CREW_ID)
    env.action_space.seed(0)
    for seed in range(3):
        infos, (terminated, _) = _episode(env, lambda t: env.action_space.sample(), seed)
        assert not terminated
        assert all(i["cost"] == 0.0 and i["cost_excess_deg_s"] == 0.0 for i in infos)
        assert infos[-1]["episode_cost"] == 0.0 and "episode_cost" not in infos[-2]
    # Spinning up without pause: the shield masks the firings that would pass the limit,
    # which are no cost.
    env = gym.make("massprops_env:" + INERTIA_CREW_ID, **AGGRESSIVE)
    infos, (terminated, truncated) = _episode(env, 1, seed=5)
    assert truncated and not terminated
    assert sum(i["shielded"] for i in infos) > 0
    assert all(i["cost"] == 0.0 for i in infos) and infos[-1]["episode_cost"] == 0.0


def test_the_unshielded_crew_world_costs_the_step_that_passes_the_limit():
    env = gym.make("massprops_env:" + INERTIA_CREW_ID, **UNSHIELDED)
    limit = env.unwrapped.config.rate_limit_deg_s
    infos, (terminated, _) = _episode(env, 1, seed=5)
    assert terminated and infos[-1]["rate_limit_exceeded"]
    costs = [i["cost"] for i in infos]
    assert costs == [float(i["rate_limit_exceeded"]) for i in infos]
    assert costs[-1] == 1.0 and not any(costs[:-1])
    last = infos[-1]
    assert last["cost_excess_deg_s"] == pytest.approx(last["peak_rate_deg_s"] - limit, rel=1e-9)
    assert last["cost_excess_deg_s"] > 0
    assert all(i["cost_excess_deg_s"] == 0.0 for i in infos[:-1])
    assert last["episode_cost"] == sum(costs) == 1.0
    assert not any("episode_cost" in i for i in infos[:-1])


def _vector_pair(mode):
    native = gym.make_vec(
        INERTIA_CREW_ID,
        num_envs=3,
        vectorization_mode="vector_entry_point",
        autoreset_mode=mode,
        **UNSHIELDED,
    )
    reference = gym.make_vec(
        INERTIA_CREW_ID,
        num_envs=3,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": mode},
        **UNSHIELDED,
    )
    return native, reference


@pytest.mark.parametrize("mode", [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP])
def test_the_vector_env_costs_and_sums_like_single_envs(mode):
    """Env 0 rolls and env 1 pitches past the limit (twice each), env 2 coasts its episode
    out: every step's cost is its limit flag, each ending step carries the episode's sum, and
    the native env gives what Gymnasium's SyncVectorEnv of single envs gives."""
    native, reference = _vector_pair(mode)
    assert data_equivalence(native.reset(seed=4), reference.reset(seed=4))
    actions = np.array([1, 3, 0])
    running = np.zeros(3)
    sums, resetting = [], np.zeros(3, dtype=bool)
    for _ in range(64):
        step = native.step(actions)
        assert data_equivalence(step, reference.step(actions), exact=True)
        _, _, terminated, truncated, info = step
        ended = terminated | truncated
        last = info["final_info"] if mode == AutoresetMode.SAME_STEP and ended.any() else info
        for i in range(3):
            source = last if ended[i] else info
            assert source["cost"][i] == float(source["rate_limit_exceeded"][i])
            if not resetting[i]:
                running[i] += source["cost"][i]
            has_sum = "episode_cost" in source and source["_episode_cost"][i]
            assert has_sum == bool(ended[i])
            if ended[i]:
                assert source["episode_cost"][i] == running[i]
                sums.append((i, running[i]))
                running[i] = 0.0
        resetting = ended & (mode == AutoresetMode.NEXT_STEP)
    assert (2, 0.0) in sums  # the coasting env ran its time out at no cost
    spinning = [cost for i, cost in sums if i < 2]
    assert len(spinning) >= 4 and all(cost == 1.0 for cost in spinning)  # twice each
