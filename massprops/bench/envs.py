"""Env and vector-env speed: the single env through ``gym.make``, the native vector env at
several sizes (and with its serial kernel forced, and with sleeping OpenMP workers), the memory
of a large vector env, and the compiled floor (`kernel.step_chunk` in a numba loop, one
thread, no Python per step).
"""

from __future__ import annotations

import gc
import json
import os
import subprocess
import sys
import time
from typing import Any

import gymnasium as gym
import numpy as np
from numba import njit

import massprops_env  # noqa: F401  (registers the ids)
from massprops.bench.timing import ENV_ID, MIB, QUICK, Sizes, best_rate, rss_bytes, timing
from massprops_env.config import EnvConfig
from massprops_env.core.engine import kernel
from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.kernel import new_step_work, restart_body, step_chunk
from massprops_env.core.engine.state import FLAG_RATE_LIMIT, FLAG_TIME_UP

VECTOR_SIZES = (1, 16, 256, 1024)
MEMORY_ENVS = 4096


@njit(cache=True)
def _floor_loop(rows, initial, groups):
    """Step body 0 of a B = 1 engine through ``rows.size`` intervals, one thread, no Python.

    ``groups`` are `EpisodeBatch.kernel_groups`; ``rows`` is the whole action sequence. At
    an episode's end the body restarts through the env's own `kernel.restart_body` (same
    plant and gyro noise every episode, first gyro sample ``initial``). Returns the number
    of episodes completed.
    """
    row = np.empty(1, dtype=np.int64)
    work = new_step_work(groups)
    out = groups.out
    completed = 0
    for i in range(rows.shape[0]):
        row[0] = rows[i]
        step_chunk(0, 1, row, groups, work)
        if out.flags[0, FLAG_RATE_LIMIT] or out.flags[0, FLAG_TIME_UP]:
            completed += 1
            restart_body(0, initial, groups, out.obs[0])
    return completed


def bench_single(sizes: Sizes, seed: int) -> dict[str, Any]:
    """Steps/s of ``gym.make(ENV_ID)`` under random actions, and a profile of one step."""
    env = gym.make(ENV_ID)
    env.reset(seed=seed)
    env.action_space.seed(seed)
    actions = [env.action_space.sample() for _ in range(sizes.single_steps)]  # not timed

    def run(actions=actions):
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        return len(actions), time.perf_counter() - start

    run(actions[:50])  # warm-up
    best, rates = best_rate(run, sizes.repeats)
    # Profile: the same loop with the layers timed separately.
    totals: dict[str, float] = {}
    safer, engine = env.unwrapped, env.unwrapped.engine
    with (
        timing(env, "step", totals, "step"),
        timing(env, "reset", totals, "reset"),
        timing(safer, "step", totals, "safer_step"),
        timing(engine, "step", totals, "engine_step"),
        timing(kernel, "step_serial", totals, "kernel"),
    ):
        n, loop = run(actions[: sizes.profile_single_steps])
    us = {k: 1e6 * v / n for k, v in totals.items()}
    layers = {
        "compiled kernel (step_serial -> step_chunk)": us["kernel"],
        "EpisodeBatch.step Python (action rows, info arrays, masks)": us["engine_step"]
        - us["kernel"],
        "SaferEnv.step Python (action check, info dict)": us["safer_step"] - us["engine_step"],
        "Gymnasium wrappers (TimeLimit, OrderEnforcing, PassiveEnvChecker)": us["step"]
        - us["safer_step"],
        "resets (amortized)": us["reset"],
        "benchmark loop": 1e6 * loop / n - us["step"] - us["reset"],
    }
    env.close()
    return {"steps_per_s": best, "repeats": rates, "profile_us_per_step": layers}


def _make_vector(n: int, **kwargs):
    # SAME_STEP: what training runs (stable-baselines3's convention)
    return gym.make_vec(
        ENV_ID,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        autoreset_mode="SameStep",
        **kwargs,
    )


