"""The compiled step: one decision interval of every body of a batch, and the restart of a
body's episode.

A decision interval of one body is one pass of `step_body`, in phases: the jet selection
under the budget (`_select_jets`) and the moments it holds (`_held_moments`); the tracked
information (`_track_information`: the rates with their sensitivities, the Fisher
information and the running posterior); the motion and the gyro samples (`_fly_interval`:
RK4 over each gyro sample with the jets held, `dynamics.rk4_rates`); the estimator's rows
built (`lse.interval_rows`), folded in one block (`lse.householder_fold`) and solved
(`lse.solve_body`); the score, the reward and the observation (`_score_and_reward`). The
phases are inlined into one compiled function, so their numbers are those of one body of
code.

The kernels take the batch's `state.EngineState` (or its `state.KernelGroups`). Arrays are
indexed in place, never sliced into per-body views in the hot loops, so no array changes
hands (and no reference count is touched) per gyro sample. `step_serial` steps every body on
this thread; `step_parallel` hands chunks of bodies to all threads, each chunk stepped one
body after another by `step_chunk`.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit, prange

from massprops_env.core.engine.observation import observe_body
from massprops_env.core.engine.posterior import (
    IntervalBuffers,
    IntervalPlant,
    PosteriorStep,
    advance_posterior,
    body_posterior,
    posterior_work,
)
from massprops_env.core.engine.state import (
    FLAG_RATE_LIMIT,
    FLAG_REFUSED,
    FLAG_TIME_UP,
    GROUP_COM,
    GROUP_INERTIA,
    INERTIA_ENTRIES,
    N_GROUPS,
    RATES_LAST,
    RATES_MEAN,
    SCORE_BOUND,
    SCORE_COND,
    SCORE_ERROR,
    StepWork,
)
from massprops_env.core.estimation.lse import (
    COND_CAP,
    RowData,
    RowLayout,
    RowSettings,
    interval_rows,
)
from massprops_env.core.estimation.sqrt_information import (
    BodySolution,
    SolveSettings,
    householder_fold,
    solve_body,
)
from massprops_env.core.information.fisher import relative_bounds
from massprops_env.core.information.passes import integrate_with_sensitivities
from massprops_env.core.information.running_posterior import (
    PriorSettings,
    UnitTables,
    new_posterior_work,
    posterior_figures,
    restart_posterior,
)
from massprops_env.core.information.sums import add_gram
from massprops_env.core.physics.dynamics import (
    Held,
    Integration,
    RigidBody,
    VariationalState,
    matrix_entries,
    rk4_rates,
)
from massprops_env.core.physics.safer import MAX_JETS_PER_CYCLE

PARALLEL_STEP_MIN_BATCH = 16
"""`batch.EpisodeBatch` steps batches at least this large with `step_parallel` (its
default ``parallel_min_batch``), smaller ones with `step_serial`."""
CHUNKS_PER_THREAD = 4
"""`step_parallel`'s chunks of bodies per thread (a few, so that a thread that finishes
early takes another)."""


@njit(cache=True, inline="always")
def jets_allowed(budget, jet_seconds, interval):
    """Jets the remaining propellant allows for one interval, 0-4 (the one definition the
    kernel and the action masks share)."""
    left = max(budget - jet_seconds, 0.0)
    return min(int(np.floor(left / interval + 1e-9)), MAX_JETS_PER_CYCLE)


@njit(cache=True)
def jets_allowed_of(state, index):
    """`jets_allowed` of the `state.EngineState` ``state``'s bodies ``index`` (n,)."""
    consts, jet_seconds = state.groups.consts, state.groups.body.jet_seconds
    out = np.empty(index.shape[0], dtype=np.int64)
    for i in range(index.shape[0]):
        out[i] = jets_allowed(consts.jet_budget, jet_seconds[index[i]], consts.interval)
    return out


@njit(cache=True, inline="always")
def _clipped_log(consts, value):
    """log10 ``value`` clipped to [error floor, error cap]."""
    return min(max(np.log10(max(value, 1e-300)), consts.log_error_floor), consts.log_error_cap)


@njit(cache=True, inline="always")
def _clipped_log_mean(consts, first, second):
    """Mean over the estimated groups of log10 value clipped to [error floor, error cap]."""
    acc = _clipped_log(consts, first)
    if consts.estimate_com:
        acc += _clipped_log(consts, second)
        return acc / 2
    return acc / 1


