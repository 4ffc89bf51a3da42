"""B SAFER episodes stepped together: the engine under the single env and the vector env.

A decision interval of one body is one call of the compiled `_step_body`: the jet-select and
budget lookup, RK4 over each gyro sample with the jets held (`dynamics.rk4_sample`), the
gyro, the estimator's rows built (`estimator.sample_row`), folded in one block
(`estimator.householder_fold`) and solved (`estimator.solve_body`), the reward and the
observation. The single env is this engine with B = 1 and the vector env the same engine
with B = N, so their numbers cannot drift apart. The engine takes its numbers from
`EpisodeParams` (SI units), not from the Gymnasium layer's `EnvConfig`, which converts to it
with ``EnvConfig.episode_params()``.

Reward (see the env's docstring): with c = log10 cond(Phi) capped at ``log10_cond_cap`` and
e = log10 eps clipped to [floor, cap] (both at their caps while Phi is rank-deficient),

    r_t = cond_weight (c_{t-1} - c_t) + error_weight (e_{t-1} - e_t)
          - propellant_cost * jet-seconds_t - rate_limit_penalty * [rate limit exceeded],

so an episode's return is cond_weight (c_0 - c_T) + error_weight (e_0 - e_T) minus the costs.
With the "information" reward, e is log10 of the Cramér–Rao bound of the data so far
(`information.relative_bounds` of the Fisher information, which the step accumulates sample by
sample from the sensitivities of `dynamics.rk4_sensitivity_sample`) and the cond term is left
out: the return is error_weight (e_0 - e_T) minus the costs.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numba import njit, prange

from massprops_env.core.dynamics import rk4_sample
from massprops_env.core.errors import (
    EpisodeErrors,
    ErrorSources,
    draw_errors,
    quantize,
    true_jet_vectors,
)
from massprops_env.core.estimator import (
    _CHI_COEFFS,
    _CHI_EXPONENTS,
    COND_CAP,
    EstimatorBatch,
    EstimatorSpec,
    _reduction_matrix,
    householder_fold,
    sample_row,
    solve_body,
)
from massprops_env.core.gyro import gyro_noise
from massprops_env.core.information import (
    GyroData,
    add_gram,
    integrate_with_sensitivities,
    relative_bounds,
)
from massprops_env.core.jet_select import ACTION_MODES, AXES, build_action_table
from massprops_env.core.params import MassProperties, inertia_to_theta
from massprops_env.core.plants import PLANT_CHOICES, PlantDistribution
from massprops_env.core.reward import RewardParams, check
from massprops_env.core.safer import MAX_JETS_PER_CYCLE, ROTATION_AXES, SaferModel

_WHOLE = 1e-9


@dataclass(frozen=True, eq=False)
class EpisodeParams:
    """Everything the engine needs to run SAFER episodes, in SI units.

    Attributes:
        model: jets, gyro and the nominal plant.
        estimator: what the onboard estimator estimates and how (its ``noise_sd`` is the one
            the bias compensation assumes).
        plants: the distribution each randomized episode's plant is drawn from.
        plant: "randomized" (drawn from ``plants`` each episode) or "nominal"
            (``model.nominal``).
        action_mode: "discrete" or "multidiscrete" (see `jet_select`).
        decision_interval: time one action is held, s (a whole number of gyro samples).
        duration: episode length, s (a whole number of decision intervals).
        jet_budget: propellant, jet-seconds.
        rate_limit: body-rate limit on |w|, rad/s.
        n_substeps: RK4 steps per gyro sample.
        observe_estimator: the observation carries the estimator's state.
        information: track the Fisher information of the data so far on the true plant, and
            its Cramér–Rao bounds (required by the "information" reward).
        record: keep every gyro sample and command of the episode (`EpisodeBatch.recording`).
        reward: the reward's weights and caps.
        errors: the true plant's jet, gyro and environment errors, drawn per episode (none
            by default: the idealised world of the paper).
        samples_per_step: gyro samples per decision interval (derived).
        max_steps: decision intervals per episode (derived).
    """

    model: SaferModel
    estimator: EstimatorSpec
    plants: PlantDistribution
    plant: str = "randomized"
    action_mode: str = "discrete"
    decision_interval: float = 1.0
    duration: float = 60.0
    jet_budget: float = 30.0
    rate_limit: float = math.radians(60.0)
    n_substeps: int = 1
    observe_estimator: bool = False
    information: bool = False
    record: bool = False
    reward: RewardParams = field(default_factory=RewardParams)
    errors: ErrorSources = field(default_factory=ErrorSources)
    samples_per_step: int = field(init=False)
    max_steps: int = field(init=False)

    def __post_init__(self) -> None:
        check(self.plant in PLANT_CHOICES, "plant", self.plant, f"must be one of {PLANT_CHOICES}")
        check(
            self.action_mode in ACTION_MODES,
            "action_mode", self.action_mode, f"must be one of {ACTION_MODES}",
        )  # fmt: skip
        for name in ("decision_interval", "duration", "rate_limit"):
            value = getattr(self, name)
            check(math.isfinite(value) and value > 0, name, value, "must be positive")
        check(self.jet_budget >= 0, "jet_budget", self.jet_budget, "must be non-negative")
        check(self.n_substeps >= 1, "n_substeps", self.n_substeps, "must be at least 1")
        samples = self.decision_interval / self.model.gyro.dt
        check(
            abs(samples - round(samples)) < _WHOLE and round(samples) >= 1,
            "decision_interval", self.decision_interval, "must be a whole number of gyro samples",
        )  # fmt: skip
        steps = self.duration / self.decision_interval
        check(
            abs(steps - round(steps)) < _WHOLE and round(steps) >= 1,
            "duration", self.duration, "must be a whole number of decision intervals",
        )  # fmt: skip
        check(
            self.information or self.reward.mode != "information",
            "information", self.information, 'must be true for the "information" reward',
        )  # fmt: skip
        object.__setattr__(self, "samples_per_step", round(samples))
        object.__setattr__(self, "max_steps", round(steps))


RAD_TO_DEG = 180.0 / math.pi
OBS_RATE_BOUND = 2.0
"""Rates are observed as w / rate limit, clipped to +-2."""
OBS_ESTIMATE_BOUND = 5.0
"""Normalized estimates and SDs are clipped to +-5."""

# Indices into the packed constants array `EpisodeBatch.consts` (one argument for the kernel).
(
    K_DT, K_SUBSTEPS, K_INTERVAL, K_BUDGET, K_RATE_LIMIT, K_MAX_STEPS, K_W_COND, K_W_ERROR,
    K_PROPELLANT_COST, K_PENALTY, K_LOG_COND_CAP, K_LOG_ERR_FLOOR, K_LOG_ERR_CAP, K_NOISE_VAR,
    K_RANK_TOL, K_TRUST, K_ESTIMATE_COM, K_COMPENSATE, K_OBSERVE_ESTIMATOR, K_INFORMATION,
    K_REWARD_INFORMATION, K_GYRO_SD, K_JET_ERRORS, K_GYRO_AXES, K_QUANTIZATION, K_TORQUE,
    N_CONSTS,
) = range(27)  # fmt: skip


@njit(cache=True)
def _observe_body(
    consts, steps, jet_seconds, cond, theta_hat, theta_sd, theta_scale, rates_obs, obs
):
    """One body's observation (see `observation_names`)."""
    rate_limit = consts[K_RATE_LIMIT]
    k = 0
    for which in range(2):
        for c in range(3):
            v = rates_obs[which, c] / rate_limit
            obs[k] = min(max(v, -OBS_RATE_BOUND), OBS_RATE_BOUND)
            k += 1
    obs[6] = steps / consts[K_MAX_STEPS]
    budget = consts[K_BUDGET]
    obs[7] = min(max(1.0 - jet_seconds / budget, 0.0), 1.0) if budget > 0 else 0.0
    if consts[K_OBSERVE_ESTIMATOR] > 0:
        cap = consts[K_LOG_COND_CAP]
        obs[8] = min(np.log10(cond), cap) / cap
        n = theta_hat.shape[0]
        for i in range(n):
            v = theta_hat[i] / theta_scale[i]
            obs[9 + i] = min(max(v, -OBS_ESTIMATE_BOUND), OBS_ESTIMATE_BOUND)
            obs[9 + n + i] = min(theta_sd[i] / theta_scale[i], OBS_ESTIMATE_BOUND)


