"""The references the compiled engine is measured against: the same decision interval written
with scipy's ``solve_ivp`` and a numpy estimator (its speed, and its agreement with the core on
a noise-free triple spin-up), and a fixed compiled workload (`reference_kernel`) that sets the
scale of what one core does in a decision interval's worth of arithmetic."""

from __future__ import annotations

import time
from typing import Any

import gymnasium as gym
import numpy as np
from numba import njit

import massprops_env  # noqa: F401  (registers the ids)
from massprops.bench.timing import ENV_ID, Sizes, best_rate
from massprops_env.config import EnvConfig
from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.estimation.lse import COND_CAP, REGRESSOR_RANK_TOL
from massprops_env.core.physics.dynamics import matrix_entries, rk4_rates
from massprops_env.core.physics.safer import MAX_JETS_PER_CYCLE
from massprops_env.policies import scripted_policy

REFERENCE_RTOL = 1e-6
"""solve_ivp's relative tolerance in the reference (its atol is `REFERENCE_ATOL`, rad/s)."""
REFERENCE_ATOL = 1e-8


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
        # The engine only for its action table and plant draw.
        self.engine = EpisodeBatch(self.config.episode_params(), 1)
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
        keep = s > REGRESSOR_RANK_TOL * s[0]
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

    best, rates = best_rate(run, sizes.repeats)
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


REFERENCE_KERNEL_SUBSTEPS = 2
"""RK4 steps per gyro sample in `reference_kernel` (the env's default is 1)."""


@njit(cache=True)
def reference_kernel(steps, samples, inertia, inertia_inv, moments):
    """A fixed compiled workload, one thread: ``steps`` env-steps of ``samples`` gyro samples
    of the rigid body, each sample ``REFERENCE_KERNEL_SUBSTEPS`` RK4 steps (the core's
    `dynamics.rk4_rates`) plus a 6x6 Gram update of the sample's energy-regressor row
    chi(w) = [wx^2/2, wy^2/2, wz^2/2, wx wy, wx wz, wy wz]. The body restarts at rest every
    60 steps; ``moments`` (13, 3) are cycled one per step (the commands' moments, N m).
    Returns a checksum, so no work is optimized away."""
    inertia_t, inertia_inv_t = matrix_entries(inertia), matrix_entries(inertia_inv)
    gram = np.zeros((6, 6))
    row = np.empty(6)
    w0, w1, w2 = 0.0, 0.0, 0.0
    dt = 0.02
    for i in range(steps):
        if i % 60 == 0:
            w0, w1, w2 = 0.0, 0.0, 0.0
        m = moments[i % moments.shape[0]]
        moment = (m[0], m[1], m[2])
        for _ in range(samples):
            w0, w1, w2 = rk4_rates(
                (w0, w1, w2), inertia_t, inertia_inv_t, moment, dt, REFERENCE_KERNEL_SUBSTEPS
            )
            row[0], row[1], row[2] = 0.5 * w0 * w0, 0.5 * w1 * w1, 0.5 * w2 * w2
            row[3], row[4], row[5] = w0 * w1, w0 * w2, w1 * w2
            for a in range(6):
                for b in range(6):
                    gram[a, b] += row[a] * row[b]
    return gram[0, 0] + gram[5, 5]


def bench_reference_kernel(sizes: Sizes, seed: int) -> dict[str, Any]:
    """Steps/s of `reference_kernel` (the default config's 50 samples per step, Table 2's
    inertia, the 13 commands' moments), best of the compiled loops' repeats."""
    engine = EpisodeBatch(EnvConfig().episode_params(), 1)
    inertia = engine.model.nominal.inertia.copy()
    inertia_inv = np.linalg.inv(inertia)
    com = engine.model.nominal.com
    table = engine.table
    full = MAX_JETS_PER_CYCLE  # every command's moment with the budget not limiting
    moments = np.ascontiguousarray(
        table.moment_origin[:, full] - np.cross(com, table.force[:, full])
    )
    samples = engine.samples_per_step
    reference_kernel(5, samples, inertia, inertia_inv, moments)  # compile / load the cache
    steps = sizes.floor_steps * 4

    def run():
        start = time.perf_counter()
        reference_kernel(steps, samples, inertia, inertia_inv, moments)
        return steps, time.perf_counter() - start

    best, rates = best_rate(run, sizes.micro_repeats)
    return {
        "steps_per_s": best,
        "repeats": rates,
        "samples_per_step": samples,
        "substeps": REFERENCE_KERNEL_SUBSTEPS,
    }