def bench_vector(
    n: int,
    steps: int,
    sizes: Sizes,
    seed: int,
    profile: bool,
    *,
    parallel_min_batch: int | None = None,
    **kwargs,
) -> dict[str, Any]:
    """Env-steps/s of the native vector env with ``n`` envs (env ``kwargs`` over the
    defaults), and optionally a profile. ``parallel_min_batch``: the engine's
    (`EpisodeBatch.parallel_min_batch`; None: its default)."""
    venv = _make_vector(n, **kwargs)
    engine = venv.unwrapped.engine
    if parallel_min_batch is not None:
        engine.parallel_min_batch = parallel_min_batch
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, venv.single_action_space.n, size=(steps, n))  # not timed

    def run(actions=actions):
        start = time.perf_counter()
        for action in actions:
            venv.step(action)
        return actions.shape[0] * n, time.perf_counter() - start

    run(actions[:1])  # warm-up
    best, rates = best_rate(run, sizes.repeats)
    out: dict[str, Any] = {"env_steps_per_s": best, "repeats": rates}
    if profile:
        totals: dict[str, float] = {}
        with (
            timing(venv, "step", totals, "step"),
            timing(engine, "step", totals, "engine_step"),
            timing(engine, "reset", totals, "autoreset"),
            timing(kernel, "step_serial", totals, "kernel"),
            timing(kernel, "step_parallel", totals, "kernel"),
        ):
            work, _ = run(actions[: sizes.profile_vector_steps])
        us = {k: 1e6 * v / work for k, v in totals.items()}
        which = "parallel" if n >= engine.parallel_min_batch else "serial"
        out["profile_us_per_env_step"] = {
            f"compiled kernel ({which})": us["kernel"],
            "EpisodeBatch.step Python (info arrays, masks)": us["engine_step"] - us["kernel"],
            "autoresets (EpisodeBatch.reset: plant, noise draws)": us["autoreset"],
            "SaferVectorEnv.step Python (action check, final_obs/info)": us["step"]
            - us["engine_step"]
            - us["autoreset"],
        }
    venv.close()
    return out


INFORMATION_ENVS = 256


def bench_information_cost(sizes: Sizes, seed: int) -> dict[str, Any]:
    """The cost of tracking the information: env-steps/s of the `INFORMATION_ENVS`-env
    vector env without and with ``track_information`` (the sensitivities, the Fisher
    information and the bounds every step), measured alternately in the same run."""
    n, steps = INFORMATION_ENVS, sizes.vector_steps[INFORMATION_ENVS]
    without, with_information = [], []
    for _ in range(sizes.repeats):  # alternate, so that a disturbance hits both alike
        small = Sizes(**{**vars(sizes), "repeats": 1})
        without.append(bench_vector(n, steps, small, seed, False)["env_steps_per_s"])
        with_information.append(
            bench_vector(n, steps, small, seed, False, track_information=True)["env_steps_per_s"]
        )
    return {
        "ratio": max(without) / max(with_information),
        "without_env_steps_per_s": max(without),
        "with_env_steps_per_s": max(with_information),
        "repeats_without": without,
        "repeats_with": with_information,
    }


POSTERIOR_ENVS = 256
"""The posterior's cost is measured on this many envs (as the information's)."""


def bench_posterior_cost(sizes: Sizes, seed: int) -> dict[str, Any]:
    """The cost of following the posterior bounds: env-steps/s of the `POSTERIOR_ENVS`-env
    vector env in the flight world (``configs/env/flight.yaml``) with the information
    tracked, with the world's priors in play (the posterior terms: the calibration's
    response columns, their sums and the four bounds every step) and without them
    (``priors="paper"``: the Cramér–Rao bounds only), and the plain default env; measured
    alternately in the same run, random actions (so every command fires within the
    episode)."""
    from massprops_env.config import error_preset

    n, steps = POSTERIOR_ENVS, sizes.vector_steps[POSTERIOR_ENVS]
    flight = {**error_preset("flight"), "track_information": True}
    runs: dict[str, list[float]] = {"plain": [], "without": [], "with": []}
    kwargs = {"plain": {}, "without": {**flight, "priors": "paper"}, "with": flight}
    for _ in range(sizes.repeats):  # alternate, so that a disturbance hits all alike
        small = Sizes(**{**vars(sizes), "repeats": 1})
        for key, extra in kwargs.items():
            runs[key].append(bench_vector(n, steps, small, seed, False, **extra)["env_steps_per_s"])
    best = {key: max(rates) for key, rates in runs.items()}
    return {
        "ratio": best["without"] / best["with"],
        "ratio_to_plain": best["plain"] / best["with"],
        "with_env_steps_per_s": best["with"],
        "without_env_steps_per_s": best["without"],
        "plain_env_steps_per_s": best["plain"],
        "repeats_with": runs["with"],
        "repeats_without": runs["without"],
        "repeats_plain": runs["plain"],
    }


