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

The kernels take the batch's `state.EngineState` (or its `state.KernelGroups`). `step_body`
reads the groups out of `state.KernelGroups` once and hands each phase only the arrays (and
the small groups) it uses: a group read out of a tuple, or handed to an inline phase, costs a
reference count per array inside it. Arrays are indexed in place, never sliced into per-body
views in the hot loops, so no array changes hands (and no reference count is touched) per
gyro sample. `step_serial` steps every body on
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
def _score_body(b, consts, sv, cond, eps, score):
    """[capped log10 cond, clipped log10 eps] of body ``b`` into score[b, :2], from its
    singular values ``sv`` (B, p), cond(Phi) ``cond`` (B,) and errors ``eps`` (B, 2)."""
    if sv[b, sv.shape[1] - 1] <= consts.rank_tol * sv[b, 0]:
        score[b, SCORE_COND] = consts.log_cond_cap
        score[b, SCORE_ERROR] = consts.log_error_cap
        return
    score[b, SCORE_COND] = min(np.log10(cond[b]), consts.log_cond_cap)
    score[b, SCORE_ERROR] = _clipped_log_mean(consts, eps[b, GROUP_INERTIA], eps[b, GROUP_COM])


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
def _select_jets(b, row, consts, jet_seconds, n_jets, moment_origin, force, truth):
    """Jet selection under the budget: what action row ``row`` asks for, as far as body
    ``b``'s propellant (``jet_seconds`` used) allows (`IntervalJets`), from the nominal jets'
    table (`state.StepTables`' ``n_jets``, ``moment_origin``, ``force``) and the true one
    (``truth``)."""
    allowed = jets_allowed(consts.jet_budget, jet_seconds[b], consts.interval)
    fired = n_jets[row, allowed]
    m_origin = _triple(moment_origin, row, allowed)
    f_origin = _triple(force, row, allowed)
    m_true, f_true = m_origin, f_origin
    if consts.jet_errors:
        m_true = _quadruple_triple(truth.true_moment, b, row, allowed)
        f_true = _quadruple_triple(truth.true_force, b, row, allowed)
    return IntervalJets(allowed, fired, m_origin, f_origin, m_true, f_true)


@njit(cache=True, inline="always")
def _held_moments(b, consts, com, torque, jets):
    """(the moment the estimator's model takes, the moment the dynamics take), N m, of body
    ``b`` with its true c.m. ``com`` (B, 3) and disturbance ``torque`` (B, 3).

    The dynamics take the moment about the c.m., sum (r_i - R) x F_i = M_origin - R x F, of
    the true jets plus any disturbance; the estimator the nominal moment its model needs
    (about the c.m. if known, else about the origin)."""
    estimate_com = consts.estimate_com
    com_b = (com[b, 0], com[b, 1], com[b, 2])
    jets_cm = _moment_about(jets.m_true, jets.f_true, com_b)
    moment_est = jets.m_origin if estimate_com else jets_cm
    if consts.jet_errors and not estimate_com:
        moment_est = _moment_about(jets.m_origin, jets.force, com_b)
    moment_cm = jets_cm
    if consts.torque:
        moment_cm = (
            jets_cm[0] + torque[b, 0],
            jets_cm[1] + torque[b, 1],
            jets_cm[2] + torque[b, 2],
        )
    return moment_est, moment_cm


