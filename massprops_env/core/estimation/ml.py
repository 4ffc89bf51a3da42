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
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numba import njit, prange

from massprops_env.core.estimation.lse import EstimatorSpec, estimate_batch
from massprops_env.core.information.data import (
    BatchData,
    BodyData,
    GyroData,
    OutputErrorModel,
    PassLayout,
    batch_data,
    body_of,
)
from massprops_env.core.information.fisher import bounds, parameter_scale
from massprops_env.core.information.linalg import cholesky_in_place
from massprops_env.core.information.passes import PassOutput, PassRequest, evaluate_pass
from massprops_env.core.information.posterior import free_parameters, posterior, prior_precision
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
    if not cholesky_in_place(a, p, 0.0):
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


class CostProblem(NamedTuple):
    """What a fit's cost is of: one body's data (`information.BodyData`) with its jets'
    ``geometry``, the model's `information.PassLayout`, the first fitted sample and the
    priors' `Penalty`."""

    body: BodyData
    geometry: JetGeometry
    layout: PassLayout
    first: int
    penalty: Penalty


class FitWork(NamedTuple):
    """One body's fit in progress: J^T J (n, n) and J^T r (n,) at the estimate, the same at a
    trial point, the step and the trial point (n,)."""

    jtj: np.ndarray
    jtr: np.ndarray
    trial_jtj: np.ndarray
    trial_jtr: np.ndarray
    step: np.ndarray
    trial: np.ndarray


class Unknowns(NamedTuple):
    """The estimated parameters' indices (p,) and every parameter's scale (n,)."""

    free: np.ndarray
    scale: np.ndarray


@njit(cache=True)
def _penalized_cost(theta, problem, last, sensitivities, jtj, jtr) -> float:
    """The cost at ``theta`` over samples first..last of the `CostProblem` (`evaluate_pass`)
    plus the priors' penalty residuals; with ``sensitivities`` also J^T J and J^T r, the
    penalty's terms included."""
    cost = evaluate_pass(
        theta,
        problem.body,
        problem.geometry,
        problem.layout,
        PassRequest(problem.first, last, sensitivities),
        PassOutput(jtj, jtr, np.empty((0, 3))),
    )
    penalty = problem.penalty
    for i in range(penalty.weight.shape[0]):
        weight = penalty.weight[i]
        if weight > 0.0:
            offset = theta[i] - penalty.mean[i]
            cost += weight * offset * offset
            if sensitivities:
                jtj[i, i] += weight
                jtr[i] -= weight * offset
    return cost


@njit(cache=True, inline="always")
def _objective(theta, problem, last, jtj, jtr) -> float:
    """The cost with J^T J and J^T r (`_penalized_cost`)."""
    return _penalized_cost(theta, problem, last, True, jtj, jtr)


@njit(cache=True, inline="always")
def _cost(theta, problem, last) -> float:
    """The cost alone (a pass without sensitivities)."""
    return _penalized_cost(theta, problem, last, False, np.empty((0, 0)), np.empty(0))


MAX_DOUBLINGS = 6
"""A line search doubles an accepted step at most this many times (64 x)."""


@njit(cache=True, inline="always")
def _trial_cost(theta, cost, problem, last, line_search, work) -> float:
    """The cost at the trial point theta + step, with its J^T J and J^T r in ``work``, or inf
    where the step does not lower ``cost``. With ``line_search`` the step is judged by its
    cost alone first and doubled while that falls further (`FitSettings`)."""
    n = theta.shape[0]
    step, trial = work.step, work.trial
    for i in range(n):
        trial[i] = theta[i] + step[i]
    if not line_search:
        trial_cost = _objective(trial, problem, last, work.trial_jtj, work.trial_jtr)
        return trial_cost if trial_cost <= cost else np.inf  # not for inf and NaN
    trial_cost = _cost(trial, problem, last)
    if not trial_cost <= cost:  # also for inf and NaN
        return np.inf
    longer_trial = work.trial_jtr  # scratch until the sensitivities at the trial point
    for _doubling in range(MAX_DOUBLINGS):
        for i in range(n):
            step[i] *= 2.0
            longer_trial[i] = theta[i] + step[i]
        longer = _cost(longer_trial, problem, last)
        if not longer < trial_cost:
            break
        trial_cost = longer
        trial[:] = longer_trial
    return _objective(trial, problem, last, work.trial_jtj, work.trial_jtr)


@njit(cache=True, inline="always")
def _accept_step(theta, work) -> None:
    """Move the estimate to the trial point, with its J^T J and J^T r."""
    theta[:] = work.trial
    work.jtj[:, :] = work.trial_jtj
    work.jtr[:] = work.trial_jtr