@njit(cache=True, inline="always")
def _posterior_score(consts, figures):
    """Mean of log10 posterior_I, posterior_shape (and posterior_R with the c.m.), each
    clipped to [error floor, error cap] (the "posterior" reward's e)."""
    acc = _clipped_log(consts, figures[0])
    acc += _clipped_log(consts, figures[1])
    if consts.estimate_com:
        acc += _clipped_log(consts, figures[2])
        return acc / 3
    return acc / 2


@njit(cache=True, inline="always")
def _score_body(b, consts, estimates, score):
    """[capped log10 cond, clipped log10 eps] of body ``b`` into score[b, :2]."""
    sv = estimates.sv
    if sv[b, sv.shape[1] - 1] <= consts.rank_tol * sv[b, 0]:
        score[b, SCORE_COND] = consts.log_cond_cap
        score[b, SCORE_ERROR] = consts.log_error_cap
        return
    score[b, SCORE_COND] = min(np.log10(estimates.cond[b]), consts.log_cond_cap)
    score[b, SCORE_ERROR] = _clipped_log_mean(
        consts, estimates.eps[b, GROUP_INERTIA], estimates.eps[b, GROUP_COM]
    )


@njit(cache=True, inline="always")
def _moment_about(m_origin, force, com):
    """M_origin - R x F: the moment about the c.m. R of jets with these (N m, N, m), each a
    3-tuple."""
    return (
        m_origin[0] - (com[1] * force[2] - com[2] * force[1]),
        m_origin[1] - (com[2] * force[0] - com[0] * force[2]),
        m_origin[2] - (com[0] * force[1] - com[1] * force[0]),
    )


@njit(cache=True, inline="always")
def _triple(array, i, j):
    """array[i, j, :3] as a tuple (no view)."""
    return array[i, j, 0], array[i, j, 1], array[i, j, 2]


@njit(cache=True, inline="always")
def _quadruple_triple(array, b, i, j):
    """array[b, i, j, :3] as a tuple (no view)."""
    return array[b, i, j, 0], array[b, i, j, 1], array[b, i, j, 2]


class IntervalJets(NamedTuple):
    """The jets of one body's interval: the jets the budget allows (0-4), the jets fired,
    the nominal jets' moment about the origin (N m) and force (N), and the true jets' (each
    a 3-tuple; the nominal ones without jet errors)."""

    allowed: int
    fired: int
    m_origin: tuple
    force: tuple
    m_true: tuple
    f_true: tuple


@njit(cache=True, inline="always")
def _select_jets(b, row, groups):
    """Jet selection under the budget: what action row ``row`` asks for, as far as body
    ``b``'s propellant allows (`IntervalJets`)."""
    consts, tables, truth = groups.consts, groups.tables, groups.truth
    allowed = jets_allowed(consts.jet_budget, groups.body.jet_seconds[b], consts.interval)
    fired = tables.n_jets[row, allowed]
    m_origin = _triple(tables.moment_origin, row, allowed)
    force = _triple(tables.force, row, allowed)
    m_true, f_true = m_origin, force
    if consts.jet_errors:
        m_true = _quadruple_triple(truth.true_moment, b, row, allowed)
        f_true = _quadruple_triple(truth.true_force, b, row, allowed)
    return IntervalJets(allowed, fired, m_origin, force, m_true, f_true)


@njit(cache=True, inline="always")
def _held_moments(b, groups, jets):
    """(the moment the estimator's model takes, the moment the dynamics take), N m.

    The dynamics take the moment about the c.m., sum (r_i - R) x F_i = M_origin - R x F, of
    the true jets plus any disturbance; the estimator the nominal moment its model needs
    (about the c.m. if known, else about the origin)."""
    consts, body, truth = groups.consts, groups.body, groups.truth
    estimate_com = consts.estimate_com
    com = (body.com[b, 0], body.com[b, 1], body.com[b, 2])
    jets_cm = _moment_about(jets.m_true, jets.f_true, com)
    moment_est = jets.m_origin if estimate_com else jets_cm
    if consts.jet_errors and not estimate_com:
        moment_est = _moment_about(jets.m_origin, jets.force, com)
    moment_cm = jets_cm
    if consts.torque:
        moment_cm = (
            jets_cm[0] + truth.torque[b, 0],
            jets_cm[1] + truth.torque[b, 1],
            jets_cm[2] + truth.torque[b, 2],
        )
    return moment_est, moment_cm