@njit(cache=True)
def _posterior_interval(b, set_index, consts, w, plant, held, information, work):
    """Body ``b``'s interval (rates ``w`` (3,), in place) with the posterior followed, under
    the `dynamics.Held` true jets ``held`` (the moment about the c.m., torque included):
    `posterior.advance_posterior` on the true `posterior.IntervalPlant` ``plant``, jet set
    ``set_index`` (-1 coast) fired, and the Fisher information of the parameters' columns
    (the Cramér–Rao bounds', as without the posterior)."""
    rows = work.rows_block
    advance_posterior(
        w,
        information,
        b,
        set_index,
        plant,
        held,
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
def _track_information(b, consts, set_index, w, plant, held, information, work):
    """The interval's true rates with their sensitivities, in one call, into ``work.rates``,
    and the Fisher information (and, if followed, the running posterior, jet set
    ``set_index`` fired) of body ``b`` (rates ``w`` (3,), in place) on the
    `posterior.IntervalPlant` ``plant`` under ``held`` (the true moment about the c.m. and
    the true force, N m and N, 3-tuples)."""
    moment_cm, f_true = held
    moment_cm_array = np.empty(3)
    f_true_array = np.empty(3)
    for c in range(3):
        moment_cm_array[c] = moment_cm[c]
        f_true_array[c] = f_true[c]
    if consts.posterior:
        true_jets = Held(moment_cm_array, f_true_array, np.eye(3))
        _posterior_interval(b, set_index, consts, w, plant, true_jets, information, work)
        return
    rows_block = work.rows_block
    integrate_with_sensitivities(
        VariationalState(w, information.sens_momentum[b]),
        RigidBody(plant.inertia, plant.inertia_inv),
        moment_cm_array,
        f_true_array,
        Integration(consts.dt, consts.n_substeps),
        3 if consts.estimate_com else 0,
        work.rates,
        rows_block,
    )
    add_gram(rows_block, 3 * work.rates.shape[0], information.fisher[b])


@njit(cache=True, inline="always")
def _fly_interval(consts, noise, w, plant, moment_cm, interval_samples, rates):
    """The interval's motion and gyro samples (into ``interval_samples`` (K, 3)) of a body
    with rates ``w`` (3,) and the interval's gyro noise ``noise`` (K, 3), on the
    `posterior.IntervalPlant` ``plant`` under ``moment_cm``: (peak |w|, the mean sample, the
    rates at its end), rad/s. The true plant's gyro senses G w (with ``consts.gyro_axes``),
    rounded to ``consts.quantization``; with the information tracked the rates are those
    `_track_information` integrated into ``rates``."""
    samples = noise.shape[0]
    gyro_matrix = plant.gyro_matrix
    dt, n_substeps = consts.dt, consts.n_substeps
    w0, w1, w2 = w[0], w[1], w[2]
    peak = 0.0
    mean0, mean1, mean2 = 0.0, 0.0, 0.0
    tracked, quantization, gyro_axes = consts.information, consts.quantization, consts.gyro_axes
    inertia_t, inertia_inv_t = matrix_entries(plant.inertia), matrix_entries(plant.inertia_inv)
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
def _build_rows(b, estimator, data, commands, settings, layout, no_rows, block):
    """The estimator's rows of body ``b``'s interval into ``block``: `lse.interval_rows` of
    the `lse.RowData` ``data`` (its gyro samples; its moment and force buffers filled here
    with the ``commands`` (moment, force) held over every sample)."""
    moment_est, force = commands
    moments, forces = data.moment, data.force
    for k in range(moments.shape[0]):
        for c in range(3):
            moments[k, c] = moment_est[c]
            forces[k, c] = force[c]
    interval_rows(data, settings, layout, estimator, b, no_rows, block)


@njit(cache=True, inline="always")
def _record_interval(b, step, record, interval_samples, jets):
    """Body ``b``'s interval ``step`` into the `state.RecordState` ``record``: its gyro
    samples ``interval_samples`` (K, 3), the nominal commands and the true jets'."""
    samples, commands, true_commands = record.samples, record.commands, record.true_commands
    for k in range(interval_samples.shape[0]):
        for c in range(3):
            samples[b, step, k, c] = interval_samples[k, c]
    for c in range(3):
        commands[b, step, 0, c] = jets.m_origin[c]
        commands[b, step, 1, c] = jets.force[c]
        true_commands[b, step, 0, c] = jets.m_true[c]
        true_commands[b, step, 1, c] = jets.f_true[c]


@njit(cache=True, inline="always")
def _solve(b, estimator, reduction, block, settings, solution):
    """Fold body ``b``'s interval rows ``block`` (one block) into its factor and solve (the
    `sqrt_information.BodySolution` into ``solution``); returns cond(Phi)."""
    samples = block.shape[1]
    r_aug, n_rows = estimator.r_aug[b], estimator.n_rows
    householder_fold(r_aug, block, samples)
    n_rows[b] += samples
    return solve_body(r_aug, n_rows[b], estimator.corr[b], reduction, settings, solution)


@njit(cache=True, inline="always")
def _estimate_errors(b, theta, theta_true, eps):
    """Body ``b``'s estimate errors eps [inertia, c.m.], percent, into ``eps`` (B, 2), of the
    estimates ``theta`` and true parameters ``theta_true`` (B, P)."""
    n_params = theta_true.shape[1]
    for part in range(N_GROUPS):
        lo, hi = (0, INERTIA_ENTRIES) if part == GROUP_INERTIA else (INERTIA_ENTRIES, n_params)
        num, den = 0.0, 0.0
        for i in range(lo, hi):
            num += (theta[b, i] - theta_true[b, i]) ** 2
            den += theta_true[b, i] ** 2
        eps[b, part] = 100.0 * np.sqrt(num / den) if den > 0.0 else 0.0


@njit(cache=True, inline="always")
def _end_interval(b, consts, body, interval_samples, peak, mean, fired):
    """Body ``b``'s observed rates, steps, propellant and peak rate after the interval (the
    `state.BodyState` ``body``; the interval's gyro samples ``interval_samples`` (K, 3))."""
    rates_obs, steps, jet_seconds, peak_rate = (
        body.rates_obs, body.steps, body.jet_seconds, body.peak_rate
    )  # fmt: skip
    last = interval_samples.shape[0] - 1
    for c in range(3):
        rates_obs[b, RATES_LAST, c] = interval_samples[last, c]
    rates_obs[b, RATES_MEAN, 0] = mean[0]
    rates_obs[b, RATES_MEAN, 1] = mean[1]
    rates_obs[b, RATES_MEAN, 2] = mean[2]
    steps[b] += 1
    jet_seconds[b] += fired * consts.interval
    peak_rate[b] = max(peak_rate[b], peak)


@njit(cache=True, inline="always")
def _score_bound(b, consts, theta_true, inertia_inv, tables, information, work):
    """Body ``b``'s Cramér–Rao bounds (and, if followed, its posterior bounds) of the data
    so far, and the score of the rewarded one (returned), of its true parameters
    ``theta_true`` and inverse inertia ``inertia_inv`` (B, P and B, 3, 3)."""
    info_group = tables.info_group
    norms = np.zeros(2)
    for i in range(theta_true.shape[1]):
        norms[info_group[i]] += theta_true[b, i] * theta_true[b, i]
    norms[0], norms[1] = np.sqrt(norms[0]), np.sqrt(norms[1])
    crlb = information.crlb
    relative_bounds(
        information.fisher[b], tables.theta_scale, info_group, consts.gyro_sd, norms, crlb[b]
    )
    if consts.posterior:
        posterior_figures(
            body_posterior(information, b),
            theta_true[b],
            inertia_inv[b],
            work.units,
            work.prior,
            work.posterior,
        )
    if consts.reward_posterior:
        return _posterior_score(consts, information.posterior[b])
    return _clipped_log_mean(consts, crlb[b, GROUP_INERTIA], crlb[b, GROUP_COM])


@njit(cache=True, inline="always")
def _score_and_reward(b, consts, score, estimates, bound, outcome, steps, out):
    """Body ``b``'s score (``bound``: the rewarded bound's, if tracked), reward and end flags
    after the interval (the reward is the decrease of the rewarded scores minus the costs);
    ``outcome`` is (jets fired, peak |w| rad/s, fewer jets fired than asked for)."""
    fired, peak, refused = outcome
    previous0, previous1 = score[b, SCORE_COND], score[b, SCORE_ERROR]
    previous2 = score[b, SCORE_BOUND]
    _score_body(b, consts, estimates.sv, estimates.cond, estimates.eps, score)
    if consts.information:
        score[b, SCORE_BOUND] = bound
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
    flags = out.flags
    flags[b, FLAG_RATE_LIMIT] = violated
    flags[b, FLAG_TIME_UP] = steps[b] >= consts.max_steps and not violated
    flags[b, FLAG_REFUSED] = refused
    out.fired[b] = fired


@njit(cache=True, inline="always")
def step_body(b, row, groups, work):
    """One decision interval of body ``b`` under action row ``row`` (``groups`` the batch's
    `state.KernelGroups`, ``work`` the chunk's `state.StepWork`).

    The true plant's errors (flags in ``consts``): its jets' table drives the dynamics while
    the estimator gets the nominal commands (the record's ``true_commands`` receive the true
    ones), the constant disturbance torque joins the jets' moment about the c.m., and the
    gyro senses G w, rounded to ``consts.quantization``.
    """
    # The groups are read out once and the phases take the arrays they use (see the module
    # docstring).
    consts, tables, body, estimator, estimates, information, truth, record, out = groups
    tracked, step, interval_samples = consts.information, body.steps[b], out.samples[b]
    jets = _select_jets(
        b, row, consts, body.jet_seconds, tables.n_jets, tables.moment_origin, tables.force, truth
    )
    moment_est, moment_cm = _held_moments(b, consts, body.com, truth.torque, jets)
    w, plant = body.w[b], IntervalPlant(body.inertia[b], body.inertia_inv[b], truth.gyro_matrix[b])
    if tracked:
        set_index = tables.slot_set[row, jets.allowed] if consts.posterior else -1
        held = (moment_cm, jets.f_true)
        _track_information(b, consts, set_index, w, plant, held, information, work)
    noise = body.noise[b, min(step, body.noise.shape[1] - 1)]  # this interval's
    peak, mean, w_end = _fly_interval(
        consts, noise, w, plant, moment_cm, interval_samples, work.rates
    )
    block, commands = work.block, (moment_est, jets.force)
    data = RowData(interval_samples, work.moments, work.forces, work.window)
    _build_rows(b, estimator, data, commands, work.rows, work.layout, work.no_rows, block)
    if not tracked:
        w[0], w[1], w[2] = w_end
    if record.samples.shape[1] > 0:
        _record_interval(b, step, record, interval_samples, jets)
    solution = BodySolution(
        estimates.theta_hat[b], estimates.theta_sd[b], estimates.sv[b], estimates.status[b]
    )
    estimates.cond[b] = _solve(b, estimator, tables.reduction, block, work.solve, solution)
    _estimate_errors(b, estimates.theta_hat, body.theta_true, estimates.eps)
    _end_interval(b, consts, body, interval_samples, peak, mean, jets.fired)
    bound = 0.0
    if tracked:
        bound = _score_bound(
            b, consts, body.theta_true, body.inertia_inv, tables, information, work
        )
    outcome = (jets.fired, peak, jets.fired < tables.requested[row])
    _score_and_reward(b, consts, body.score, estimates, bound, outcome, body.steps, out)
    observe_body(b, consts, tables.theta_scale, body, estimates, out.obs[b])


@njit(cache=True, inline="always")
def work_sizes(groups):
    """The sizes of a chunk's `state.StepWork` of the `state.KernelGroups` ``groups``: (the
    estimator's reduced rows p+1, its L entries, gyro samples per interval K, the columns
    the sensitivity integrator carries n, the parameters q, the posterior's slots L)."""
    estimator, information = groups.estimator, groups.information
    return (
        estimator.r_aug.shape[1],
        estimator.lin.shape[1],
        groups.body.noise.shape[2],
        information.sens_momentum.shape[2],
        information.fisher.shape[1],
        information.slot_state.shape[1],
    )


@njit(cache=True, inline="always")
def step_work(consts, tables, sizes):
    """The `state.StepWork` of a chunk of the batch's bodies, from its `state.StepConsts`
    and `state.StepTables`, its buffers sized by ``sizes`` (`work_sizes`)."""
    n_red, n_lin, samples, n, n_theta, n_slots = sizes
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
def step_chunk(lo, hi, rows, groups, work):
    """Step bodies lo..hi-1 of the `state.KernelGroups` ``groups`` under their action rows
    ``rows[lo:hi]``, with the chunk's `state.StepWork` ``work`` (`new_step_work`; its
    buffers are scratch, rewritten by every body's step)."""
    for b in range(lo, hi):
        step_body(b, rows[b], groups, work)


@njit(cache=True)
def new_step_work(groups):
    """A `state.StepWork` for the bodies of ``groups`` (what `state.EngineState` keeps for the
    serial step, so that a step allocates no buffers of its own)."""
    return step_work(groups.consts, groups.tables, work_sizes(groups))


@njit(cache=True)
def _step_chunk_of(lo, hi, rows, state):
    """`step_chunk` of the `state.EngineState` ``state``'s groups with a work of its own
    (what a parallel loop can call: it takes the struct, not the nested groups)."""
    groups = state.groups
    step_chunk(lo, hi, rows, groups, new_step_work(groups))


@njit(cache=True)
def step_serial(state, rows):
    """Step every body of the `state.EngineState` ``state`` under action rows ``rows`` (B,),
    on this thread, in the state's own work."""
    step_chunk(0, rows.shape[0], rows, state.groups, state.work)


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
    observe_body(b, consts, groups.tables.theta_scale, body, estimates, obs)


@njit(cache=True)
def restart_bodies(state, index, initial, obs):
    """`restart_body` of the `state.EngineState` ``state``'s bodies ``index`` (n,), with
    their first samples ``initial`` (n, 3) and observations ``obs`` (n, n_obs)."""
    for i in range(index.shape[0]):
        restart_body(index[i], initial[i], state.groups, obs[i])