@njit(cache=True)
def _clipped_log_mean(consts, values):
    """Mean over the estimated groups of log10 value clipped to [error floor, error cap]."""
    lo, hi = consts[K_LOG_ERR_FLOOR], consts[K_LOG_ERR_CAP]
    parts = 2 if consts[K_ESTIMATE_COM] > 0 else 1
    acc = 0.0
    for i in range(parts):
        acc += min(max(np.log10(max(values[i], 1e-300)), lo), hi)
    return acc / parts


@njit(cache=True)
def _score_body(consts, cond, sv, eps, score):
    """[capped log10 cond, clipped log10 eps] into score[:2]."""
    if sv[sv.shape[0] - 1] <= consts[K_RANK_TOL] * sv[0]:
        score[0] = consts[K_LOG_COND_CAP]
        score[1] = consts[K_LOG_ERR_CAP]
        return
    score[0] = min(np.log10(cond), consts[K_LOG_COND_CAP])
    score[1] = _clipped_log_mean(consts, eps)


@njit(cache=True)
def _moment_about(m_origin, force, com):
    """M_origin - R x F: the moment about the c.m. R of jets with these (N m, N, m)."""
    out = np.empty(3)
    out[0] = m_origin[0] - (com[1] * force[2] - com[2] * force[1])
    out[1] = m_origin[1] - (com[2] * force[0] - com[0] * force[2])
    out[2] = m_origin[2] - (com[0] * force[1] - com[1] * force[0])
    return out


