"""Output-error maximum likelihood: the mass properties that best explain the gyro data.

With white Gaussian gyro noise of known SD, the maximum-likelihood estimate minimizes

    J(theta) = sum_{k=first}^{last} |y_k - w(t_k; theta) - b|^2

over the free parameters of an `information.OutputErrorModel` (the classic output-error
method: NASA SIDPAC's ``oe.m``; Klein & Morelli, *Aircraft System Identification*, 2006).
Levenberg–Marquardt with the sensitivities as the Jacobian: each iteration simulates the body
and its sensitivities once (`information.output_error_pass`), solves the damped normal
equations (J^T J + lambda diag J^T J) delta = J^T r by Cholesky and accepts the step if the
cost falls (lambda / 10), else raises lambda (x 10). It stops when the undamped Gauss–Newton
step is below `MLSettings.tolerance` in every parameter relative to its scale
(`information.parameter_scale`), or could remove less than a millionth of the noise variance
from the cost: converged, at a stationary point of J.

The cost is not convex over a whole maneuver (a wrong inertia puts the simulated tumble out of
phase), so a fit can run on growing windows of the data (`MLSettings.windows`), each started
from the last: a short window is nearly linear in theta, and each longer one starts close.
`estimate` tries starts and windows in turn (`SCHEDULES`) until the residuals are the noise's.
A fit that fails (no stationary point within the iterations, or an inertia that is not
positive definite) says so and returns its start, never NaN. The SDs are the Cramér–Rao
bounds at the estimate, sqrt(diag (J^T J)^-1) x the gyro noise SD.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from massprops_env.core.estimation.lse import EstimatorSpec, estimate_batch
from massprops_env.core.information.bounds import (
    BatchData,
    BodyData,
    GyroData,
    OutputErrorModel,
    PassLayout,
    batch_data,
    bounds,
    cholesky_in_place,
    evaluate_pass,
    free_parameters,
    parameter_scale,
    posterior,
    prior_precision,
)
from massprops_env.core.world.calibration import JetGeometry, Priors


@dataclass(frozen=True)
class MLSettings:
    """How the maximum-likelihood fit iterates.

    Attributes:
        windows: the growing data windows, as fractions of the fitted samples (ascending,
            the last 1.0).
        max_iterations: Levenberg–Marquardt iterations per window at most.
        tolerance: converged when the Gauss–Newton step of every parameter is below this
            times its scale.
        initial_damping: lambda at the start of each window.
        line_search: judge trial steps by their cost alone and double accepted ones while
            the cost falls (`FitSettings`; the MAP fit's valleys need it).
    """

    windows: tuple[float, ...] = (0.25, 0.5, 1.0)
    max_iterations: int = 30
    tolerance: float = 1e-9
    initial_damping: float = 1e-3
    line_search: bool = False

    def __post_init__(self) -> None:
        windows = tuple(float(w) for w in self.windows)
        if not windows or windows[-1] != 1.0 or any(not 0 < w <= 1 for w in windows):
            raise ValueError(f"windows must be fractions in (0, 1] ending in 1.0, got {windows}")
        if any(b <= a for a, b in itertools.pairwise(windows)):
            raise ValueError(f"windows must be ascending, got {windows}")
        object.__setattr__(self, "windows", windows)
        if not (isinstance(self.max_iterations, int) and self.max_iterations >= 1):
            raise ValueError(
                f"max_iterations must be a positive integer, got {self.max_iterations!r}"
            )
        if not (math.isfinite(self.tolerance) and 0 < self.tolerance < 1):
            raise ValueError(f"tolerance must lie in (0, 1), got {self.tolerance!r}")
        if not (math.isfinite(self.initial_damping) and self.initial_damping > 0):
            raise ValueError(f"initial_damping must be positive, got {self.initial_damping!r}")


@njit(cache=True)
def _solve_damped(jtj, jtr, free, damping, step) -> bool:
    """step[free] = (A + damping diag A)^-1 b over the free parameters (Cholesky); False if
    the damped matrix is not positive definite."""
    p = free.shape[0]
    a = np.empty((p, p))
    for i in range(p):
        for j in range(p):
            a[i, j] = jtj[free[i], free[j]]
        a[i, i] += damping * jtj[free[i], free[i]]
    if not cholesky_in_place(a, 0.0):
        return False
    x = np.empty(p)
    for i in range(p):
        acc = jtr[free[i]]
        for k in range(i):
            acc -= a[i, k] * x[k]
        x[i] = acc / a[i, i]
    for i in range(p - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, p):
            acc -= a[k, i] * x[k]
        x[i] = acc / a[i, i]
    step[:] = 0.0
    for i in range(p):
        step[free[i]] = x[i]
    return True


@njit(cache=True)
def _small(step, scale, free, tolerance) -> bool:
    for i in range(free.shape[0]):
        j = free[i]
        if not abs(step[j]) <= tolerance * scale[j]:
            return False
    return True


STATIONARY_FRACTION = 1e-6
"""A Gauss–Newton step that could lower the cost by less than this times the noise variance
moves the estimate by about sqrt(1e-6) = 1e-3 of its SD: the fit is at its minimum."""


@njit(cache=True)
def _decrement(step, jtr) -> float:
    """The cost a Gauss–Newton step removes in the linear model: step . J^T r."""
    acc = 0.0
    for i in range(step.shape[0]):
        acc += step[i] * jtr[i]
    return acc


class Windows(NamedTuple):
    """The samples a fit runs on: from ``first`` to each of the growing windows' last
    samples ``lasts`` (ascending int64, the last one the data's end)."""

    first: int
    lasts: np.ndarray


class FitSettings(NamedTuple):
    """`MLSettings` as the compiled fit takes them, with the gyro noise variance (rad^2/s^2).

    ``line_search`` 1: a trial step is judged by its cost alone (a pass without
    sensitivities, several times cheaper), the sensitivities computed only where a step is
    taken, and an accepted step is doubled while that lowers the cost further (a damped step
    in a long curved valley is short, and the next ones point the same way). 0: every trial
    with its sensitivities, no doubling (the plain ML fit, as it always was)."""

    max_iterations: int
    tolerance: float
    initial_damping: float
    noise_var: float
    line_search: int = 0


class Penalty(NamedTuple):
    """Gaussian priors as penalty residuals: the cost gains sum_p weight_p (theta_p - mean_p)^2,
    weight_p = noise_var / sigma_p^2 (rad^2/s^2 per unit^2; 0 without a prior). Empty arrays:
    no priors (the maximum-likelihood cost)."""

    mean: np.ndarray
    weight: np.ndarray


@njit(cache=True)
def _objective(theta, body, geometry, layout, first, last, penalty, jtj, jtr) -> float:
    """The cost at ``theta`` over samples first..last with J^T J and J^T r (`evaluate_pass`),
    plus the priors' penalty residuals and their terms in J^T J and J^T r."""
    cost = evaluate_pass(
        theta, body, geometry, layout, first, last, True, jtj, jtr, np.empty((0, 3))
    )
    for i in range(penalty.weight.shape[0]):
        weight = penalty.weight[i]
        if weight > 0.0:
            offset = theta[i] - penalty.mean[i]
            cost += weight * offset * offset
            jtj[i, i] += weight
            jtr[i] -= weight * offset
    return cost


@njit(cache=True)
def _cost(theta, body, geometry, layout, first, last, penalty) -> float:
    """`_objective`'s cost alone (a pass without sensitivities)."""
    cost = evaluate_pass(
        theta,
        body,
        geometry,
        layout,
        first,
        last,
        False,
        np.empty((0, 0)),
        np.empty(0),
        np.empty((0, 3)),
    )
    for i in range(penalty.weight.shape[0]):
        weight = penalty.weight[i]
        if weight > 0.0:
            offset = theta[i] - penalty.mean[i]
            cost += weight * offset * offset
    return cost


MAX_DOUBLINGS = 6
"""A line search doubles an accepted step at most this many times (64 x)."""


@njit(cache=True)
def fit_body(
    theta, scale, free_mask, body, geometry, layout, windows, settings, penalty, jtj, status
):
    """Levenberg–Marquardt on one body; ``theta`` (n,) holds the start and receives the
    estimate (the start again if the fit fails). ``free_mask`` (n,) bool: the estimated
    parameters; ``body`` a `information.BodyData` with its jets' ``geometry``, ``layout`` the
    model's `information.PassLayout`, ``windows`` the `Windows`, ``settings`` the
    `FitSettings`, ``penalty`` the priors' `Penalty`.

    Converged at a stationary point: the Gauss–Newton step is below ``tolerance`` x scale in
    every parameter, or (with noise) the cost it could still remove is below
    `STATIONARY_FRACTION` x the noise variance, i.e. the estimate is within a thousandth of
    its own SD of the minimum (a poorly conditioned fit cannot meet a step tolerance there:
    rounding in J^T r keeps the step at that level).

    ``status`` (3,) receives [converged (0/1), iterations, final cost]; ``jtj`` (n, n) the
    J^T J at the estimate, priors' weights included (for the SDs).
    """
    n = theta.shape[0]
    free = np.flatnonzero(free_mask)
    max_iterations, tolerance = settings.max_iterations, settings.tolerance
    initial_damping, noise_var = settings.initial_damping, settings.noise_var
    first, lasts = windows.first, windows.lasts
    start = theta.copy()
    jtr, trial_jtr = np.empty(n), np.empty(n)
    trial_jtj = np.empty((n, n))
    step, trial = np.empty(n), np.empty(n)
    iterations = 0
    converged = False
    cost = np.inf
    for window in range(lasts.shape[0]):
        last = lasts[window]
        final = window == lasts.shape[0] - 1
        # Earlier windows only bring the start closer: a loose tolerance, and not converging
        # there is no failure.
        tol = tolerance if final else math.sqrt(tolerance)
        converged = False
        cost = _objective(theta, body, geometry, layout, first, last, penalty, jtj, jtr)
        if not np.isfinite(cost):
            break
        damping = initial_damping
        for _ in range(max_iterations):
            iterations += 1
            # At a stationary point the undamped step vanishes.
            if _solve_damped(jtj, jtr, free, 0.0, step) and (
                _small(step, scale, free, tol)
                or _decrement(step, jtr) < STATIONARY_FRACTION * noise_var
            ):
                converged = True
                break
            accepted = False
            while settings.line_search and damping < 1e12:
                if _solve_damped(jtj, jtr, free, damping, step):
                    for i in range(n):
                        trial[i] = theta[i] + step[i]
                    trial_cost = _cost(trial, body, geometry, layout, first, last, penalty)
                    if trial_cost <= cost:  # False for inf and NaN
                        for _doubling in range(MAX_DOUBLINGS):
                            for i in range(n):
                                step[i] *= 2.0
                                trial_jtr[i] = theta[i] + step[i]  # scratch: the longer step
                            longer = _cost(trial_jtr, body, geometry, layout, first, last, penalty)
                            if not longer < trial_cost:
                                break
                            trial_cost = longer
                            trial[:] = trial_jtr
                        new_cost = _objective(
                            trial,
                            body,
                            geometry,
                            layout,
                            first,
                            last,
                            penalty,
                            trial_jtj,
                            trial_jtr,
                        )
                        if new_cost < np.inf:
                            theta[:] = trial
                            cost = new_cost
                            jtj[:, :] = trial_jtj
                            jtr[:] = trial_jtr
                            damping = max(damping * 0.1, 1e-12)
                            accepted = True
                            break
                damping *= 10.0
            while not settings.line_search and damping < 1e12:
                if _solve_damped(jtj, jtr, free, damping, step):
                    for i in range(n):
                        trial[i] = theta[i] + step[i]
                    trial_cost = _objective(
                        trial,
                        body,
                        geometry,
                        layout,
                        first,
                        last,
                        penalty,
                        trial_jtj,
                        trial_jtr,
                    )
                    if trial_cost <= cost:  # False for inf and NaN
                        theta[:] = trial
                        cost = trial_cost
                        jtj[:, :] = trial_jtj
                        jtr[:] = trial_jtr
                        damping = max(damping * 0.1, 1e-12)
                        accepted = True
                        break
                damping *= 10.0
            if not accepted:
                # No damping lowers the cost: the step is below the cost's resolution.
                converged = _solve_damped(jtj, jtr, free, 0.0, step) and _small(
                    step, scale, free, math.sqrt(tol)
                )
                break
        if not (converged or final):
            continue
    if not converged or not np.isfinite(cost):
        theta[:] = start
    status[0] = 1.0 if converged else 0.0
    status[1] = iterations
    status[2] = cost


class FitBatch(NamedTuple):
    """What the batched fit kernel takes beside theta: the bodies' data and free masks."""

    data: BatchData
    free_mask: np.ndarray
    scale: np.ndarray


def _make_fit_kernel(parallel: bool):
    loop = prange if parallel else range

    def kernel(theta, batch, geometry, layout, windows, settings, penalty, jtj, status):
        # A parallel loop takes arrays and scalars only: the groups are unpacked here and
        # rebuilt inside it.
        data, free_mask, scale = batch.data, batch.free_mask, batch.scale
        measured, moment_origin, force, com = (
            data.measured,
            data.moment_origin,
            data.force,
            data.com,
        )
        labels, group_jets = data.labels, data.group_jets
        group_units, unit_jets = data.group_units, data.unit_jets
        positions, forces = geometry.positions, geometry.forces
        perpendicular = geometry.perpendicular_forces
        dt, n_substeps, n_com, n_torque = (
            layout.dt,
            layout.n_substeps,
            layout.n_com,
            layout.n_torque,
        )
        has_w0, has_bias = layout.has_w0, layout.has_bias
        gyro_at, jets_at = layout.gyro_at, layout.jets_at
        first, lasts = windows.first, windows.lasts
        max_iterations, tolerance = settings.max_iterations, settings.tolerance
        damping, noise_var = settings.initial_damping, settings.noise_var
        line_search = settings.line_search
        mean, weight = penalty.mean, penalty.weight
        for b in loop(theta.shape[0]):
            fit_body(
                theta[b],
                scale[b],
                free_mask[b],
                BodyData(
                    measured[b],
                    moment_origin[b],
                    force[b],
                    com[b],
                    labels[b],
                    group_jets[b],
                    group_units[b],
                    unit_jets[b],
                ),
                JetGeometry(positions, forces, perpendicular),
                PassLayout(dt, n_substeps, n_com, n_torque, has_w0, has_bias, gyro_at, jets_at),
                Windows(first, lasts),
                FitSettings(max_iterations, tolerance, damping, noise_var, line_search),
                Penalty(mean, weight),
                jtj[b],
                status[b],
            )

    return njit(cache=True, parallel=parallel)(kernel)


_fit_serial = _make_fit_kernel(parallel=False)
_fit_parallel = _make_fit_kernel(parallel=True)
PARALLEL_MIN_BATCH = 2


@dataclass(frozen=True, eq=False)
class MLResult:
    """Maximum-likelihood estimates of B data sets (leading axis B).

    Attributes:
        theta: the estimate, known entries as given (the start where the fit failed)
            (B, n_params), SI units.
        sd: Cramér–Rao SDs at the estimate (inf where the information is singular).
        converged: the fit reached a stationary point of the cost (B,).
        iterations: Levenberg–Marquardt iterations over all windows (B,).
        cost: sum of squared residuals over the fitted samples, rad^2/s^2 (B,).
        normalized_cost: cost / (3 x fitted samples x noise_sd^2), about 1 for a model
            that explains the data down to the noise (0 if noise_sd is 0) (B,).
        start: the starting point (B, n_params).
    """

    theta: np.ndarray
    sd: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    cost: np.ndarray
    normalized_cost: np.ndarray
    start: np.ndarray


def fit(
    model: OutputErrorModel,
    data: GyroData,
    start,
    settings: MLSettings | None = None,
    priors: Priors | None = None,
) -> MLResult:
    """Fit ``model`` to ``data`` from ``start`` (B, n_params), known entries holding their
    values. See the module docstring. With ``priors`` (`calibration.Priors`), the fit is the
    maximum a posteriori estimate: the priors join the cost as penalty residuals, parameters
    with a zero prior SD (and the calibration of jets a body never fired) stay at their
    start, and the SDs are the posterior ones, sqrt(diag J_B^-1) (`information.posterior`).
    """
    settings = settings or MLSettings()
    data.check_fit(model)
    start = np.ascontiguousarray(start, dtype=float)
    if start.shape != (data.batch, model.n_params):
        raise ValueError(f"start must have shape {(data.batch, model.n_params)}, got {start.shape}")
    if not np.all(np.isfinite(start)):
        raise ValueError("start contains NaN or inf")
    if priors is not None and not data.noise_sd > 0:
        raise ValueError(
            "priors need the gyro noise SD to weigh them against the data (data.noise_sd > 0)"
        )
    last = data.n_samples - 1
    fitted = last - model.first_sample
    lasts = np.array(
        sorted({model.first_sample + max(round(w * fitted), 1) for w in settings.windows}),
        dtype=np.int64,
    )
    theta = start.copy()
    scale = parameter_scale(model, start)
    jtj = np.zeros((data.batch, model.n_params, model.n_params))
    status = np.zeros((data.batch, 3))
    noise_var = data.noise_sd**2
    if priors is None:
        free_mask = np.zeros((data.batch, model.n_params), dtype=bool)
        free_mask[:, model.free] = True
        penalty = Penalty(np.zeros(0), np.zeros(0))
    else:
        free_mask = free_parameters(model, data, priors)
        penalty = Penalty(np.zeros(model.n_params), noise_var * prior_precision(model, priors))
    batch, geometry = batch_data(model, data)
    kernel = _fit_parallel if data.batch >= PARALLEL_MIN_BATCH else _fit_serial
    kernel(
        theta,
        FitBatch(batch, free_mask, scale),
        geometry,
        model.layout(data.dt, data.n_substeps),
        Windows(model.first_sample, lasts),
        FitSettings(
            settings.max_iterations,
            settings.tolerance,
            settings.initial_damping,
            noise_var,
            int(settings.line_search),
        ),
        penalty,
        jtj,
        status,
    )
    converged = status[:, 0] > 0.5
    if priors is None:
        info = jtj[:, model.free[:, None], model.free[None, :]]
        sd = bounds(model, info, theta, data.noise_sd).sd
    else:  # jtj holds the priors' weights: J_B = jtj / noise_var
        sd = posterior(model, data, theta, priors, info=jtj - _weights(penalty.weight)).sd
    sd[~converged] = np.inf
    n_rates = 3 * (fitted + 1)
    cost = np.where(np.isfinite(status[:, 2]), status[:, 2], np.inf)
    normalized = cost / (n_rates * data.noise_sd**2) if data.noise_sd > 0 else np.zeros(data.batch)
    return MLResult(
        theta=theta,
        sd=sd,
        converged=converged,
        iterations=status[:, 1].astype(np.int64),
        cost=cost,
        normalized_cost=normalized,
        start=start,
    )


def _weights(weight: np.ndarray) -> np.ndarray:
    """The priors' penalty weights as a diagonal (n, n)."""
    return np.diag(weight)[None]


def _lse(model: OutputErrorModel, data: GyroData, known_values, in_window, compensate: bool):
    """The paper's LSE (or the bias-compensated LSE) of the model's inertia (and c.m.)."""
    spec = EstimatorSpec(
        estimate_com=model.estimate_com,
        known=model.known,
        compensate_bias=compensate,
        noise_sd=data.noise_sd if compensate else 0.0,
    )
    return estimate_batch(
        spec,
        data.dt,
        data.measured,
        data.estimator_moment(model.estimate_com),
        data.force,
        in_window,
        known_values,
    )


def _start_from(model: OutputErrorModel, data: GyroData, lse_theta: np.ndarray) -> np.ndarray:
    """A start for `fit`: the LSE's inertia (and c.m.), zero torque, the first fitted sample
    as the initial rates and a zero bias (B, n_params)."""
    start = np.zeros((data.batch, model.n_params))
    start[:, : lse_theta.shape[1]] = lse_theta
    if model.estimate_initial_rate:
        start[:, model.index("initial_rate")] = data.measured[:, model.first_sample]
    return start


def least_squares_start(
    model: OutputErrorModel,
    data: GyroData,
    known_values=None,
    in_window=None,
    compensate: bool = False,
) -> np.ndarray:
    """A start for `fit` from the paper's LSE (or the bias-compensated LSE) of the same data
    (see `_start_from`).

    Args:
        known_values: values of ``model.known`` per body (B, len(known)).
        in_window: which samples' rows enter the LSE's regressor (B, K) (all by default).
        compensate: use the bias-compensated LSE (with the data's noise SD).
    """
    return _start_from(model, data, _lse(model, data, known_values, in_window, compensate).theta)


def best_least_squares_start(
    model: OutputErrorModel, data: GyroData, known_values=None, in_window=None
) -> np.ndarray:
    """`estimate`'s first start (B, n_params): from the bias-compensated LSE where it trusts
    itself, else from the paper's LSE (see `least_squares_start`)."""
    plain = _start_from(model, data, _lse(model, data, known_values, in_window, False).theta)
    compensated_lse = _lse(model, data, known_values, in_window, True)
    compensated = _start_from(model, data, compensated_lse.theta)
    return np.where(compensated_lse.compensated[:, None], compensated, plain)


SCHEDULES = (
    ("best", (1.0,)),
    ("plain", (0.25, 0.5, 1.0)),
    ("other", (0.5, 1.0)),
    ("plain", (0.05, 0.1, 0.2, 0.4, 0.7, 1.0)),
)
"""The attempts of `estimate`, in order: (which LSE start, growing windows). "best" is the
bias-compensated LSE where it is trusted, else the plain one; "other" the remaining one.

Measured on 200 randomized plants per maneuver (seeds 100000+): the whole record from a good
start converges in 4-6 iterations on the triple spin-up, the thrusting maneuver and the
learned maneuvers, where a short first window (the triple spin-up's first 15 s: the roll
alone) is ill-conditioned and can lead the fit astray; the single spin-up's LSE is 35 % off,
and there growing windows bring the start close first."""

CONSISTENCY_SDS = 10.0
"""A fit explains the data if its normalized cost is within this many SDs of 1: the cost of
n independent rates at the noise SD is a chi-square with n degrees of freedom, SD sqrt(2/n)
relative (about 0.015 for a 60 s episode)."""


def consistent(result: MLResult, n_rates: int) -> np.ndarray:
    """The fit's residuals are the noise's (normalized cost within `CONSISTENCY_SDS` of 1),
    or the data carry no noise to compare with (B,)."""
    if not np.any(result.normalized_cost):
        return result.converged.copy()
    band = CONSISTENCY_SDS * np.sqrt(2.0 / n_rates)
    return result.converged & (result.normalized_cost <= 1.0 + band)


def estimate(
    model: OutputErrorModel,
    data: GyroData,
    known_values=None,
    in_window=None,
    settings: MLSettings | None = None,
) -> MLResult:
    """The maximum-likelihood estimate with this project's starts and windows (`SCHEDULES`).

    Each attempt fits the bodies that no earlier attempt fitted; a fit counts when it
    converged and its residuals are the noise's (`consistent`: a stationary point with
    residuals far above the noise is a wrong local minimum). Where no attempt gives such a
    fit (a model that cannot explain the data, say an unmodelled gyro bias), the converged
    fit with the lowest cost is returned, and where none converged the first attempt's
    result (its start).

    Args:
        known_values: values of ``model.known`` per body (B, len(known)).
        in_window: the LSE's regressor rows (B, K) (all by default; a coast-only case uses
            its coast).
        settings: iterations and tolerance (its windows are replaced by the schedules').
    """
    settings = settings or MLSettings()
    plain = _start_from(model, data, _lse(model, data, known_values, in_window, False).theta)
    compensated_lse = _lse(model, data, known_values, in_window, True)
    compensated = _start_from(model, data, compensated_lse.theta)
    trusted = compensated_lse.compensated[:, None]
    starts = {
        "best": np.where(trusted, compensated, plain),
        "other": np.where(trusted, plain, compensated),
        "plain": plain,
    }
    n_rates = 3 * (data.n_samples - model.first_sample)
    result = None
    done = np.zeros(data.batch, dtype=bool)
    for start_name, windows in SCHEDULES:
        todo = np.flatnonzero(~done)
        if todo.size == 0:
            break
        attempt = fit(
            model,
            data.subset(todo),
            starts[start_name][todo],
            MLSettings(
                windows, settings.max_iterations, settings.tolerance, settings.initial_damping
            ),
        )
        good = consistent(attempt, n_rates)
        if result is None:
            result = attempt
        else:
            better = (
                good
                | (attempt.converged & ~result.converged[todo])
                | (attempt.converged & (attempt.cost < result.cost[todo]))
            )
            result = merge_results(result, attempt, todo, better)
        done[todo[good]] = True
    return result


def merge_results(
    result: MLResult, attempt: MLResult, index: np.ndarray, take: np.ndarray
) -> MLResult:
    """``result`` with the bodies ``index[take]`` replaced by ``attempt``'s (iterations add
    up; the start stays the first attempt's)."""
    fields = {}
    for name in ("theta", "sd", "converged", "iterations", "cost", "normalized_cost", "start"):
        value = getattr(result, name).copy()
        if name == "iterations":
            value[index] += attempt.iterations
        elif name != "start":
            replaced = value[index]
            replaced[take] = getattr(attempt, name)[take]
            value[index] = replaced
        fields[name] = value
    return MLResult(**fields)