@njit(cache=True, inline="always")
def _damped_step(theta, cost, damping, problem, last, line_search, work, free):
    """One Levenberg–Marquardt step: the damping rises (x 10, up to 1e12) until a step lowers
    the cost, which is taken and lowers the damping (/ 10). Returns (accepted, cost,
    damping)."""
    while damping < 1e12:
        if _solve_damped(work.jtj, work.jtr, free, damping, work.step):
            new_cost = _trial_cost(theta, cost, problem, last, line_search, work)
            if new_cost < np.inf:
                _accept_step(theta, work)
                return True, new_cost, max(damping * 0.1, 1e-12)
        damping *= 10.0
    return False, cost, damping


@njit(cache=True, inline="always")
def _fit_window(theta, cost, problem, last, tol, settings, work, unknowns):
    """Levenberg–Marquardt over samples first..last from ``theta`` at its ``cost`` (J^T J and
    J^T r there in ``work``) until a stationary point (`fit_body`), a step that no damping
    makes lower the cost, or the iterations run out. Returns (converged, cost, iterations)."""
    free, scale = unknowns.free, unknowns.scale
    damping = settings.initial_damping
    iterations = 0
    converged = False
    for _ in range(settings.max_iterations):
        iterations += 1
        # At a stationary point the undamped step vanishes.
        if _solve_damped(work.jtj, work.jtr, free, 0.0, work.step) and (
            _small(work.step, scale, free, tol)
            or _decrement(work.step, work.jtr) < STATIONARY_FRACTION * settings.noise_var
        ):
            converged = True
            break
        accepted, cost, damping = _damped_step(
            theta, cost, damping, problem, last, settings.line_search, work, free
        )
        if not accepted:
            # No damping lowers the cost: the step is below the cost's resolution.
            converged = _solve_damped(work.jtj, work.jtr, free, 0.0, work.step) and _small(
                work.step, scale, free, math.sqrt(tol)
            )
            break
    return converged, cost, iterations


@njit(cache=True)
def fit_body(theta, scale, free_mask, problem, windows, settings, jtj, status):
    """Levenberg–Marquardt on one body; ``theta`` (n,) holds the start and receives the
    estimate (the start again if the fit fails). ``scale`` (n,): the parameters' scales;
    ``free_mask`` (n,) bool: the estimated parameters; ``problem`` the body's `CostProblem`
    (its first sample ``windows.first``), ``windows`` the `Windows`, ``settings`` the
    `FitSettings`.

    Converged at a stationary point: the Gauss–Newton step is below ``tolerance`` x scale in
    every parameter, or (with noise) the cost it could still remove is below
    `STATIONARY_FRACTION` x the noise variance, i.e. the estimate is within a thousandth of
    its own SD of the minimum (a poorly conditioned fit cannot meet a step tolerance there:
    rounding in J^T r keeps the step at that level).

    ``status`` (3,) receives [converged (0/1), iterations, final cost]; ``jtj`` (n, n) the
    J^T J at the estimate, priors' weights included (for the SDs).
    """
    n = theta.shape[0]
    work = FitWork(jtj, np.empty(n), np.empty((n, n)), np.empty(n), np.empty(n), np.empty(n))
    unknowns = Unknowns(np.flatnonzero(free_mask), scale)
    lasts = windows.lasts
    start = theta.copy()
    iterations = 0
    converged = False
    cost = np.inf
    for window in range(lasts.shape[0]):
        # Earlier windows only bring the start closer: a loose tolerance, and not converging
        # there is no failure.
        final = window == lasts.shape[0] - 1
        tol = settings.tolerance if final else math.sqrt(settings.tolerance)
        converged = False
        cost = _objective(theta, problem, lasts[window], work.jtj, work.jtr)
        if not np.isfinite(cost):
            break
        converged, cost, used = _fit_window(
            theta, cost, problem, lasts[window], tol, settings, work, unknowns
        )
        iterations += used
    if not converged or not np.isfinite(cost):
        theta[:] = start
    status[0] = 1.0 if converged else 0.0
    status[1] = iterations
    status[2] = cost


class FitOutput(NamedTuple):
    """Where the batched fit kernel writes: the estimates (B, n), each one's J^T J (B, n, n)
    and its [converged, iterations, cost] (B, 3) (`fit_body`)."""

    theta: np.ndarray
    jtj: np.ndarray
    status: np.ndarray


class FitBatch(NamedTuple):
    """What the batched fit kernel takes beside theta: the bodies' data and free masks."""

    data: BatchData
    free_mask: np.ndarray
    scale: np.ndarray