@njit(cache=True)
def _step_body(
    consts, row, table_moment, table_force, table_jets, requested, noise, free_idx, known_idx,
    known_val, chi_exp, chi_coef, t_red, theta_scale,
    w_true, inertia, inertia_inv, com, theta_true, steps, jet_seconds, peak_rate, score,
    w_prev, lin, g_prev, q, r_aug, corr, n_rows, theta, sd, sv, status, rates_obs, eps, cond,
    reward, done, fired_out, obs, samples_out,
    info_group, sens_momentum, sens, fisher, crlb, record_samples, record_commands,
    true_moment, true_force, gyro_matrix, torque, record_true,
):  # fmt: skip
    """One decision interval of one body (state arrays are this body's; scalars in 1-arrays).

    ``noise`` (steps, K, 3) is this episode's gyro noise plus bias, drawn at reset. Writes
    reward[0], done[:3] = [terminated, truncated, refused], fired_out[0] (jets fired), obs and
    the interval's gyro samples ``samples_out`` (K, 3).

    With the information tracked (``consts[K_INFORMATION]``), the rates are integrated with
    their sensitivities (state ``sens_momentum`` = I S, ``sens`` = S, (3, p)), every sample's
    S^T S is added to ``fisher`` (p, p) and the bounds go to ``crlb`` (2,) (``info_group``:
    0 inertia, 1 c.m. per parameter). ``record_samples`` (steps, K, 3) and
    ``record_commands`` (steps, 2, 3) receive the interval's gyro samples and (moment about
    the origin, force) when they are not empty.

    The true plant's errors (flags in ``consts``): its jets' table ``true_moment`` /
    ``true_force`` (A, 5, 3) drive the dynamics while the estimator gets the nominal
    commands (``record_true`` (steps, 2, 3) receives the true ones), the constant
    disturbance ``torque`` (3,) N m joins the jets' moment about the c.m., and the gyro
    senses ``gyro_matrix`` (3, 3) times the rates, rounded to ``consts[K_QUANTIZATION]``.
    """
    estimate_com = consts[K_ESTIMATE_COM] > 0
    compensate = consts[K_COMPENSATE] > 0
    interval = consts[K_INTERVAL]
    # Jet selection under the budget: what the action asks for, as far as propellant allows.
    left = max(consts[K_BUDGET] - jet_seconds[0], 0.0)
    allowed = min(int(np.floor(left / interval + 1e-9)), MAX_JETS_PER_CYCLE)
    fired = table_jets[row, allowed]
    m_origin = table_moment[row, allowed]
    force = table_force[row, allowed]
    jet_errors = consts[K_JET_ERRORS] > 0
    m_true = true_moment[row, allowed] if jet_errors else m_origin
    f_true = true_force[row, allowed] if jet_errors else force
    # Dynamics take the moment about the c.m., sum (r_i - R) x F_i = M_origin - R x F, of the
    # true jets plus any disturbance; the estimator the nominal moment its model needs (about
    # the c.m. if known, else about the origin).
    jets_cm = _moment_about(m_true, f_true, com)
    moment_est = m_origin if estimate_com else jets_cm
    if jet_errors and not estimate_com:
        moment_est = _moment_about(m_origin, force, com)
    moment_cm = jets_cm + torque if consts[K_TORQUE] > 0 else jets_cm
    gyro_axes = consts[K_GYRO_AXES] > 0
    quantization = consts[K_QUANTIZATION]
    n_lin = lin.shape[0]
    z, zr, g = np.empty(6 + n_lin), np.empty(r_aug.shape[0]), np.empty((n_lin, 3))
    w_next, measured, mean = np.empty(3), np.empty(3), np.zeros(3)
    samples = noise.shape[1]
    block = np.empty((r_aug.shape[0], samples))
    step_noise = noise[min(steps[0], noise.shape[0] - 1)]
    dt, n_substeps, noise_var = consts[K_DT], int(consts[K_SUBSTEPS]), consts[K_NOISE_VAR]
    peak = 0.0
    information = consts[K_INFORMATION] > 0
    if information:  # the interval's rates with their sensitivities, in one call
        rates = np.empty((samples, 3))
        rows_block = np.empty((sens.shape[1], 3 * samples))
        integrate_with_sensitivities(
            w_true, sens_momentum, inertia, inertia_inv, moment_cm, f_true, dt, n_substeps,
            3 if estimate_com else 0, rates, rows_block,
        )  # fmt: skip
        add_gram(rows_block, 3 * samples, fisher)
    for k in range(samples):
        if information:
            w_next[0], w_next[1], w_next[2] = rates[k, 0], rates[k, 1], rates[k, 2]
        else:
            rk4_sample(w_true, inertia, inertia_inv, moment_cm, dt, n_substeps, w_next)
            w_true[0], w_true[1], w_true[2] = w_next[0], w_next[1], w_next[2]
        peak = max(peak, np.sqrt(w_next[0] ** 2 + w_next[1] ** 2 + w_next[2] ** 2))
        for c in range(3):
            if gyro_axes:
                sensed = gyro_matrix[c, 0] * w_next[0] + gyro_matrix[c, 1] * w_next[1]
                measured[c] = sensed + gyro_matrix[c, 2] * w_next[2] + step_noise[k, c]
            else:
                measured[c] = w_next[c] + step_noise[k, c]
            if quantization > 0:
                measured[c] = quantization * np.floor(measured[c] / quantization + 0.5)
            mean[c] += measured[c] / samples
            samples_out[k, c] = measured[c]
        sample_row(
            measured, moment_est, force, True, dt, estimate_com, free_idx, known_idx, known_val,
            noise_var, compensate, chi_exp, chi_coef, w_prev, lin, g_prev, q, corr, z, zr, g,
        )  # fmt: skip
        block[:, k] = zr
    if record_samples.shape[0] > 0:
        record_samples[steps[0]] = samples_out
        for c in range(3):
            record_commands[steps[0], 0, c] = m_origin[c]
            record_commands[steps[0], 1, c] = force[c]
            record_true[steps[0], 0, c] = m_true[c]
            record_true[steps[0], 1, c] = f_true[c]
    householder_fold(r_aug, block, samples)  # the interval's rows in one block update
    n_rows[0] += samples
    cond[0] = solve_body(
        r_aug, n_rows[0], corr, t_red, compensate, consts[K_RANK_TOL], consts[K_TRUST],
        COND_CAP, theta, sd, sv, status,
    )  # fmt: skip
    n_params = theta_true.shape[0]
    for part in range(2):
        lo, hi = (0, 6) if part == 0 else (6, n_params)
        num, den = 0.0, 0.0
        for i in range(lo, hi):
            num += (theta[i] - theta_true[i]) ** 2
            den += theta_true[i] ** 2
        eps[part] = 100.0 * np.sqrt(num / den) if den > 0.0 else 0.0
    for c in range(3):
        rates_obs[0, c] = measured[c]
        rates_obs[1, c] = mean[c]
    steps[0] += 1
    jet_seconds[0] += fired * interval
    peak_rate[0] = max(peak_rate[0], peak)
    previous0, previous1, previous2 = score[0], score[1], score[2]
    _score_body(consts, cond[0], sv, eps, score)
    if information:
        norms = np.zeros(2)
        for i in range(n_params):
            norms[info_group[i]] += theta_true[i] * theta_true[i]
        norms[0], norms[1] = np.sqrt(norms[0]), np.sqrt(norms[1])
        relative_bounds(fisher, theta_scale, info_group, consts[K_GYRO_SD], norms, crlb)
        score[2] = _clipped_log_mean(consts, crlb)
    violated = peak > consts[K_RATE_LIMIT]
    if consts[K_REWARD_INFORMATION] > 0:
        progress = consts[K_W_ERROR] * (previous2 - score[2])
    else:
        progress = consts[K_W_COND] * (previous0 - score[0]) + consts[K_W_ERROR] * (
            previous1 - score[1]
        )
    reward[0] = (
        progress
        - consts[K_PROPELLANT_COST] * fired * interval
        - (consts[K_PENALTY] if violated else 0.0)
    )
    done[0] = violated
    done[1] = steps[0] >= consts[K_MAX_STEPS] and not violated
    done[2] = fired < requested[row]
    fired_out[0] = fired
    _observe_body(consts, steps[0], jet_seconds[0], cond[0], theta, sd, theta_scale, rates_obs, obs)


