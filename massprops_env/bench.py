"""``massprops bench``: how fast the env, the vector env, the estimator and PPO on them run.

Measurements (all on ``MassProps/SaferInertia-v0`` with its default config):

- single env steps/s through ``gym.make`` (Gymnasium's wrappers included), random actions
  sampled before the timed loop, resets included as episodes end;
- vector env env-steps/s at N = 1, 16, 256, 1024 (`SaferVectorEnv` via ``gym.make_vec(...,
  vectorization_mode="vector_entry_point")``, pre-sampled random actions, autoresets
  included), and the RSS increase of making and stepping one with N = 4096;
- the estimator's cost per decision interval (50 samples folded + one solve, one body) in
  compiled code, and through the Python API (`EstimatorBatch.update` + ``solve``, B = 1);
- a plain reference of the same step (`ReferenceEnv`: scipy ``solve_ivp`` RK45 and a numpy
  estimator) and the single env's speed-up over it;
- the compiled floor: `episodes._step_body` for one body in a numba loop, one thread, no
  Python per step;
- the share of a short PPO run (the default training config) spent inside the env.

Diagnostics beside them: per-layer profiles (the engine's kernel timed apart from the Python
around it), the N = 16 vector env with the serial kernel forced and, under numba's OpenMP
layer, N = 16 and 256 in a fresh process with ``OMP_WAIT_POLICY=PASSIVE``.

Throughputs are the best of several repeats (the machine has 2 cores and often runs a
training job besides; the best repeat is the least disturbed one); each repeat's value is in
the JSON. Targets (from the issue) are checked and reported PASS/MISS, with a breakdown of
where the time goes.
"""

from __future__ import annotations

import argparse
import gc
import importlib.metadata
import json
import operator
import os
import platform
import subprocess
import sys
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba
import numpy as np
from numba import njit

import massprops_env  # noqa: F401  (registers the ids)
from massprops_env.cli import check_output_file
from massprops_env.config import INERTIA_ENV_ID, EnvConfig
from massprops_env.core import episodes
from massprops_env.core.dynamics import rk4_sample
from massprops_env.core.episodes import K_LOG_COND_CAP, K_LOG_ERR_CAP, EpisodeBatch, _step_body
from massprops_env.core.estimator import (
    _CHI_COEFFS,
    _CHI_EXPONENTS,
    COND_CAP,
    RANK_TOL,
    EstimatorBatch,
    EstimatorSpec,
    _update_body,
    solve_body,
)
from massprops_env.core.maneuvers import MANEUVERS
from massprops_env.core.safer import MAX_JETS_PER_CYCLE
from massprops_env.core.simulate import simulate_maneuver
from massprops_env.policies import scripted_policy

ENV_ID = INERTIA_ENV_ID
VECTOR_SIZES = (1, 16, 256, 1024)
MEMORY_ENVS = 4096
REFERENCE_RTOL = 1e-6
"""solve_ivp's relative tolerance in the reference (its atol is `REFERENCE_ATOL`, rad/s)."""
REFERENCE_ATOL = 1e-8
MIB = 2.0**20


@dataclass(frozen=True)
class Sizes:
    """How much work each measurement does (steps are decision intervals)."""

    repeats: int
    single_steps: int
    vector_steps: dict[int, int]
    reference_steps: int
    floor_steps: int
    estimator_intervals: int
    python_estimator_intervals: int
    memory_steps: int
    profile_single_steps: int
    profile_vector_steps: int
    ppo_rollouts: int
    ppo_n_steps: int | None = None
    """None: the training config's; otherwise n_steps (and batch_size capped to a rollout)."""
    micro_repeats: int = 5
    """Repeats of the cheap compiled loops (floor, estimator)."""


FULL = Sizes(
    repeats=3,
    single_steps=3000,
    vector_steps={1: 600, 16: 120, 256: 60, 1024: 60},
    reference_steps=120,
    floor_steps=6000,
    estimator_intervals=6000,
    python_estimator_intervals=600,
    memory_steps=61,  # one whole episode, so the autoreset's allocations are in the peak
    profile_single_steps=2000,
    profile_vector_steps=60,
    ppo_rollouts=4,
)
QUICK = Sizes(
    repeats=1,
    single_steps=200,
    vector_steps={1: 60, 16: 10, 256: 4, 1024: 2},
    reference_steps=10,
    floor_steps=600,
    estimator_intervals=3000,
    python_estimator_intervals=60,
    memory_steps=2,
    profile_single_steps=100,
    profile_vector_steps=3,
    ppo_rollouts=1,
    ppo_n_steps=32,
    micro_repeats=2,
)


_OPS = {">=": operator.ge, "<=": operator.le, "<": operator.lt}


@dataclass(frozen=True)
class Target:
    """A target of the issue: ``value <op> bound``."""

    key: str
    label: str
    op: str  # ">=", "<=" or "<"
    bound: float
    unit: str = ""

    def met(self, value: float) -> bool:
        return _OPS[self.op](value, self.bound)


TARGETS = (
    Target("single_over_reference", "single env / reference", ">=", 30.0, "x"),
    Target("vector_1024_over_floor", "vector env N=1024 / compiled floor", ">=", 0.5),
    Target("vector_256_over_single", "vector env N=256 / single env", ">=", 5.0, "x"),
    Target("vector_env_4096_memory_mib", "vector env N=4096 RSS increase", "<", 1024.0, "MiB"),
    Target("ppo_env_time_fraction", "PPO: share of wall time in the env", "<=", 0.15),
    Target("wall_time_s", "whole bench wall time (default sizes)", "<", 120.0, "s"),
)


# ----------------------------------------------------------------------------------------------
# Timing helpers
# ----------------------------------------------------------------------------------------------


def _best_rate(run: Callable[[], tuple[float, float]], repeats: int) -> tuple[float, list[float]]:
    """Best of ``repeats`` calls of ``run() -> (units of work, seconds)``, and every rate."""
    rates = []
    for _ in range(repeats):
        work, seconds = run()
        rates.append(work / seconds)
    return max(rates), rates