def _make_fit_kernel(parallel: bool):
    loop = prange if parallel else range

    def bodies(fitted, data, unknowns, geometry, layout, windows, settings, penalty):
        theta, jtj, status = fitted
        free_mask, scale = unknowns
        for b in loop(theta.shape[0]):
            problem = CostProblem(body_of(data, b), geometry, layout, windows.first, penalty)
            fit_body(
                theta[b], scale[b], free_mask[b], problem, windows, settings, jtj[b], status[b]
            )

    compiled = njit(cache=True, parallel=parallel)(bodies)

    def kernel(fitted, batch, geometry, layout, windows, settings, penalty):
        # A parallel loop takes flat NamedTuples but not one that holds another (the batch's
        # data): those go in on their own, each body's rebuilt by `information.body_of`.
        unknowns = (batch.free_mask, batch.scale)
        compiled(fitted, batch.data, unknowns, geometry, layout, windows, settings, penalty)

    return kernel


_fit_serial = _make_fit_kernel(parallel=False)
_fit_parallel = _make_fit_kernel(parallel=True)
FIT_PARALLEL_MIN_BATCH = 2
"""`fit` fits the bodies in a parallel loop from this many on."""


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
    kernel = _fit_parallel if data.batch >= FIT_PARALLEL_MIN_BATCH else _fit_serial
    kernel(
        FitOutput(theta, jtj, status),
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
    )
    converged = status[:, 0] > 0.5
    if priors is None:
        jtj_free = jtj[:, model.free[:, None], model.free[None, :]]
        sd = bounds(model, jtj_free, theta, data.noise_sd).sd
    else:  # jtj holds the priors' weights: J_B = jtj / noise_var
        sd = posterior(model, data, theta, priors, jtj=jtj - _weights(penalty.weight)).sd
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
    plain, compensated, trusted = _both_starts(model, data, known_values, in_window)
    return np.where(trusted, compensated, plain)


def _both_starts(model: OutputErrorModel, data: GyroData, known_values, in_window):
    """The starts from the paper's LSE and from the bias-compensated LSE (B, n_params), and
    where the compensated one is trusted (B, 1)."""
    plain = _start_from(model, data, _lse(model, data, known_values, in_window, False).theta)
    compensated_lse = _lse(model, data, known_values, in_window, True)
    compensated = _start_from(model, data, compensated_lse.theta)
    return plain, compensated, compensated_lse.compensated[:, None]


SCHEDULES = (
    ("best", (1.0,)),
    ("plain", (0.25, 0.5, 1.0)),
    ("other", (0.5, 1.0)),
    ("plain", (0.05, 0.1, 0.2, 0.4, 0.7, 1.0)),
)
"""The attempts of `estimate`, in order: (which LSE start, growing windows). "best" is the
bias-compensated LSE where it is trusted, else the plain one; "other" the remaining one.

The whole record comes first: from a good start it converges in a few iterations, where a
short first window (the triple spin-up's first 15 s: the roll alone) is ill-conditioned and
can lead the fit astray; growing windows are for a poor start (the single spin-up's LSE),
which they bring close first. docs/information-limit.md gives the figures."""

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
    plain, compensated, trusted = _both_starts(model, data, known_values, in_window)
    starts = {
        "best": np.where(trusted, compensated, plain),
        "other": np.where(trusted, plain, compensated),
        "plain": plain,
    }
    n_rates = 3 * (data.n_samples - model.first_sample)

    def attempt(schedule, todo: np.ndarray) -> tuple[MLResult, np.ndarray]:
        start_name, windows = schedule
        trial = fit(
            model,
            data.subset(todo),
            starts[start_name][todo],
            MLSettings(
                windows, settings.max_iterations, settings.tolerance, settings.initial_damping
            ),
        )
        return trial, consistent(trial, n_rates)

    return fit_in_turn(data.batch, SCHEDULES, attempt)[0]


def fit_in_turn(
    batch: int, attempts: Sequence, try_attempt: Callable[[Any, np.ndarray], tuple]
) -> tuple[MLResult, np.ndarray]:
    """Run ``attempts`` in turn, each on the bodies no earlier attempt fitted well (of
    ``batch``): ``try_attempt(attempt, todo)`` fits the bodies ``todo`` (indices) and returns
    its `MLResult` with which of them it fitted well (bool). A body takes an attempt's fit
    where it is good, or converged where the earlier one did not, or converged at a lower
    cost. Returns (the merged result, the index of the attempt each body took (B,))."""
    result = None
    taken = np.zeros(batch, dtype=np.int64)
    done = np.zeros(batch, dtype=bool)
    for index, attempt in enumerate(attempts):
        todo = np.flatnonzero(~done)
        if todo.size == 0:
            break
        trial, good = try_attempt(attempt, todo)
        if result is None:
            result = trial
        else:
            better = (
                good
                | (trial.converged & ~result.converged[todo])
                | (trial.converged & (trial.cost < result.cost[todo]))
            )
            result = merge_results(result, trial, todo, better)
            taken[todo[better]] = index
        done[todo[good]] = True
    return result, taken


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