@njit(cache=True)
def _posterior_interval(b, set_index, groups, moment, force, work):
    """Body ``b``'s interval with the posterior followed, under the true ``moment`` about the
    c.m. (torque included) and ``force`` (3,): `posterior.advance_posterior` on the true
    plant, jet set ``set_index`` (-1 coast) fired, and the Fisher information of the
    parameters' columns (the Cramér–Rao bounds', as without the posterior)."""
    consts, body, information = groups.consts, groups.body, groups.information
    rows = work.rows_block
    advance_posterior(
        body.w[b],
        information,
        b,
        set_index,
        IntervalPlant(body.inertia[b], body.inertia_inv[b], groups.truth.gyro_matrix[b]),
        Held(moment, force, np.eye(3)),
        IntervalBuffers(work.rates, rows, np.empty((4, 3, information.sens_momentum.shape[2] + 3))),
        PosteriorStep(
            Integration(consts.dt, consts.n_substeps),
            3 if consts.estimate_com else 0,
            work.units,
            work.prior,
            work.posterior,
            1.0,
        ),
    )
    n_theta = information.fisher.shape[1]
    add_gram(rows[:n_theta], rows.shape[1], information.fisher[b])


@njit(cache=True, inline="always")
def _track_information(b, row, groups, jets, moment_cm, work):
    """The interval's true rates with their sensitivities, in one call, into ``work.rates``,
    and the Fisher information (and, if followed, the running posterior) of body ``b``."""
    consts, body, information = groups.consts, groups.body, groups.information
    moment_cm_array = np.empty(3)
    f_true_array = np.empty(3)
    for c in range(3):
        moment_cm_array[c] = moment_cm[c]
        f_true_array[c] = jets.f_true[c]
    if consts.posterior:
        set_index = groups.tables.slot_set[row, jets.allowed]
        _posterior_interval(b, set_index, groups, moment_cm_array, f_true_array, work)
        return
    integrate_with_sensitivities(
        VariationalState(body.w[b], information.sens_momentum[b]),
        RigidBody(body.inertia[b], body.inertia_inv[b]),
        moment_cm_array,
        f_true_array,
        Integration(consts.dt, consts.n_substeps),
        3 if consts.estimate_com else 0,
        work.rates,
        work.rows_block,
    )
    add_gram(work.rows_block, 3 * body.noise.shape[2], information.fisher[b])


@njit(cache=True, inline="always")
def _fly_interval(b, groups, moment_cm, work):
    """The interval's motion and gyro samples (into ``out.samples[b]``) of body ``b`` under
    ``moment_cm``: (peak |w|, the mean sample, the rates at its end), rad/s. The true plant's
    gyro senses G w (with ``consts.gyro_axes``), rounded to ``consts.quantization``; with
    the information tracked the rates are those `_track_information` integrated."""
    consts, body = groups.consts, groups.body
    samples = body.noise.shape[2]
    noise = body.noise[b, min(body.steps[b], body.noise.shape[1] - 1)]  # this interval's
    interval_samples = groups.out.samples[b]
    gyro_matrix = groups.truth.gyro_matrix[b]
    dt, n_substeps, rates = consts.dt, consts.n_substeps, work.rates
    w0, w1, w2 = body.w[b, 0], body.w[b, 1], body.w[b, 2]
    peak = 0.0
    mean0, mean1, mean2 = 0.0, 0.0, 0.0
    tracked, quantization, gyro_axes = consts.information, consts.quantization, consts.gyro_axes
    inertia_t, inertia_inv_t = matrix_entries(body.inertia[b]), matrix_entries(body.inertia_inv[b])
    for k in range(samples):
        if tracked:
            w0, w1, w2 = rates[k, 0], rates[k, 1], rates[k, 2]
        else:
            w0, w1, w2 = rk4_rates(
                (w0, w1, w2), inertia_t, inertia_inv_t, moment_cm, dt, n_substeps
            )
        peak = max(peak, np.sqrt(w0**2 + w1**2 + w2**2))
        for c in range(3):
            if gyro_axes:
                sensed = gyro_matrix[c, 0] * w0 + gyro_matrix[c, 1] * w1
                value = sensed + gyro_matrix[c, 2] * w2 + noise[k, c]
            else:
                true_c = w0 if c == 0 else (w1 if c == 1 else w2)
                value = true_c + noise[k, c]
            if quantization > 0:
                value = quantization * np.floor(value / quantization + 0.5)
            interval_samples[k, c] = value
        mean0 += interval_samples[k, 0] / samples
        mean1 += interval_samples[k, 1] / samples
        mean2 += interval_samples[k, 2] / samples
    return peak, (mean0, mean1, mean2), (w0, w1, w2)