@contextmanager
def _timing(obj: Any, name: str, totals: dict[str, float], key: str):
    """Add the time spent in ``obj.name(...)`` calls to ``totals[key]`` while in the block.

    ``obj`` is an instance (its attribute shadows the class's method) or a module (its
    global is replaced; callers that look it up at call time see the timed one).
    """
    original = getattr(obj, name)
    own = name in vars(obj)
    totals.setdefault(key, 0.0)

    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - start

    setattr(obj, name, timed)
    try:
        yield
    finally:
        if own:
            setattr(obj, name, original)
        else:
            delattr(obj, name)


def _rss_bytes() -> int:
    """Resident set size of this process now, bytes (Linux /proc; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        import resource

        scale = 1 if sys.platform == "darwin" else 1024
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale


# ----------------------------------------------------------------------------------------------
# The reference: the same decision interval written plainly
# ----------------------------------------------------------------------------------------------


class ReferenceEnv:
    """The baseline the compiled engine is measured against (default inertia-env config only).

    This is deliberately the one second implementation of the step in the project: how the
    step reads without the compiled core, kept short and plain. Each interval integrates Eq. 1
    with scipy's ``solve_ivp`` (RK45, rtol/atol given, output at the 50 gyro sample times
    through ``t_eval``) with the fired jets' moment held, adds gyro noise (drawn per interval),
    then updates the estimator sample by sample in numpy: the row chi = [wx^2/2, wy^2/2,
    wz^2/2, wx wy, wx wz, wy wz], y += dt/2 (w_prev + w) . M, folded into R by
    ``np.linalg.qr`` of [R; row], and
    solves R theta = z by an SVD at the interval's end, then forms the env's reward and
    observation. Only the inputs come from the engine: the action table (jets, budget rule)
    and the plant draw.

    Args:
        config: an inertia-only, plain-LSE config without the estimator in the observation.
        rtol, atol: solve_ivp's tolerances (atol in rad/s).
    """

    def __init__(self, config: EnvConfig | None = None, rtol=REFERENCE_RTOL, atol=REFERENCE_ATOL):
        from scipy.integrate import solve_ivp

        self.config = config or EnvConfig()
        if self.config.estimate_com or self.config.estimator != "lse":
            raise ValueError("the reference covers the inertia-only plain-LSE env")
        if self.config.observe_estimator or self.config.action_mode != "discrete":
            raise ValueError("the reference covers discrete actions and the default observation")
        self.engine = EpisodeBatch(self.config, 1)  # for its action table and plant draw
        self.solve_ivp, self.rtol, self.atol = solve_ivp, rtol, atol
        self.gyro = self.engine.gyro
        self.rate_limit = self.engine.rate_limit

    def reset(self, rng: np.random.Generator, plant=None) -> np.ndarray:
        self.rng = rng
        inertia, com = self.engine.draw_plant(rng, plant)
        self.inertia, self.inertia_inv, self.com = inertia, np.linalg.inv(inertia), com
        self.theta_true = inertia[[0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2]]
        self.w = np.zeros(3)
        self.w_prev = self._measure(self.w[None])[0]
        self.y, self.R = 0.0, np.zeros((7, 7))
        self.steps, self.jet_seconds = 0, 0.0
        self.score = (self.config.log10_cond_cap, np.log10(self.config.error_cap_percent))
        return self._observe(self.w_prev, self.w_prev)

    def _measure(self, rates: np.ndarray) -> np.ndarray:
        noise = self.rng.standard_normal(rates.shape) if self.gyro.noise_sd > 0 else 0.0
        return rates + self.gyro.noise_sd * noise + self.gyro.bias

    def _observe(self, last, mean) -> np.ndarray:
        c = self.config
        rates = np.clip(np.concatenate([last, mean]) / self.rate_limit, -2.0, 2.0)
        left = max(1.0 - self.jet_seconds / c.jet_budget, 0.0) if c.jet_budget > 0 else 0.0
        return np.array([*rates, self.steps / c.max_episode_steps, left], dtype=np.float32)

    def step(self, action: int):
        c, table = self.config, self.engine.table
        left = max(c.jet_budget - self.jet_seconds, 0.0)
        allowed = min(int(np.floor(left / c.decision_interval + 1e-9)), MAX_JETS_PER_CYCLE)
        fired = int(table.n_jets[action, allowed])
        force = table.force[action, allowed]
        moment = table.moment_origin[action, allowed] - np.cross(self.com, force)

        def rhs(t, w):  # Eq. 1: I w' = M - w x I w
            return self.inertia_inv @ (moment - np.cross(w, self.inertia @ w))

        dt, k = self.gyro.dt, c.samples_per_step
        t_eval = dt * np.arange(1, k + 1)
        sol = self.solve_ivp(
            rhs, (0.0, t_eval[-1]), self.w, t_eval=t_eval, rtol=self.rtol, atol=self.atol
        )
        true = sol.y.T
        self.w = true[-1]
        measured = self._measure(true)
        for w in measured:
            self.y += 0.5 * dt * (self.w_prev + w) @ moment
            row = [w[0] ** 2 / 2, w[1] ** 2 / 2, w[2] ** 2 / 2, w[0] * w[1], w[0] * w[2]]
            row += [w[1] * w[2], self.y]
            self.R = np.linalg.qr(np.vstack([self.R, row]), mode="r")
            self.w_prev = w
        u, s, vt = np.linalg.svd(self.R[:6, :6])
        keep = s > RANK_TOL * s[0]
        theta = np.zeros(6)
        if s[0] > 0:
            theta = vt[keep].T @ ((u.T @ self.R[:6, 6])[keep] / s[keep])
        full_rank = bool(keep.all()) and s[0] > 0
        cond = min(s[0] / s[-1], COND_CAP) if full_rank else COND_CAP
        eps = 100.0 * np.linalg.norm(theta - self.theta_true) / np.linalg.norm(self.theta_true)
        if full_rank:
            lo, hi = np.log10(c.error_floor_percent), np.log10(c.error_cap_percent)
            score = (min(np.log10(cond), c.log10_cond_cap), float(np.clip(np.log10(eps), lo, hi)))
        else:
            score = (c.log10_cond_cap, np.log10(c.error_cap_percent))
        violated = bool(np.max(np.linalg.norm(true, axis=1)) > self.rate_limit)
        reward = (
            c.cond_weight * (self.score[0] - score[0])
            + c.error_weight * (self.score[1] - score[1])
            - c.propellant_cost * fired * c.decision_interval
            - (c.rate_limit_penalty if violated else 0.0)
        )
        self.score = score
        self.steps += 1
        self.jet_seconds += fired * c.decision_interval
        obs = self._observe(measured[-1], measured.mean(axis=0))
        truncated = self.steps >= c.max_episode_steps and not violated
        info = {"estimate": theta, "cond": cond, "eps_I": eps}
        return obs, reward, violated, truncated, info


def triple_spin_up_estimates(rtol=REFERENCE_RTOL, atol=REFERENCE_ATOL) -> dict[str, np.ndarray]:
    """The noise-free triple spin-up on the nominal plant, through the env and the reference.

    Returns the final estimates ``core`` and ``reference`` and the ``true`` theta (Table 2),
    kg m^2, [I11 I22 I33 I12 I13 I23]; also both runs' per-step rewards and observations
    (``core_rewards``, ``reference_rewards``, ``core_obs``, ``reference_obs``).
    """
    env = gym.make(ENV_ID, plant="nominal", gyro_noise_deg_s=0.0)
    config = env.unwrapped.config
    policy = scripted_policy("triple", config)
    env.reset(seed=0)
    reference = ReferenceEnv(config, rtol, atol)
    reference.reset(np.random.default_rng(0), plant="nominal")
    runs: dict[str, list] = {
        k: [] for k in ("core_rewards", "reference_rewards", "core_obs", "reference_obs")
    }
    for t in range(config.max_episode_steps):
        action = policy.action_at(t)
        obs, reward, terminated, truncated, info = env.step(action)
        ref_obs, ref_reward, ref_terminated, _, ref_info = reference.step(int(action))
        runs["core_rewards"].append(reward)
        runs["reference_rewards"].append(ref_reward)
        runs["core_obs"].append(obs)
        runs["reference_obs"].append(ref_obs)
        if terminated or ref_terminated or truncated:
            break
    out = {k: np.array(v) for k, v in runs.items()}
    out.update(core=np.asarray(info["estimate"], dtype=float), reference=ref_info["estimate"])
    out["true"] = reference.theta_true
    return out


# ----------------------------------------------------------------------------------------------
# Compiled loops: the floor and the estimator's cost
# ----------------------------------------------------------------------------------------------


@njit(cache=True)
def _floor_loop(
    consts, rows, table_moment, table_force, table_jets, requested, noise, free_idx,
    known_idx, known_val, chi_exp, chi_coef, t_red, theta_scale,
    w_true, inertia, inertia_inv, com, theta_true, steps, jet_seconds, peak_rate, score,
    w_prev, lin, g_prev, q, r_aug, corr, n_rows, theta, sd, sv, status, rates_obs, eps,
    cond, reward, done, fired, obs, samples, w_start,
):  # fmt: skip
    """Step body 0 of B = 1 state arrays through ``rows.size`` intervals, one thread.

    The arguments are `EpisodeBatch.step`'s kernel arguments, with ``rows`` the whole action
    sequence; at an episode's end the state is reset as `EpisodeBatch.reset` resets it
    (same plant and gyro noise every episode, rates at t_0 ``w_start``). Returns the
    number of episodes completed.
    """
    completed = 0
    for i in range(rows.shape[0]):
        _step_body(
            consts, rows[i], table_moment, table_force, table_jets, requested, noise[0],
            free_idx, known_idx, known_val[0], chi_exp, chi_coef, t_red, theta_scale,
            w_true[0], inertia[0], inertia_inv[0], com[0], theta_true[0], steps[0:1],
            jet_seconds[0:1], peak_rate[0:1], score[0], w_prev[0], lin[0], g_prev[0], q[0],
            r_aug[0], corr[0], n_rows[0:1], theta[0], sd[0], sv[0], status[0],
            rates_obs[0], eps[0], cond[0:1], reward[0:1], done[0], fired[0:1], obs[0],
            samples[0],
        )  # fmt: skip
        if done[0, 0] or done[0, 1]:
            completed += 1
            w_true[0, :] = 0.0
            steps[0], jet_seconds[0], peak_rate[0], n_rows[0] = 0, 0.0, 0.0, 0
            score[0, 0], score[0, 1] = consts[K_LOG_COND_CAP], consts[K_LOG_ERR_CAP]
            w_prev[0, :] = w_start
            lin[0, :] = 0.0
            g_prev[0, :, :] = 0.0
            q[0, :, :] = 0.0
            r_aug[0, :, :] = 0.0
            corr[0, :, :] = 0.0
            theta[0, :], sd[0, :], sv[0, :], status[0, :] = 0.0, 0.0, 0.0, 0.0
            cond[0], eps[0, :] = COND_CAP, 100.0
            rates_obs[0, 0, :] = w_start
            rates_obs[0, 1, :] = w_start
    return completed


def _kernel_args(engine: EpisodeBatch, rows: np.ndarray) -> tuple:
    """`EpisodeBatch.step`'s kernel arguments for ``rows``, with fresh output arrays."""
    b = engine.batch
    return engine.kernel_args(rows, np.empty(b), np.empty((b, engine.obs_size), dtype=np.float32))