def _make_step_kernel(parallel: bool):
    loop = prange if parallel else range

    def kernel(
        consts, rows, table_moment, table_force, table_jets, requested, noise, free_idx,
        known_idx, known_val, chi_exp, chi_coef, t_red, theta_scale,
        w_true, inertia, inertia_inv, com, theta_true, steps, jet_seconds, peak_rate, score,
        w_prev, lin, g_prev, q, r_aug, corr, n_rows, theta, sd, sv, status, rates_obs, eps,
        cond, reward, done, fired, obs, samples,
        info_group, sens_momentum, sens, fisher, crlb, record_samples, record_commands,
        true_moment, true_force, gyro_matrix, torque, record_true,
    ):  # fmt: skip
        for b in loop(rows.shape[0]):
            one = slice(b, b + 1)
            _step_body(
                consts, rows[b], table_moment, table_force, table_jets, requested, noise[b],
                free_idx, known_idx, known_val[b], chi_exp, chi_coef, t_red, theta_scale,
                w_true[b], inertia[b], inertia_inv[b], com[b], theta_true[b], steps[one],
                jet_seconds[one], peak_rate[one], score[b], w_prev[b], lin[b], g_prev[b], q[b],
                r_aug[b], corr[b], n_rows[one], theta[b], sd[b], sv[b], status[b],
                rates_obs[b], eps[b], cond[one], reward[one], done[b], fired[one], obs[b],
                samples[b], info_group, sens_momentum[b], sens[b], fisher[b], crlb[b],
                record_samples[b], record_commands[b], true_moment[b], true_force[b],
                gyro_matrix[b], torque[b], record_true[b],
            )  # fmt: skip

    return njit(cache=True, parallel=parallel)(kernel)


_step_serial = _make_step_kernel(parallel=False)
_step_parallel = _make_step_kernel(parallel=True)
PARALLEL_MIN_BATCH = 16
"""Batches at least this large are stepped on all cores."""


@njit(cache=True)
def _observe_kernel(
    index, consts, steps, jet_seconds, cond, theta, sd, theta_scale, rates_obs, obs
):
    for i in range(index.shape[0]):
        b = index[i]
        _observe_body(
            consts,
            steps[b],
            jet_seconds[b],
            cond[b],
            theta[b],
            sd[b],
            theta_scale,
            rates_obs[b],
            obs[i],
        )


@dataclass(frozen=True, eq=False)
class EpisodeRecording:
    """One episode's gyro samples and jet commands, and its true plant: what any estimator
    can be run on afterwards (`stack_recordings` turns a list into `GyroData`).

    Attributes:
        measured: gyro samples at t_0..t_K, rad/s (K+1, 3).
        moment_origin: the fired jets' moment about the body origin over each sample
            interval, N m (K, 3).
        force: their net force over each interval, N (K, 3).
        inertia: the true inertia matrix, kg m^2 (3, 3).
        com: the true c.m., m (3,) (known to the estimator in the inertia env).
        dt: gyro sample interval, s.
        noise_sd: gyro noise SD, rad/s.
        n_substeps: RK4 steps per sample of the simulation.
        estimate_com: the env estimated the c.m.
        true_moment_origin, true_force: what the true jets did over each interval (K, 3)
            (the same as the nominal ``moment_origin`` and ``force`` without jet errors).
        errors: the episode's true-plant errors (`errors.EpisodeErrors`), None without any.
    """

    measured: np.ndarray
    moment_origin: np.ndarray
    force: np.ndarray
    inertia: np.ndarray
    com: np.ndarray
    dt: float
    noise_sd: float
    n_substeps: int
    estimate_com: bool
    true_moment_origin: np.ndarray | None = None
    true_force: np.ndarray | None = None
    errors: EpisodeErrors | None = None

    @property
    def true_theta(self) -> np.ndarray:
        """[I11 I22 I33 I12 I13 I23 Rx Ry Rz]."""
        return np.concatenate([inertia_to_theta(self.inertia), self.com])