@njit(cache=True, inline="always")
def _build_rows(b, groups, moment_est, force, work):
    """The estimator's rows of body ``b``'s interval into ``work.block``, with the commands
    ``moment_est`` and ``force`` held over every sample."""
    moments, forces = work.moments, work.forces
    for k in range(moments.shape[0]):
        for c in range(3):
            moments[k, c] = moment_est[c]
            forces[k, c] = force[c]
    interval_rows(
        RowData(groups.out.samples[b], moments, forces, work.window),
        work.rows,
        work.layout,
        groups.estimator,
        b,
        work.no_rows,
        work.block,
    )


@njit(cache=True, inline="always")
def _record_interval(b, step, groups, jets):
    """Body ``b``'s interval ``step`` into the record: its gyro samples, the nominal commands
    and the true jets'."""
    record, interval_samples = groups.record, groups.out.samples[b]
    for k in range(interval_samples.shape[0]):
        for c in range(3):
            record.samples[b, step, k, c] = interval_samples[k, c]
    for c in range(3):
        record.commands[b, step, 0, c] = jets.m_origin[c]
        record.commands[b, step, 1, c] = jets.force[c]
        record.true_commands[b, step, 0, c] = jets.m_true[c]
        record.true_commands[b, step, 1, c] = jets.f_true[c]


@njit(cache=True, inline="always")
def _solve(b, groups, work):
    """Fold body ``b``'s interval rows (one block), solve, and the estimate's errors eps
    [inertia, c.m.], percent."""
    estimator, estimates = groups.estimator, groups.estimates
    samples = work.block.shape[1]
    householder_fold(estimator.r_aug[b], work.block, samples)
    estimator.n_rows[b] += samples
    estimates.cond[b] = solve_body(
        estimator.r_aug[b],
        estimator.n_rows[b],
        estimator.corr[b],
        groups.tables.reduction,
        work.solve,
        BodySolution(
            estimates.theta_hat[b], estimates.theta_sd[b], estimates.sv[b], estimates.status[b]
        ),
    )
    theta, theta_true = estimates.theta_hat, groups.body.theta_true
    n_params = theta_true.shape[1]
    for part in range(N_GROUPS):
        lo, hi = (0, INERTIA_ENTRIES) if part == GROUP_INERTIA else (INERTIA_ENTRIES, n_params)
        num, den = 0.0, 0.0
        for i in range(lo, hi):
            num += (theta[b, i] - theta_true[b, i]) ** 2
            den += theta_true[b, i] ** 2
        estimates.eps[b, part] = 100.0 * np.sqrt(num / den) if den > 0.0 else 0.0


@njit(cache=True, inline="always")
def _end_interval(b, groups, peak, mean, fired):
    """Body ``b``'s observed rates, steps, propellant and peak rate after the interval."""
    body, interval_samples = groups.body, groups.out.samples[b]
    last = interval_samples.shape[0] - 1
    for c in range(3):
        body.rates_obs[b, RATES_LAST, c] = interval_samples[last, c]
    body.rates_obs[b, RATES_MEAN, 0] = mean[0]
    body.rates_obs[b, RATES_MEAN, 1] = mean[1]
    body.rates_obs[b, RATES_MEAN, 2] = mean[2]
    body.steps[b] += 1
    body.jet_seconds[b] += fired * groups.consts.interval
    body.peak_rate[b] = max(body.peak_rate[b], peak)


@njit(cache=True, inline="always")
def _score_bound(b, groups, work):
    """Body ``b``'s Cramér–Rao bounds (and, if followed, its posterior bounds) of the data
    so far, and the score of the rewarded one."""
    consts, tables, information = groups.consts, groups.tables, groups.information
    theta_true = groups.body.theta_true
    norms = np.zeros(2)
    for i in range(theta_true.shape[1]):
        norms[tables.info_group[i]] += theta_true[b, i] * theta_true[b, i]
    norms[0], norms[1] = np.sqrt(norms[0]), np.sqrt(norms[1])
    crlb = information.crlb
    relative_bounds(
        information.fisher[b], tables.theta_scale, tables.info_group, consts.gyro_sd, norms, crlb[b]
    )
    if consts.posterior:
        posterior_figures(
            body_posterior(information, b),
            theta_true[b],
            groups.body.inertia_inv[b],
            work.units,
            work.prior,
            work.posterior,
        )
    score = groups.body.score
    if consts.reward_posterior:
        score[b, SCORE_BOUND] = _posterior_score(consts, information.posterior[b])
    else:
        score[b, SCORE_BOUND] = _clipped_log_mean(
            consts, crlb[b, GROUP_INERTIA], crlb[b, GROUP_COM]
        )