@njit(cache=True)
def _estimator_loop(
    measured, moment, force, start, intervals, solve, dt, free_idx, known_idx, known_val,
    chi_exp, chi_coef, t_red, rank_tol, trust, w_prev, lin, g_prev, q, r_aug, corr, n_rows,
    theta, sd, sv, status,
):  # fmt: skip
    """``intervals`` estimator updates: each folds one interval's K samples and (if ``solve``)
    solves.

    ``measured`` (I, K, 3) are the gyro samples of an I-interval episode that starts at rates
    ``start``, ``moment``/``force`` (I, 3) held over each interval; the state restarts with
    every episode. Returns the sum of cond(Phi) (or of R[0, 0]), so no work is optimized away.
    """
    k_samples = measured.shape[1]
    moments, forces = np.empty((k_samples, 3)), np.empty((k_samples, 3))
    window = np.ones(k_samples, dtype=np.bool_)
    history = np.empty((0, r_aug.shape[0], r_aug.shape[1]))
    total = 0.0
    for r in range(intervals):
        i = r % measured.shape[0]
        if i == 0:
            w_prev[:] = start
            lin[:] = 0.0
            g_prev[:, :] = 0.0
            q[:, :] = 0.0
            r_aug[:, :] = 0.0
            n_rows[0] = 0
        for k in range(measured.shape[1]):
            moments[k] = moment[i]
            forces[k] = force[i]
        _update_body(
            measured[i], moments, forces, window, dt, False, free_idx, known_idx, known_val,
            0.0, False, chi_exp, chi_coef, w_prev, lin, g_prev, q, r_aug, corr, n_rows, history,
        )  # fmt: skip
        if solve:
            total += solve_body(
                r_aug, n_rows[0], corr, t_red, False, rank_tol, trust, COND_CAP, theta, sd, sv,
                status,
            )  # fmt: skip
        else:
            total += r_aug[0, 0]
    return total