def stack_recordings(recordings: Sequence[EpisodeRecording]) -> GyroData:
    """Recordings of equal length as one batch of `GyroData` (the true c.m. as the known one).

    Raises ValueError for an empty list or recordings of different lengths or settings.
    """
    if not recordings:
        raise ValueError("no recordings to stack")
    first = recordings[0]
    for r in recordings:
        if r.measured.shape != first.measured.shape:
            raise ValueError(
                f"recordings differ in length ({r.measured.shape[0]} and "
                f"{first.measured.shape[0]} samples); stack episodes of one length"
            )
        if (r.dt, r.noise_sd, r.n_substeps) != (first.dt, first.noise_sd, first.n_substeps):
            raise ValueError("recordings differ in gyro rate, noise or substeps")
    return GyroData(
        measured=np.stack([r.measured for r in recordings]),
        moment_origin=np.stack([r.moment_origin for r in recordings]),
        force=np.stack([r.force for r in recordings]),
        com=np.stack([r.com for r in recordings]),
        dt=first.dt,
        noise_sd=first.noise_sd,
        n_substeps=first.n_substeps,
    )


@dataclass(frozen=True, eq=False)
class StepOutput:
    """What a step (or reset) of B bodies gives: arrays with leading axis B (the info comes
    from `EpisodeBatch.info` or `EpisodeBatch.info_one`)."""

    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


def observation_names(params: EpisodeParams) -> list[str]:
    """Names of the observation's entries, in order."""
    names = [f"w{a}_last" for a in "xyz"] + [f"w{a}_mean" for a in "xyz"]
    names += ["elapsed_fraction", "propellant_left_fraction"]
    if params.observe_estimator:
        estimated = params.estimator.names
        names += ["log10_cond_scaled"]
        names += [f"{p}_hat" for p in estimated] + [f"{p}_sd" for p in estimated]
    return names