@njit(cache=True, inline="always")
def _score_and_reward(b, row, groups, work, fired, peak):
    """Body ``b``'s score, reward, end flags and observation after the interval (the reward
    is the decrease of the rewarded scores minus the costs)."""
    consts, body, out = groups.consts, groups.body, groups.out
    score = body.score
    previous0, previous1 = score[b, SCORE_COND], score[b, SCORE_ERROR]
    previous2 = score[b, SCORE_BOUND]
    _score_body(b, consts, groups.estimates, score)
    if consts.information:
        _score_bound(b, groups, work)
    violated = peak > consts.rate_limit
    if consts.reward_information or consts.reward_posterior:
        progress = consts.error_weight * (previous2 - score[b, SCORE_BOUND])
    else:
        progress = consts.cond_weight * (previous0 - score[b, SCORE_COND]) + consts.error_weight * (
            previous1 - score[b, SCORE_ERROR]
        )
    out.reward[b] = (
        progress
        - consts.propellant_cost * fired * consts.interval
        - (consts.rate_limit_penalty if violated else 0.0)
    )
    out.flags[b, FLAG_RATE_LIMIT] = violated
    out.flags[b, FLAG_TIME_UP] = body.steps[b] >= consts.max_steps and not violated
    out.flags[b, FLAG_REFUSED] = fired < groups.tables.requested[row]
    out.fired[b] = fired
    observe_body(b, consts, groups.tables, body, groups.estimates, out.obs[b])


@njit(cache=True, inline="always")
def step_body(b, row, groups, work):
    """One decision interval of body ``b`` under action row ``row`` (``groups`` the batch's
    `state.KernelGroups`, ``work`` the chunk's `state.StepWork`).

    The true plant's errors (flags in ``consts``): its jets' table drives the dynamics while
    the estimator gets the nominal commands (the record's ``true_commands`` receive the true
    ones), the constant disturbance torque joins the jets' moment about the c.m., and the
    gyro senses G w, rounded to ``consts.quantization``.
    """
    tracked = groups.consts.information
    step = groups.body.steps[b]
    jets = _select_jets(b, row, groups)
    moment_est, moment_cm = _held_moments(b, groups, jets)
    if tracked:
        _track_information(b, row, groups, jets, moment_cm, work)
    peak, mean, w_end = _fly_interval(b, groups, moment_cm, work)
    _build_rows(b, groups, moment_est, jets.force, work)
    if not tracked:
        groups.body.w[b, 0], groups.body.w[b, 1], groups.body.w[b, 2] = w_end
    if groups.record.samples.shape[1] > 0:
        _record_interval(b, step, groups, jets)
    _solve(b, groups, work)
    _end_interval(b, groups, peak, mean, jets.fired)
    _score_and_reward(b, row, groups, work, jets.fired, peak)


@njit(cache=True, inline="always")
def step_work(groups):
    """The `state.StepWork` of a chunk of the batch's bodies (its buffers sized by
    ``groups``)."""
    consts, tables, information = groups.consts, groups.tables, groups.information
    n_red = groups.estimator.r_aug.shape[1]
    n_lin = groups.estimator.lin.shape[1]
    samples = groups.body.noise.shape[2]
    n = information.sens_momentum.shape[2]
    n_theta = information.fisher.shape[1]
    n_slots = information.slot_state.shape[1]
    if consts.posterior:
        posterior = posterior_work(n_theta, samples, n_slots)
    else:
        posterior = new_posterior_work(0, samples, n_slots, 0)
    return StepWork(
        RowSettings(consts.dt, consts.estimate_com, consts.compensate, consts.noise_var),
        SolveSettings(consts.compensate, consts.rank_tol, consts.trust_threshold, COND_CAP),
        RowLayout(tables.free_idx, tables.known_idx, tables.chi_exponents, tables.chi_coefficients),
        np.empty((samples, 3)), np.empty((samples, 3)), np.ones(samples, dtype=np.bool_),
        np.empty((0, tables.chi_coefficients.shape[0] + n_lin)), np.empty((n_red, samples)),
        np.empty((samples, 3)), np.empty((n, 3 * samples)),
        PriorSettings(
            consts.prior_gyro_scale, consts.prior_gyro_misalignment, consts.prior_bias,
            consts.prior_torque, consts.prior_jet_free, consts.gyro_sd**2,
            3 if consts.estimate_com else 0,
        ),
        UnitTables(tables.set_units, tables.unit_jet_count, tables.unit_rank),
        posterior,
    )  # fmt: skip