def bench_vector_serial(n: int, steps: int, sizes: Sizes, seed: int) -> float:
    """Env-steps/s at ``n`` envs with the engine forced onto its serial (one-thread) kernel."""
    serial = bench_vector(n, steps, sizes, seed, profile=False, parallel_min_batch=n + 1)
    return serial["env_steps_per_s"]


def bench_vector_passive_wait(sizes: Sizes, seed: int) -> dict[str, float] | None:
    """Env-steps/s at N = 16 and 256 in a fresh process with ``OMP_WAIT_POLICY=PASSIVE``
    (OpenMP's idle threads sleep instead of spinning): what a busy machine gains from it.

    None if the subprocess fails or does not run numba's OpenMP layer.
    """
    code = (
        "import json, sys, numba; from massprops.bench import envs, timing; "
        "sizes = timing.QUICK if sys.argv[1] == 'quick' else timing.FULL; "
        "rates = {n: envs.bench_vector(n, sizes.vector_steps[n], sizes, int(sys.argv[2]), "
        "False)['env_steps_per_s'] for n in (16, 256)}; "
        "print(json.dumps({'layer': numba.threading_layer(), 'rates': rates}))"
    )
    mode = "quick" if sizes is QUICK else "full"
    env = {**os.environ, "OMP_WAIT_POLICY": "PASSIVE"}
    try:
        done = subprocess.run(
            [sys.executable, "-c", code, mode, str(seed)],
            env=env,
            capture_output=True,
            text=True,
            timeout=300,
        )
        out = json.loads(done.stdout.strip().splitlines()[-1])
    except (OSError, subprocess.SubprocessError, ValueError, IndexError):
        return None
    return out["rates"] if out["layer"] == "omp" else None


def bench_memory(sizes: Sizes, seed: int) -> dict[str, float]:
    """RSS increase (MiB) from making, resetting and stepping a `MEMORY_ENVS`-env vector env."""
    actions = np.random.default_rng(seed).integers(0, 13, size=(sizes.memory_steps, MEMORY_ENVS))
    gc.collect()
    base = peak = rss_bytes()
    venv = _make_vector(MEMORY_ENVS)
    venv.reset(seed=seed)
    after_reset = rss_bytes()
    peak = max(peak, after_reset)
    for action in actions:
        venv.step(action)
        peak = max(peak, rss_bytes())
    venv.close()
    del venv
    gc.collect()
    return {"increase_mib": (peak - base) / MIB, "after_reset_mib": (after_reset - base) / MIB}


def bench_floor(sizes: Sizes, seed: int) -> dict[str, Any]:
    """Steps/s of `_floor_loop`: the compiled step of one body, one thread, no Python."""
    engine = EpisodeBatch(EnvConfig().episode_params(), 1)
    rng = np.random.default_rng(seed)
    engine.reset([0], [rng])
    rows = rng.integers(0, engine.table.n_actions, size=sizes.floor_steps)
    groups = engine.kernel_groups()
    initial = engine.initial_sample[0].copy()
    _floor_loop(rows[:5], initial, groups)  # compile / load the cache

    def run():
        start = time.perf_counter()
        completed = _floor_loop(rows, initial, groups)
        assert completed > 0  # the resets were exercised
        return rows.size, time.perf_counter() - start

    best, rates = best_rate(run, sizes.micro_repeats)
    return {"steps_per_s": best, "repeats": rates}