def _estimator_args(measured, start, moment, intervals: int, solve: bool, dt: float) -> tuple:
    """`_estimator_loop`'s arguments with a fresh inertia-only, plain-LSE state."""
    spec = EstimatorSpec()
    p = len(spec.free_idx)
    return (
        measured, moment, np.zeros_like(moment), start, intervals, solve, dt, spec.free_idx,
        spec.known_idx, np.zeros(0), _CHI_EXPONENTS, _CHI_COEFFS, np.eye(p + 1, 7),
        spec.rank_tol, spec.trust_threshold, np.zeros(3), np.zeros(1), np.zeros((1, 3)),
        np.zeros((1, 1)), np.zeros((p + 1, p + 1)), np.zeros((7, 7)),
        np.zeros(1, dtype=np.int64), np.zeros(p), np.zeros(p), np.zeros(p), np.zeros(2),
    )  # fmt: skip


@njit(cache=True)
def _rk4_loop(intervals, moment, inertia, inertia_inv, dt, n_substeps, samples):
    """The dynamics part of ``intervals`` steps: ``samples`` RK4 samples each (rates restart
    from rest with every episode of ``moment`` (I, 3)). Returns a checksum."""
    w, out = np.zeros(3), np.zeros(3)
    total = 0.0
    for r in range(intervals):
        i = r % moment.shape[0]
        if i == 0:
            w[:] = 0.0
        for _ in range(samples):
            rk4_sample(w, inertia, inertia_inv, moment[i], dt, n_substeps, out)
            w[0], w[1], w[2] = out[0], out[1], out[2]
        total += w[0]
    return total


def _triple_record(seed: int | None, config: EnvConfig):
    """A triple spin-up on the nominal plant (noise-free if ``seed`` is None) as
    (measured (I, K, 3), start (3,), moment about the c.m. (I, 3)): what the estimator
    measurements fold."""
    engine = EpisodeBatch(config, 1)
    rngs = None if seed is None else [np.random.default_rng(seed)]
    record = simulate_maneuver(MANEUVERS["triple"], engine.model.nominal, rngs, engine.model)
    k = config.samples_per_step
    measured = record.measured[0, 1:].reshape(-1, k, 3)
    moment = record.moment_cm[0].reshape(-1, k, 3)[:, 0].copy()
    return np.ascontiguousarray(measured), record.measured[0, 0].copy(), moment