@njit(cache=True)
def step_chunk(lo, hi, rows, groups):
    """Step bodies lo..hi-1 of the `state.KernelGroups` ``groups`` under their action rows
    ``rows[lo:hi]`` (one compiled function per chunk: the groups change hands once per
    chunk)."""
    work = step_work(groups)
    for b in range(lo, hi):
        step_body(b, rows[b], groups, work)


@njit(cache=True)
def _step_chunk_of(lo, hi, rows, state):
    """`step_chunk` of the `state.EngineState` ``state``'s groups (what a parallel loop can
    call: it takes the struct, not the nested groups)."""
    step_chunk(lo, hi, rows, state.groups)


@njit(cache=True)
def step_serial(state, rows):
    """Step every body of the `state.EngineState` ``state`` under action rows ``rows`` (B,),
    on this thread."""
    step_chunk(0, rows.shape[0], rows, state.groups)


@njit(cache=True, parallel=True)
def step_parallel(state, rows, chunks):
    """Step every body of ``state`` under ``rows`` in ``chunks`` chunks on all threads. The
    loop body only calls a function: numba's parallel loops do not keep stores made in
    their own body into arrays reached through a tuple."""
    n = rows.shape[0]
    for c in prange(chunks):
        _step_chunk_of(c * n // chunks, (c + 1) * n // chunks, rows, state)


@njit(cache=True)
def restart_body(b, initial, groups, obs):
    """Start body ``b``'s episode over at rest, its first gyro sample ``initial`` (3,) rad/s,
    keeping its plant and noise (drawn by the caller), and write its first observation into
    ``obs`` (n_obs,). The one reset of the state: `batch.EpisodeBatch.reset` and the
    benchmark's compiled floor loop both call it."""
    consts, body, estimator = groups.consts, groups.body, groups.estimator
    estimates, information = groups.estimates, groups.information
    for c in range(3):
        body.w[b, c] = 0.0
        estimator.w_prev[b, c] = initial[c]
        body.rates_obs[b, RATES_LAST, c] = initial[c]
        body.rates_obs[b, RATES_MEAN, c] = initial[c]
    body.steps[b], body.jet_seconds[b], body.peak_rate[b] = 0, 0.0, 0.0
    body.score[b, SCORE_COND] = consts.log_cond_cap
    body.score[b, SCORE_ERROR] = consts.log_error_cap
    body.score[b, SCORE_BOUND] = consts.log_error_cap
    estimator.lin[b, :] = 0.0
    estimator.g_prev[b, :, :] = 0.0
    estimator.q[b, :, :] = 0.0
    estimator.r_aug[b, :, :] = 0.0
    estimator.corr[b, :, :] = 0.0
    estimator.n_rows[b] = 0
    estimates.theta_hat[b, :] = 0.0
    estimates.theta_sd[b, :] = 0.0
    estimates.sv[b, :] = 0.0
    estimates.status[b, :] = 0.0
    estimates.cond[b] = COND_CAP
    estimates.eps[b, :] = 100.0  # the zero estimate is 100 % off
    information.sens_momentum[b, :, :] = 0.0
    information.sens[b, :, :] = 0.0
    information.fisher[b, :, :] = 0.0
    information.crlb[b, :] = np.inf
    if consts.posterior:
        restart_posterior(body_posterior(information, b), consts.prior_torque > 0.0)
    observe_body(b, consts, groups.tables, body, estimates, obs)


@njit(cache=True)
def restart_bodies(state, index, initial, obs):
    """`restart_body` of the `state.EngineState` ``state``'s bodies ``index`` (n,), with
    their first samples ``initial`` (n, 3) and observations ``obs`` (n, n_obs)."""
    for i in range(index.shape[0]):
        restart_body(index[i], initial[i], state.groups, obs[i])