def observation_bounds(params: EpisodeParams) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation Box."""
    n_params = params.estimator.n_params
    low = [-OBS_RATE_BOUND] * 6 + [0.0, 0.0]
    high = [OBS_RATE_BOUND] * 6 + [1.0, 1.0]
    if params.observe_estimator:
        low += [0.0] + [-OBS_ESTIMATE_BOUND] * n_params + [0.0] * n_params
        high += [1.0] + [OBS_ESTIMATE_BOUND] * n_params + [OBS_ESTIMATE_BOUND] * n_params
    return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)


def _per_body(array, batch: int) -> bool:
    return isinstance(array, np.ndarray) and array.ndim >= 1 and array.shape[0] == batch


class EpisodeBatch:
    """The state of B episodes and the step that advances them.

    Args:
        params: what the episodes are (validated).
        batch: number of bodies B.
    """

    def __init__(self, params: EpisodeParams, batch: int):
        self.params = params
        self.batch = b = int(batch)
        self.model = params.model
        self.gyro = self.model.gyro
        self.table = build_action_table(params.action_mode, self.model)
        self.spec = params.estimator
        self.distribution = params.plants
        self.samples_per_step = params.samples_per_step
        self.rate_limit = params.rate_limit
        self.obs_size = len(observation_names(params))
        n_params = self.spec.n_params
        self.t_red = _reduction_matrix(self.spec, np.zeros((1, 0)))[0]
        # Estimates are observed relative to the nominal parameter norms.
        theta_nominal = self.model.nominal.theta[:n_params]
        self.theta_scale = np.full(n_params, np.linalg.norm(theta_nominal[:6]))
        if self.spec.estimate_com:
            self.theta_scale[6:] = np.linalg.norm(theta_nominal[6:])
        reward = params.reward
        consts = np.zeros(N_CONSTS)
        consts[[K_DT, K_SUBSTEPS, K_INTERVAL, K_BUDGET]] = (
            self.gyro.dt, params.n_substeps, params.decision_interval, params.jet_budget
        )  # fmt: skip
        consts[[K_RATE_LIMIT, K_MAX_STEPS, K_W_COND, K_W_ERROR, K_PROPELLANT_COST, K_PENALTY]] = (
            self.rate_limit, params.max_steps, reward.cond_weight, reward.error_weight,
            reward.propellant_cost, reward.rate_limit_penalty,
        )  # fmt: skip
        consts[[K_LOG_COND_CAP, K_LOG_ERR_FLOOR, K_LOG_ERR_CAP]] = (
            reward.log10_cond_cap, np.log10(reward.error_floor_percent),
            np.log10(reward.error_cap_percent),
        )  # fmt: skip
        consts[[K_NOISE_VAR, K_RANK_TOL, K_TRUST]] = (
            self.spec.noise_sd**2, self.spec.rank_tol, self.spec.trust_threshold
        )  # fmt: skip
        consts[[K_ESTIMATE_COM, K_COMPENSATE, K_OBSERVE_ESTIMATOR]] = (
            self.spec.estimate_com, self.spec.compensate_bias, params.observe_estimator
        )  # fmt: skip
        consts[[K_INFORMATION, K_REWARD_INFORMATION, K_GYRO_SD]] = (
            params.information, reward.mode == "information", self.gyro.noise_sd
        )  # fmt: skip
        errors = params.errors
        consts[[K_JET_ERRORS, K_GYRO_AXES, K_QUANTIZATION, K_TORQUE]] = (
            errors.jets, errors.gyro_axes, errors.gyro_quantization, errors.torque
        )  # fmt: skip
        self.consts = consts
        self.inertia = np.zeros((b, 3, 3))
        self.inertia_inv = np.zeros((b, 3, 3))
        self.com = np.zeros((b, 3))
        self.theta_true = np.zeros((b, n_params))
        self.w_true = np.zeros((b, 3))
        self.noise = np.zeros((b, params.max_steps, self.samples_per_step, 3))
        self.estimator = EstimatorBatch(self.spec, b, self.gyro.dt, np.zeros((b, 3)))
        self.steps = np.zeros(b, dtype=np.int64)
        self.jet_seconds = np.zeros(b)
        self.peak_rate = np.zeros(b)
        self.score = np.zeros((b, 3))  # [log10 cond, log10 eps, log10 bound], as rewarded
        self.theta_hat = np.zeros((b, n_params))
        self.theta_sd = np.zeros((b, n_params))
        self.sv = np.zeros((b, len(self.spec.free_idx)))
        self.status = np.zeros((b, 2))
        self.cond = np.full(b, COND_CAP)
        self.rates_obs = np.zeros((b, 2, 3))
        self.samples = np.zeros((b, self.samples_per_step, 3))  # last interval's gyro samples
        self.eps = np.full((b, 2), 100.0)
        self._everyone = np.arange(b)
        self.fired = np.zeros(b, dtype=np.int64)  # jets fired in the last step
        # Last step's [rate limit exceeded, time up, firing refused, jet-select dropped part].
        self.flags = np.zeros((b, 4), dtype=np.bool_)
        self._axis_jets = np.array([2 if a in ROTATION_AXES else 1 for a in AXES])
        # The information of the data so far (empty arrays unless tracked).
        p = n_params if params.information else 0
        self.info_group = np.array([0] * 6 + [1] * (n_params - 6), dtype=np.int64)
        self.sens_momentum = np.zeros((b, 3, p))
        self.sens = np.zeros((b, 3, p))
        self.fisher = np.zeros((b, p, p))
        self.crlb = np.full((b, 2), np.inf)
        # The episode's record (empty unless kept).
        kept = params.max_steps if params.record else 0
        self.initial_sample = np.zeros((b, 3))
        self.record_samples = np.zeros((b, kept, self.samples_per_step, 3))
        self.record_commands = np.zeros((b, kept, 2, 3))
        self.record_true = np.zeros((b, kept, 2, 3))
        # The true plant's errors (the jets' table is per body only when the jets err).
        rows = self.table.n_actions if errors.jets else 0
        self.true_moment = np.zeros((b, rows, MAX_JETS_PER_CYCLE + 1, 3))
        self.true_force = np.zeros((b, rows, MAX_JETS_PER_CYCLE + 1, 3))
        self.gyro_matrix = np.broadcast_to(np.eye(3), (b, 3, 3)).copy()
        self.torque = np.zeros((b, 3))
        self.errors: list[EpisodeErrors | None] = [None] * b
        self._jet_positions = np.array([jet.position for jet in self.model.jets])
        self._jet_directions = np.array([jet.direction for jet in self.model.jets])

    # ------------------------------------------------------------------ reset
    def draw_plant(self, rng: np.random.Generator, plant=None) -> tuple[np.ndarray, np.ndarray]:
        """(inertia, c.m.) of a new episode's plant: ``plant`` if given ("nominal",
        "randomized" or a MassProperties), else the params' choice."""
        plant = self.params.plant if plant is None else plant
        if isinstance(plant, MassProperties):
            return plant.inertia, plant.com
        if plant == "nominal":
            return self.model.nominal.inertia, self.model.nominal.com
        if plant == "randomized":
            return self.distribution.sample_arrays(rng)
        raise ValueError(
            f"plant must be 'nominal', 'randomized' or a MassProperties, got {plant!r}"
        )

    def reset(
        self, index: Sequence[int], rngs: Sequence[np.random.Generator], plants=None
    ) -> StepOutput:
        """Start new episodes for the bodies ``index``, each drawing from its own ``rngs[i]``.

        Draw order per body (a seed reproduces it): the plant, then the gyro's first sample,
        then the gyro noise of the whole episode, then (only if any is on) the true plant's
        errors (`errors.draw_errors`).
        """
        index = np.asarray(index, dtype=np.int64)
        plants = [None] * index.size if plants is None else list(plants)
        mask = np.zeros(self.batch, dtype=bool)
        mask[index] = True
        initial = np.zeros((self.batch, 3))
        for i, b in enumerate(index):
            self.inertia[b], self.com[b] = self.draw_plant(rngs[i], plants[i])
            initial[b] = gyro_noise(rngs[i], (3,), self.gyro)
            self.noise[b] = gyro_noise(rngs[i], self.noise.shape[1:], self.gyro)
            if self.params.errors.any:
                initial[b] = self._apply_errors(b, rngs[i], initial[b])
        self.inertia_inv[index] = np.linalg.inv(self.inertia[index])
        self.theta_true[index, :6] = inertia_to_theta(self.inertia[index])
        if self.spec.estimate_com:
            self.theta_true[index, 6:] = self.com[index]
        self.estimator.reset(mask, initial)
        self.initial_sample[mask] = initial[mask]
        for array, value in (
            (self.sens_momentum, 0.0), (self.sens, 0.0), (self.fisher, 0.0), (self.crlb, np.inf),
        ):  # fmt: skip
            array[mask] = value
        for array, value in (
            (self.w_true, 0.0), (self.steps, 0), (self.jet_seconds, 0.0), (self.peak_rate, 0.0),
            (self.theta_hat, 0.0), (self.theta_sd, 0.0), (self.sv, 0.0), (self.status, 0.0),
            (self.cond, COND_CAP), (self.eps, 100.0),  # the zero estimate is 100 % off
        ):  # fmt: skip
            array[mask] = value
        self.score[mask] = self.consts[[K_LOG_COND_CAP, K_LOG_ERR_CAP, K_LOG_ERR_CAP]]
        self.rates_obs[mask] = initial[mask, None, :]
        obs = np.empty((index.size, self.obs_size), dtype=np.float32)
        _observe_kernel(
            index, self.consts, self.steps, self.jet_seconds, self.cond, self.theta_hat,
            self.theta_sd, self.theta_scale, self.rates_obs, obs,
        )  # fmt: skip
        self.fired[mask] = 0
        self.flags[mask] = False
        zeros = np.zeros(index.size)
        return StepOutput(obs, zeros, zeros.astype(bool), zeros.astype(bool))

    def _apply_errors(self, b: int, rng: np.random.Generator, initial: np.ndarray) -> np.ndarray:
        """Draw body ``b``'s errors into its true jets, gyro and torque; its first gyro
        sample (taken at rest, so only bias, noise and rounding) with them."""
        errors = draw_errors(self.params.errors, rng, self._jet_directions)
        self.errors[b] = errors
        if self.params.errors.jets:
            jet_moments, jet_forces = true_jet_vectors(
                self._jet_positions, self.model.thrust, errors
            )
            self.true_moment[b], self.true_force[b] = self.table.true_vectors(
                jet_moments, jet_forces
            )
        self.gyro_matrix[b] = errors.gyro_matrix
        self.torque[b] = errors.torque
        self.noise[b] += errors.gyro_bias
        return quantize(initial + errors.gyro_bias, errors.quantization)

    # ------------------------------------------------------------------ step
    def step(self, actions, hold: np.ndarray | None = None) -> StepOutput:
        """Advance all B bodies by one decision interval under ``actions`` (B,) or (B, 6).

        ``hold``: indices of bodies that keep their state (a NEXT_STEP autoreset's reset
        step); their outputs are then meaningless. The step's info is then `info` (batched)
        or `info_one` (one body).
        """
        rows = self.table.flat_index(actions)
        b = self.batch
        reward, obs = np.empty(b), np.empty((b, self.obs_size), dtype=np.float32)
        kernel = _step_parallel if b >= PARALLEL_MIN_BATCH else _step_serial
        args = self.kernel_args(rows, reward, obs)
        held = None
        if hold is not None and len(hold):
            # Every per-body array the kernel may write, saved for the held rows (the kernel
            # steps all B bodies; one that is held is simply put back afterwards).
            held = [(a, a[hold].copy()) for a in args if _per_body(a, b) and a is not obs]
        kernel(*args)
        self.flags[:, 3] = self.table.rule_dropped[rows]
        if held is not None:
            for array, saved in held:
                array[hold] = saved
        return StepOutput(obs, reward, self.flags[:, 0].copy(), self.flags[:, 1].copy())

    def kernel_args(self, rows: np.ndarray, reward: np.ndarray, obs: np.ndarray) -> tuple:
        """The step kernel's arguments: this batch's state, ``rows`` of the action table, and
        the outputs ``reward`` (B,) and ``obs`` (B, n_obs)."""
        est = self.estimator
        return (
            self.consts, rows, self.table.moment_origin, self.table.force, self.table.n_jets,
            self.table.requested_jets, self.noise, self.spec.free_idx, self.spec.known_idx,
            est.known_values, _CHI_EXPONENTS, _CHI_COEFFS, self.t_red, self.theta_scale,
            self.w_true, self.inertia, self.inertia_inv, self.com, self.theta_true, self.steps,
            self.jet_seconds, self.peak_rate, self.score, est.w_prev, est.lin, est.g_prev, est.q,
            est.r_aug, est.corr, est.n_rows, self.theta_hat, self.theta_sd, self.sv,
            self.status, self.rates_obs, self.eps, self.cond, reward, self.flags, self.fired, obs,
            self.samples, self.info_group, self.sens_momentum, self.sens, self.fisher, self.crlb,
            self.record_samples, self.record_commands, self.true_moment, self.true_force,
            self.gyro_matrix, self.torque, self.record_true,
        )  # fmt: skip

    def jets_allowed(self) -> np.ndarray:
        """Jets the remaining propellant allows for one interval (B,), 0-4."""
        left = np.maximum(self.params.jet_budget - self.jet_seconds, 0.0)
        allowed = np.floor(left / self.params.decision_interval + 1e-9)
        return np.minimum(allowed, MAX_JETS_PER_CYCLE).astype(np.int64)

    def action_masks(self) -> np.ndarray:
        """Valid actions given the propellant left: (B, 13) for discrete, (B, 18) for
        multidiscrete (per-axis masks concatenated, the form sb3_contrib.MaskablePPO takes)."""
        allowed = self.jets_allowed()
        if self.table.mode == "discrete":
            return self.table.requested_jets[None, :] <= allowed[:, None]
        ok = self._axis_jets[None, :] <= allowed[:, None]
        return np.stack([np.ones_like(ok), ok, ok], axis=-1).reshape(self.batch, 18)

    def rank_deficient(self) -> np.ndarray:
        """Phi's numerical rank is below the parameter count (B,)."""
        return self.sv[:, -1] <= self.spec.rank_tol * self.sv[:, 0]

    def info(self, index: np.ndarray) -> dict[str, np.ndarray]:
        """The last step's (or reset's) info of the bodies ``index``, batched (fresh arrays)."""
        flags = self.flags[index]
        info = {
            "eps_I": self.eps[index, 0],
            "cond": self.cond[index],
            "rank_deficient": self.rank_deficient()[index],
            "estimate": self.theta_hat[index],
            "estimate_sd": self.theta_sd[index],
            "true_theta": self.theta_true[index],
            "jet_seconds_used": self.jet_seconds[index],
            "jets_fired": self.fired[index],
            "firing_refused": flags[:, 2],
            "jet_select_dropped": flags[:, 3],
            "peak_rate_deg_s": self.peak_rate[index] * RAD_TO_DEG,
            "rate_limit_exceeded": flags[:, 0],
            "action_mask": self.action_masks()[index],
        }
        if self.spec.estimate_com:
            info["eps_R"] = self.eps[index, 1]
        if self.spec.compensate_bias:
            info["compensated"] = self.status[index, 1] > 0.5
            info["information_retained"] = self.status[index, 0]
        if self.params.information:
            info["crlb_I"] = self.crlb[index, 0]
            if self.spec.estimate_com:
                info["crlb_R"] = self.crlb[index, 1]
        return info

    def info_one(self, b: int) -> dict:
        """Body ``b``'s info as Python scalars and fresh arrays: the values of `info` for
        that body, built without batched arrays (the single env's hot path)."""
        flags, sv = self.flags[b], self.sv[b]
        left = max(self.params.jet_budget - float(self.jet_seconds[b]), 0.0)
        allowed = min(math.floor(left / self.params.decision_interval + 1e-9), MAX_JETS_PER_CYCLE)
        if self.table.mode == "discrete":
            mask = self.table.requested_jets <= allowed
        else:
            mask = np.repeat(self._axis_jets <= allowed, 3)
            mask[0::3] = True
        info = {
            "eps_I": float(self.eps[b, 0]),
            "cond": float(self.cond[b]),
            "rank_deficient": bool(sv[-1] <= self.spec.rank_tol * sv[0]),
            "estimate": self.theta_hat[b].copy(),
            "estimate_sd": self.theta_sd[b].copy(),
            "true_theta": self.theta_true[b].copy(),
            "jet_seconds_used": float(self.jet_seconds[b]),
            "jets_fired": int(self.fired[b]),
            "firing_refused": bool(flags[2]),
            "jet_select_dropped": bool(flags[3]),
            "peak_rate_deg_s": float(self.peak_rate[b]) * RAD_TO_DEG,
            "rate_limit_exceeded": bool(flags[0]),
            "action_mask": mask,
        }
        if self.spec.estimate_com:
            info["eps_R"] = float(self.eps[b, 1])
        if self.spec.compensate_bias:
            info["compensated"] = bool(self.status[b, 1] > 0.5)
            info["information_retained"] = float(self.status[b, 0])
        if self.params.information:
            info["crlb_I"] = float(self.crlb[b, 0])
            if self.spec.estimate_com:
                info["crlb_R"] = float(self.crlb[b, 1])
        return info

    def recording(self, b: int) -> EpisodeRecording:
        """Body ``b``'s episode so far: its gyro samples, commands and true plant (the
        params must keep the record)."""
        if not self.params.record:
            raise ValueError("this engine keeps no record of its episodes (params.record)")
        steps = int(self.steps[b])
        k = self.samples_per_step
        measured = np.concatenate(
            [self.initial_sample[b][None], self.record_samples[b, :steps].reshape(-1, 3)]
        )
        commands = np.repeat(self.record_commands[b, :steps], k, axis=0)  # per sample
        true = np.repeat(self.record_true[b, :steps], k, axis=0)
        return EpisodeRecording(
            measured=measured,
            moment_origin=commands[:, 0].copy(),
            force=commands[:, 1].copy(),
            inertia=self.inertia[b].copy(),
            com=self.com[b].copy(),
            dt=self.gyro.dt,
            noise_sd=self.gyro.noise_sd,
            n_substeps=self.params.n_substeps,
            estimate_com=self.spec.estimate_com,
            true_moment_origin=true[:, 0].copy(),
            true_force=true[:, 1].copy(),
            errors=self.errors[b],
        )