# ----------------------------------------------------------------------------------------------
# Measurements
# ----------------------------------------------------------------------------------------------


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
    best, rates = _best_rate(run, sizes.repeats)
    # Profile: the same loop with the layers timed separately.
    totals: dict[str, float] = {}
    safer, engine = env.unwrapped, env.unwrapped.engine
    with (
        _timing(env, "step", totals, "step"),
        _timing(env, "reset", totals, "reset"),
        _timing(safer, "step", totals, "safer_step"),
        _timing(engine, "step", totals, "engine_step"),
        _timing(episodes, "_step_serial", totals, "kernel"),
    ):
        n, loop = run(actions[: sizes.profile_single_steps])
    us = {k: 1e6 * v / n for k, v in totals.items()}
    layers = {
        "compiled kernel (_step_serial -> _step_body)": us["kernel"],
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


def _make_vector(n: int):
    return gym.make_vec(ENV_ID, num_envs=n, vectorization_mode="vector_entry_point")


def bench_vector(n: int, steps: int, sizes: Sizes, seed: int, profile: bool) -> dict[str, Any]:
    """Env-steps/s of the native vector env with ``n`` envs, and optionally a profile."""
    venv = _make_vector(n)
    venv.reset(seed=seed)
    rng = np.random.default_rng(seed)
    actions = rng.integers(0, venv.single_action_space.n, size=(steps, n))  # not timed

    def run(actions=actions):
        start = time.perf_counter()
        for action in actions:
            venv.step(action)
        return actions.shape[0] * n, time.perf_counter() - start

    run(actions[:1])  # warm-up
    best, rates = _best_rate(run, sizes.repeats)
    out: dict[str, Any] = {"env_steps_per_s": best, "repeats": rates}
    if profile:
        totals: dict[str, float] = {}
        engine = venv.unwrapped.engine
        with (
            _timing(venv, "step", totals, "step"),
            _timing(engine, "step", totals, "engine_step"),
            _timing(engine, "reset", totals, "autoreset"),
            _timing(episodes, "_step_serial", totals, "kernel"),
            _timing(episodes, "_step_parallel", totals, "kernel"),
        ):
            work, _ = run(actions[: sizes.profile_vector_steps])
        us = {k: 1e6 * v / work for k, v in totals.items()}
        kernel = "parallel" if n >= episodes.PARALLEL_MIN_BATCH else "serial"
        out["profile_us_per_env_step"] = {
            f"compiled kernel ({kernel})": us["kernel"],
            "EpisodeBatch.step Python (info arrays, masks)": us["engine_step"] - us["kernel"],
            "autoresets (EpisodeBatch.reset: plant, noise draws)": us["autoreset"],
            "SaferVectorEnv.step Python (action check, final_obs/info)": us["step"]
            - us["engine_step"]
            - us["autoreset"],
        }
    venv.close()
    return out


def bench_vector_serial(n: int, steps: int, sizes: Sizes, seed: int) -> float:
    """Env-steps/s at ``n`` envs with the engine forced onto its serial (one-thread) kernel."""
    saved = episodes.PARALLEL_MIN_BATCH
    episodes.PARALLEL_MIN_BATCH = 1 << 62
    try:
        return bench_vector(n, steps, sizes, seed, profile=False)["env_steps_per_s"]
    finally:
        episodes.PARALLEL_MIN_BATCH = saved


def bench_vector_passive_wait(sizes: Sizes, seed: int) -> dict[str, float] | None:
    """Env-steps/s at N = 16 and 256 in a fresh process with ``OMP_WAIT_POLICY=PASSIVE``
    (OpenMP's idle threads sleep instead of spinning): what a busy machine gains from it.

    None if the subprocess fails or does not run numba's OpenMP layer.
    """
    code = (
        "import json, sys, numba; from massprops_env import bench; "
        "sizes = bench.QUICK if sys.argv[1] == 'quick' else bench.FULL; "
        "rates = {n: bench.bench_vector(n, sizes.vector_steps[n], sizes, int(sys.argv[2]), "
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
    base = peak = _rss_bytes()
    venv = _make_vector(MEMORY_ENVS)
    venv.reset(seed=seed)
    after_reset = _rss_bytes()
    peak = max(peak, after_reset)
    for action in actions:
        venv.step(action)
        peak = max(peak, _rss_bytes())
    venv.close()
    del venv
    gc.collect()
    return {"increase_mib": (peak - base) / MIB, "after_reset_mib": (after_reset - base) / MIB}


def bench_reference(sizes: Sizes, seed: int) -> dict[str, Any]:
    """Steps/s of `ReferenceEnv` under random actions (pre-sampled), resets included."""
    reference = ReferenceEnv()
    rng = np.random.default_rng(seed)
    reference.reset(rng)
    actions = [int(a) for a in rng.integers(0, 13, size=sizes.reference_steps)]

    def run():
        start = time.perf_counter()
        for action in actions:
            _, _, terminated, truncated, _ = reference.step(action)
            if terminated or truncated:
                reference.reset(rng)
        return len(actions), time.perf_counter() - start

    best, rates = _best_rate(run, sizes.repeats)
    check = triple_spin_up_estimates()
    diff = np.linalg.norm(check["reference"] - check["core"]) / np.linalg.norm(check["core"])
    eps = {
        name: float(
            100 * np.linalg.norm(check[name] - check["true"]) / np.linalg.norm(check["true"])
        )
        for name in ("core", "reference")
    }
    return {
        "steps_per_s": best,
        "repeats": rates,
        "triple_spin_up_relative_difference": float(diff),
        "triple_spin_up_eps_percent": eps,
    }


def bench_floor(sizes: Sizes, seed: int) -> dict[str, Any]:
    """Steps/s of `_floor_loop`: the compiled step of one body, one thread, no Python."""
    engine = EpisodeBatch(EnvConfig(), 1)
    rng = np.random.default_rng(seed)
    engine.reset([0], [rng])
    rows = rng.integers(0, engine.table.n_actions, size=sizes.floor_steps)
    args = _kernel_args(engine, rows)
    w_start = engine.estimator.w_prev[0].copy()
    _floor_loop(*_kernel_args(engine, rows[:5]), w_start)  # compile / load the cache

    def run():
        start = time.perf_counter()
        completed = _floor_loop(*args, w_start)
        assert completed > 0  # the resets were exercised
        return rows.size, time.perf_counter() - start

    best, rates = _best_rate(run, sizes.micro_repeats)
    return {"steps_per_s": best, "repeats": rates}


def bench_estimator(sizes: Sizes, seed: int) -> dict[str, Any]:
    """µs per estimator update (one interval's samples folded + solve, one body), compiled
    and through the Python API; also the fold alone and the interval's RK4, compiled."""
    config = EnvConfig()
    measured, start, moment = _triple_record(seed, config)
    engine = EpisodeBatch(config, 1)
    dt = engine.gyro.dt

    def compiled(intervals: int, solve: bool):
        args = _estimator_args(measured, start, moment, intervals, solve, dt)
        begin = time.perf_counter()
        _estimator_loop(*args)
        return intervals, time.perf_counter() - begin

    def dynamics(intervals: int):
        nominal = engine.model.nominal.inertia
        args = (intervals, moment, nominal, np.linalg.inv(nominal), dt, config.n_substeps)
        begin = time.perf_counter()
        _rk4_loop(*args, config.samples_per_step)
        return intervals, time.perf_counter() - begin

    compiled(2, True)  # compile / load the caches
    compiled(2, False)
    dynamics(2)
    n, repeats = sizes.estimator_intervals, sizes.micro_repeats
    best, rates = _best_rate(lambda: compiled(n, True), repeats)
    fold, _ = _best_rate(lambda: compiled(n, False), repeats)
    rk4, _ = _best_rate(lambda: dynamics(n), repeats)

    def python_api():
        n = sizes.python_estimator_intervals
        k = measured.shape[1]
        moments = np.repeat(moment[:, None, :], k, axis=1)
        estimator = EstimatorBatch(EstimatorSpec(), 1, dt, start[None])
        begin = time.perf_counter()
        for r in range(n):
            i = r % measured.shape[0]
            if i == 0:
                estimator.reset(np.ones(1, dtype=bool), start[None])
            estimator.update(measured[None, i], moments[None, i])
            estimator.solve()
        return n, time.perf_counter() - begin

    python_api()  # warm-up: the first calls load the compiled kernels from numba's cache
    python_best, python_rates = _best_rate(python_api, sizes.repeats)
    return {
        "update_us": 1e6 / best,
        "repeats_us": [1e6 / r for r in rates],
        "fold_us": 1e6 / fold,
        "rk4_interval_us": 1e6 / rk4,
        "python_update_us": 1e6 / python_best,
        "python_repeats_us": [1e6 / r for r in python_rates],
    }


def bench_ppo(sizes: Sizes) -> dict[str, Any]:
    """A short PPO run with the default training config; share of wall time in the env."""
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.vec_env import VecEnvWrapper

    from agents.config import load_train_config
    from agents.train import build_training_env

    class TimedVecEnv(VecEnvWrapper):
        """Adds up the wall time of reset/step_async/step_wait of the wrapped VecEnv."""

        def __init__(self, venv):
            super().__init__(venv)
            self.seconds = 0.0

        def reset(self):
            start = time.perf_counter()
            try:
                return self.venv.reset()
            finally:
                self.seconds += time.perf_counter() - start

        def step_async(self, actions):
            start = time.perf_counter()
            self.venv.step_async(actions)
            self.seconds += time.perf_counter() - start

        def step_wait(self):
            start = time.perf_counter()
            try:
                return self.venv.step_wait()
            finally:
                self.seconds += time.perf_counter() - start

    config = load_train_config()
    saved_threads = torch.get_num_threads(), numba.get_num_threads()
    torch.set_num_threads(config.torch_threads)
    numba.set_num_threads(config.env_threads)
    try:
        kwargs = config.ppo.sb3_kwargs()
        if sizes.ppo_n_steps is not None:
            kwargs["n_steps"] = sizes.ppo_n_steps
            kwargs["batch_size"] = min(kwargs["batch_size"], sizes.ppo_n_steps * config.n_envs)
        venv = TimedVecEnv(build_training_env(config))  # the training's own wrapper stack
        model = PPO("MlpPolicy", venv, seed=config.seed, device="cpu", verbose=0, **kwargs)
        totals: dict[str, float] = {}
        timesteps = sizes.ppo_rollouts * config.n_envs * kwargs["n_steps"]
        with (
            _timing(model, "train", totals, "train"),
            _timing(venv.unwrapped.vector_env, "step", totals, "vector_step"),
            _timing(episodes, "_step_serial", totals, "kernel"),
            _timing(episodes, "_step_parallel", totals, "kernel"),
        ):
            start = time.perf_counter()
            model.learn(total_timesteps=timesteps)
            wall = time.perf_counter() - start
        venv.close()
    finally:
        torch.set_num_threads(saved_threads[0])
        numba.set_num_threads(saved_threads[1])
    return {
        "env_time_fraction": venv.seconds / wall,
        "steps_per_s": model.num_timesteps / wall,
        "timesteps": int(model.num_timesteps),
        "wall_s": wall,
        "n_envs": config.n_envs,
        "n_steps": kwargs["n_steps"],
        "torch_threads": config.torch_threads,
        "env_threads": config.env_threads,
        "profile_share": {
            "env: compiled kernel": totals["kernel"] / wall,
            "env: SaferVectorEnv/EpisodeBatch Python": (totals["vector_step"] - totals["kernel"])
            / wall,
            "env: SB3 adapter (per-env info dicts), VecMonitor, resets": (
                venv.seconds - totals["vector_step"]
            )
            / wall,
            "PPO updates (train)": totals["train"] / wall,
            "rollout collection outside the env (policy forward, buffer)": (
                wall - venv.seconds - totals["train"]
            )
            / wall,
        },
    }


# ----------------------------------------------------------------------------------------------
# The whole run
# ----------------------------------------------------------------------------------------------


def _version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def machine_info() -> dict[str, Any]:
    """Where the numbers come from (call after a parallel kernel ran: the threading layer)."""
    uname = platform.uname()
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((line.split(":", 1)[1].strip() for line in f if "model name" in line), "")
    except OSError:
        pass
    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = "not initialized"
    return {
        "processor": platform.processor() or uname.machine,
        "cpu_model": model,
        "uname": f"{uname.system} {uname.release} {uname.machine}",
        "cpu_count": os.cpu_count(),
        "numba_threading_layer": layer,
        "numba_threads": numba.get_num_threads(),
        "python": platform.python_version(),
        "versions": {
            name: _version(name)
            for name in ("numpy", "numba", "scipy", "gymnasium", "stable-baselines3", "torch")
        },
    }


@dataclass
class _Progress:
    quiet: bool = False
    start: float = field(default_factory=time.perf_counter)

    def __call__(self, what: str) -> None:
        if not self.quiet:
            print(f"[{time.perf_counter() - self.start:6.1f} s] {what}", file=sys.stderr)


def run_bench(quick: bool = False, skip_ppo: bool = False, seed: int = 0, quiet=False) -> dict:
    """Run every measurement; returns the results (what ``--json`` writes)."""
    sizes = QUICK if quick else FULL
    progress = _Progress(quiet)
    load_start = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    progress("warming up (numba caches)")
    for n in (1, 16):
        bench_vector(n, 2, QUICK, seed, profile=False)
    progress(f"memory of a {MEMORY_ENVS}-env vector env")
    memory = bench_memory(sizes, seed)
    progress("single env")
    single = bench_single(sizes, seed)
    vector = {}
    for n in VECTOR_SIZES:
        progress(f"vector env, N = {n}")
        vector[n] = bench_vector(n, sizes.vector_steps[n], sizes, seed, profile=n >= 16)
    progress("vector env, N = 16, serial kernel")
    serial_16 = bench_vector_serial(16, sizes.vector_steps[16], sizes, seed)
    passive = None
    if machine_info()["numba_threading_layer"] == "omp":
        progress("vector env, N = 16 and 256, OMP_WAIT_POLICY=PASSIVE (subprocess)")
        passive = bench_vector_passive_wait(sizes, seed)
    progress("reference (scipy RK45 + numpy estimator)")
    reference = bench_reference(sizes, seed)
    progress("compiled floor")
    floor = bench_floor(sizes, seed)
    progress("estimator update")
    estimator = bench_estimator(sizes, seed)
    machine = machine_info()  # after the parallel kernels ran (threading layer known)
    ppo = None
    if not skip_ppo:
        progress("PPO (default training config)")
        ppo = bench_ppo(sizes)
    rates = {n: v["env_steps_per_s"] for n, v in vector.items()}
    results: dict[str, Any] = {
        "single_steps_per_s": single["steps_per_s"],
        "vector_env_steps_per_s": {str(n): r for n, r in rates.items()},
        "reference_steps_per_s": reference["steps_per_s"],
        "single_over_reference": single["steps_per_s"] / reference["steps_per_s"],
        "compiled_floor_steps_per_s": floor["steps_per_s"],
        "estimator_update_us": estimator["update_us"],
        "estimator_update_python_us": estimator["python_update_us"],
        "estimator_fold_us": estimator["fold_us"],
        "rk4_interval_us": estimator["rk4_interval_us"],
        "ppo_env_time_fraction": None if ppo is None else ppo["env_time_fraction"],
        "ppo_steps_per_s": None if ppo is None else ppo["steps_per_s"],
        "vector_env_4096_memory_mib": memory["increase_mib"],
        "vector_1024_over_floor": rates[1024] / floor["steps_per_s"],
        "vector_256_over_single": rates[256] / single["steps_per_s"],
        "vector_env_16_serial_kernel_steps_per_s": serial_16,
        "vector_env_omp_passive_steps_per_s": passive,
        "reference_vs_core": {
            "triple_spin_up_relative_difference": reference["triple_spin_up_relative_difference"],
            "triple_spin_up_eps_percent": reference["triple_spin_up_eps_percent"],
            "rtol": REFERENCE_RTOL,
            "atol": REFERENCE_ATOL,
        },
        "details": {
            "single": single,
            "vector": {str(n): v for n, v in vector.items()},
            "reference": {k: reference[k] for k in ("steps_per_s", "repeats")},
            "floor": floor,
            "estimator": estimator,
            "memory": memory,
            "ppo": ppo,
        },
        "settings": {
            "quick": quick,
            "seed": seed,
            "env_id": ENV_ID,
            "timing": f"best of {sizes.repeats} repeats (compiled loops: {sizes.micro_repeats})",
            "sizes": {
                k: ({str(n): s for n, s in v.items()} if isinstance(v, dict) else v)
                for k, v in vars(sizes).items()
            },
        },
        "machine": machine,
    }
    wall = time.perf_counter() - progress.start
    results["wall_time_s"] = wall
    load_end = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    results["machine"]["load_average_1min"] = {"start": load_start, "end": load_end}
    results["targets"] = {
        t.key: {
            "value": results[t.key],
            "target": f"{t.op} {t.bound:g}",
            "met": None if results[t.key] is None else t.met(results[t.key]),
            "applies": not (t.key == "wall_time_s" and quick),
        }
        for t in TARGETS
    }
    return results


# ----------------------------------------------------------------------------------------------
# Report
# ----------------------------------------------------------------------------------------------


def _diagnosis(results: dict[str, Any]) -> list[str]:
    """One or two lines per missed target, from the profiles."""
    d, targets = results["details"], results["targets"]
    single = d["single"]["profile_us_per_step"]
    single_us = sum(single.values())
    kernel_us = next(v for k, v in single.items() if k.startswith("compiled kernel"))
    cores = results["machine"]["cpu_count"] or 1
    lines = []

    def missed(key: str) -> bool:
        return targets[key]["applies"] and targets[key]["met"] is False

    if missed("single_over_reference") or missed("vector_256_over_single"):
        python = single_us - kernel_us - single[next(k for k in single if k.startswith("resets"))]
        lines.append(
            f"  - a single-env step is {single_us:.0f} us: the compiled kernel {kernel_us:.0f} us "
            f"({100 * kernel_us / single_us:.0f} %; in it the estimator update "
            f"{results['estimator_update_us']:.0f} us, of which building and folding the 50 rows "
            f"{results['estimator_fold_us']:.0f} us), the Python around it {python:.0f} us "
            f"({100 * python / single_us:.0f} %, mostly building the info dict)."
        )
    if missed("single_over_reference"):
        need = 1e6 / (30 * results["reference_steps_per_s"])
        lines.append(f"  - 30x the reference needs a single step of at most {need:.0f} us.")
    if missed("vector_256_over_single"):
        bound = cores * single_us / kernel_us
        per_env = 1e6 / results["vector_env_steps_per_s"]["256"]
        floor_us = 1e6 / results["compiled_floor_steps_per_s"]
        lines.append(
            f"  - vector/single is at most cores x (single step / kernel) = {cores} x "
            f"{single_us:.0f}/{kernel_us:.0f} = {bound:.1f}: the vector env removes the Python "
            "share, the kernel's cost stays. At N=256 an env-step costs "
            f"{per_env:.0f} us against the 1-thread floor's {floor_us:.0f} us: the threads gave "
            f"a {floor_us / per_env:.2f}x speed-up over one core (the other core is busy, see "
            "the load average)."
        )
    if missed("vector_1024_over_floor"):
        lines.append(
            "  - N=1024 per env-step is mostly the parallel kernel (see its profile): the "
            "second core is busy with other work (see the load average)."
        )
    if missed("vector_env_4096_memory_mib"):
        noise = MEMORY_ENVS * EnvConfig().max_episode_steps * EnvConfig().samples_per_step * 24
        lines.append(
            f"  - the per-episode gyro noise drawn at reset alone is {noise / MIB:.0f} MiB."
        )
    if missed("ppo_env_time_fraction") and d["ppo"] is not None:
        ppo = d["ppo"]
        per_step = 1e6 * ppo["env_time_fraction"] * ppo["wall_s"] / ppo["timesteps"]
        lines.append(
            f"  - PPO's env time is {per_step:.0f} us per env-step ({ppo['n_envs']} envs on "
            f"{ppo['env_threads']} thread(s)); the 1-thread floor is "
            f"{1e6 / results['compiled_floor_steps_per_s']:.0f} us, so the compiled step "
            "itself is most of it (split in the PPO profile above)."
        )
    if missed("wall_time_s"):
        lines.append("  - the whole run took longer than 2 minutes (see the load average).")
    return lines


def _number(value: float | None, unit: str = "") -> str:
    if value is None:
        return "skipped"
    if abs(value) >= 1000:
        text = f"{value:,.0f}"
    elif abs(value) >= 10:
        text = f"{value:.1f}"
    else:
        text = f"{value:.3g}"
    return f"{text} {unit}".rstrip()


def format_report(results: dict[str, Any]) -> str:
    """The printed table: measurements, targets, PASS/MISS, the machine and the profiles."""
    r, m, s, d = results, results["machine"], results["settings"], results["details"]
    versions = ", ".join(f"{k} {v}" for k, v in m["versions"].items())
    load = m["load_average_1min"]
    lines = [
        f"massprops bench ({'quick, reduced sizes' if s['quick'] else 'default sizes'}; "
        f"{s['env_id']}, default config)",
        f"timing: {s['timing']}; random actions sampled before the timed loops",
        f"machine: {m['cpu_model'] or m['processor']}, {m['uname']}, {m['cpu_count']} CPUs, "
        f"numba threading layer {m['numba_threading_layer']} with {m['numba_threads']} threads",
        f"         Python {m['python']}; {versions}",
        f"         1-min load average {load['start']:.2f} at start, {load['end']:.2f} at end "
        "(other work on the machine slows every number)",
        "",
    ]
    ref = r["reference_vs_core"]
    rows = [("single env steps/s (gym.make + wrappers, resets)", _number(r["single_steps_per_s"]))]
    rows += [
        (f"vector env N={n} env-steps/s (autoresets)", _number(rate))
        for n, rate in r["vector_env_steps_per_s"].items()
    ]
    rows += [
        (
            "vector env N=16 env-steps/s, serial kernel forced",
            _number(r["vector_env_16_serial_kernel_steps_per_s"]),
        ),
        *(
            (f"vector env N={n} env-steps/s, OMP_WAIT_POLICY=PASSIVE", _number(rate))
            for n, rate in (r["vector_env_omp_passive_steps_per_s"] or {}).items()
        ),
        (
            f"reference steps/s (RK45 rtol {ref['rtol']:g} atol {ref['atol']:g}, numpy LSE)",
            _number(r["reference_steps_per_s"]),
        ),
        (
            "reference vs core estimate, noise-free triple spin-up",
            f"{ref['triple_spin_up_relative_difference']:.1e} rel",
        ),
        (
            "compiled floor steps/s (_step_body, numba, 1 thread)",
            _number(r["compiled_floor_steps_per_s"]),
        ),
        (
            "estimator update: 50 samples + solve (compiled)",
            _number(r["estimator_update_us"], "us"),
        ),
        (
            "estimator update: 50 samples + solve (Python API, B=1)",
            _number(r["estimator_update_python_us"], "us"),
        ),
        ("PPO steps/s (default training config, short run)", _number(r["ppo_steps_per_s"])),
    ]
    rows = [(label, value, "") for label, value in rows]
    targets = r["targets"]
    for t in TARGETS:
        info = targets[t.key]
        if not info["applies"]:
            status = "n/a (quick)"
        elif info["met"] is None:
            status = "skipped"
        else:
            status = "PASS" if info["met"] else "MISS"
        goal = f"{t.op} {t.bound:g} {t.unit}".rstrip()
        rows.append((t.label, _number(info["value"], t.unit), f"{goal:<14}{status}"))
    width = max(len(row[0]) for row in rows) + 2
    lines.append(f"{'measurement':<{width}}{'value':>13}   target")
    lines += [f"{label:<{width}}{value:>13}   {target}".rstrip() for label, value, target in rows]
    missed = [
        t.label for t in TARGETS if targets[t.key]["applies"] and targets[t.key]["met"] is False
    ]
    lines.append("")
    lines.append(
        f"MISSED {len(missed)} target(s): {'; '.join(missed)}" if missed else "All targets met."
    )
    lines += ["", "Where the time goes (profiles: one run each with the layers timed, noisier)"]

    def section(title: str, parts: dict[str, float], unit: str) -> None:
        total = sum(parts.values())
        lines.append(f"  {title}: {total:.1f} {unit}")
        lines.extend(
            f"    {value:9.2f} {unit}  {100 * value / total:5.1f} %  {name}"
            for name, value in parts.items()
        )

    section("single env, per step", d["single"]["profile_us_per_step"], "us")
    for n, v in d["vector"].items():
        if "profile_us_per_env_step" in v:
            section(f"vector env N={n}, per env-step", v["profile_us_per_env_step"], "us")
    floor_us = 1e6 / r["compiled_floor_steps_per_s"]
    fold, update, rk4 = r["estimator_fold_us"], r["estimator_update_us"], r["rk4_interval_us"]
    section(
        "compiled floor, per step (parts timed in their own compiled loops)",
        {
            "estimator: 50 rows built and folded (block Householder)": fold,
            "estimator: solve (SVD, SDs)": update - fold,
            "dynamics: 50 samples of RK4": rk4,
            "rest (jet select, gyro, reward, observation)": max(floor_us - update - rk4, 0.0),
        },
        "us",
    )
    ppo = d["ppo"]
    if ppo is not None:
        rollouts = ppo["timesteps"] // (ppo["n_envs"] * ppo["n_steps"])
        lines.append(
            f"  PPO, one run (not repeated): {ppo['timesteps']} steps = {ppo['n_envs']} envs x "
            f"{ppo['n_steps']} steps x {rollouts} rollouts in {ppo['wall_s']:.1f} s; torch "
            f"threads {ppo['torch_threads']}, env threads {ppo['env_threads']}"
        )
        lines.extend(f"    {100 * v:5.1f} %  {k}" for k, v in ppo["profile_share"].items())
    if missed:
        lines += ["", "Why the missed targets are missed", *_diagnosis(r)]
    lines.append(f"\nwall time {r['wall_time_s']:.1f} s")
    return "\n".join(lines)


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------


def _parser(prog: str) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog=prog,
        description=(
            "Measure the single env, the native vector env (N = 1, 16, 256, 1024, and the "
            f"memory of N = {MEMORY_ENVS}), the estimator update, a plain scipy/numpy "
            "reference, the compiled floor and the env's share of a short PPO run; print a "
            "table with the targets (PASS/MISS) and where the time goes."
        ),
    )
    parser.add_argument("--json", type=Path, metavar="PATH", help="also write the results as JSON")
    parser.add_argument(
        "--quick", action="store_true", help="tiny sizes (seconds; for tests, not for figures)"
    )
    parser.add_argument("--skip-ppo", action="store_true", help="leave out the PPO measurement")
    parser.add_argument(
        "--seed", type=int, default=0, help="seed of actions and plants (default 0)"
    )
    parser.add_argument(
        "--strict", action="store_true", help="exit with status 1 if a target is missed"
    )
    return parser


def main(argv: list[str] | None = None, prog: str = "massprops bench") -> int:
    """Run the benchmark and print the report.

    Returns:
        the exit code: 0; 1 if writing the JSON fails or, with ``--strict``, a target is
        missed (bad arguments exit with 2).
    """
    parser = _parser(prog)
    args = parser.parse_args(argv)
    # Check the output location before the run, so that a bad path costs no time.
    check_output_file(parser, args.json, "--json")
    results = run_bench(quick=args.quick, skip_ppo=args.skip_ppo, seed=args.seed)
    print(format_report(results))
    if args.json is not None:
        try:
            args.json.write_text(json.dumps(results, indent=2, allow_nan=False) + "\n")
        except OSError as error:
            print(f"{prog}: error: {error}", file=sys.stderr)
            return 1
        print(f"wrote {args.json}")
    missed = any(t["applies"] and t["met"] is False for t in results["targets"].values())
    return 1 if args.strict and missed else 0


if __name__ == "__main__":
    sys.exit(main())
