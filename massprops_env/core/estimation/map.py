"""The maximum a posteriori (MAP) estimate of the mass properties in the flight world: the
output-error fit with the calibration parameters and their priors.

With white Gaussian gyro noise of SD s and zero-mean Gaussian priors of SD sigma_p on the
calibration parameters (`calibration.Priors`: the jets' thrust scales and misalignments, the
gyro matrix, the gyro bias, a constant torque; the model `information.OutputErrorModel.
calibrated`), the MAP estimate minimizes

    J(theta) = sum_k |y_k - G w(t_k; theta) - b|^2 + s^2 sum_p ((theta_p - 0) / sigma_p)^2,

the output error with the priors as penalty residuals (no prior on the inertia or the c.m.).
It is `ml.fit` with the priors (the same compiled Levenberg–Marquardt). Its error covariance
reaches the posterior (Van Trees) bound J_B^-1 (`information.posterior`) when the start is
good: the fit returns sqrt(diag J_B^-1) at the estimate as its SDs.

Starts (`MAPSettings.schedule`): the output-error ML with a gyro bias and a constant torque
(``ml_bias``: one `ml.fit` over the whole record from the bias-compensated or the plain LSE,
stopped at a loose tolerance) with nominal calibration, over the whole record; then, for the
bodies where that does not give a fit whose residuals are the noise's, the paper's LSE with
nominal calibration over growing windows. The ``ml_bias`` start comes first because it
already carries the jets' and gyro's errors in its torque and bias, where the LSE start
alone fails on a share of the flight world's episodes. The fit judges trial steps by their
cost alone and doubles the accepted ones (`ml.MLSettings.line_search`): the common thrust
scale, the inertia scale and the gyro scale form a long curved valley along which damped
steps creep. A fit that fails says so (converged False) and returns its start, never NaN.

Residual whiteness (`whiteness`, the idea of SIDPAC's ``colores``: Morelli & Klein): under a
model error the output-error residuals are coloured and every bound computed from them is
optimistic. The Ljung–Box portmanteau statistic of each axis's residuals,

    Q = n (n + 2) sum_{tau=1}^{L} rho(tau)^2 / (n - tau),

summed over the three axes, is chi-square with 3 L degrees of freedom for white residuals;
they count as white if its upper-tail probability is above ``MAPSettings.whiteness_level``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy import stats

from massprops_env.core.estimation.ml import (
    MLResult,
    MLSettings,
    best_least_squares_start,
    consistent,
    fit,
    fit_in_turn,
    least_squares_start,
)
from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.fisher import predict
from massprops_env.core.information.posterior import PosteriorBounds, posterior, prior_precision
from massprops_env.core.world.calibration import Priors

START_NAMES = ("ml_bias", "lse")
"""Where a MAP attempt starts: the bias- and torque-augmented ML estimate, or the paper's LSE;
either with nominal calibration (zero) and, from the LSE, zero torque and bias."""

GROWING_WINDOWS = (0.05, 0.1, 0.2, 0.4, 0.7, 1.0)
START_BLOCKS = ("torque", "bias")
"""What the ``ml_bias`` start hands on beside the inertia (and c.m.): its torque and bias,
which carry the jets' and gyro's errors at first (zeroing them starts far further off)."""
START_TOLERANCE = 1e-5
"""The ``ml_bias`` start stops once its steps are below this times each parameter's scale: a
start needs to be near the MAP estimate, not at the ML one."""


@dataclass(frozen=True)
class MAPSettings:
    """How the MAP estimate is started, iterated and checked.

    Attributes:
        schedule: the attempts in order, each (start, growing windows as fractions of the
            record ending in 1.0); a body takes the first attempt that converges with
            residuals at the noise's level (`ml.consistent`).
        max_iterations: Levenberg–Marquardt iterations per window at most.
        tolerance: converged when every parameter's Gauss–Newton step is below this times
            its scale.
        initial_damping: lambda at the start of each window.
        whiteness_lags: L, the autocorrelation lags of the whiteness test.
        whiteness_level: residuals are white if the test's tail probability exceeds this.
    """

    schedule: tuple[tuple[str, tuple[float, ...]], ...] = (
        ("ml_bias", (1.0,)),
        ("lse", GROWING_WINDOWS),
    )
    max_iterations: int = 60
    tolerance: float = 1e-9
    initial_damping: float = 1e-3
    whiteness_lags: int = 20
    whiteness_level: float = 0.01

    def __post_init__(self) -> None:
        schedule = tuple((str(s), tuple(float(w) for w in windows)) for s, windows in self.schedule)
        if not schedule:
            raise ValueError("schedule must name at least one attempt")
        for start, windows in schedule:
            if start not in START_NAMES:
                raise ValueError(f"schedule: unknown start {start!r}; known: {START_NAMES}")
            MLSettings(windows=windows)  # validates the windows
        object.__setattr__(self, "schedule", schedule)
        MLSettings(
            max_iterations=self.max_iterations,
            tolerance=self.tolerance,
            initial_damping=self.initial_damping,
        )  # validates them
        if not (isinstance(self.whiteness_lags, int) and self.whiteness_lags >= 1):
            raise ValueError(
                f"whiteness_lags must be a positive integer, got {self.whiteness_lags!r}"
            )
        if not (math.isfinite(self.whiteness_level) and 0 < self.whiteness_level < 1):
            raise ValueError(f"whiteness_level must lie in (0, 1), got {self.whiteness_level!r}")

    def ml_settings(self, windows: tuple[float, ...]) -> MLSettings:
        """The `ml.MLSettings` of a MAP attempt over ``windows`` (with the line search)."""
        return MLSettings(
            windows, self.max_iterations, self.tolerance, self.initial_damping, line_search=True
        )


@dataclass(frozen=True, eq=False)
class Whiteness:
    """The Ljung–Box test of B bodies' residuals (module docstring).

    Attributes:
        statistic: Q summed over the three axes (B,).
        p_value: its chi-square (3 L degrees of freedom) upper-tail probability (B,).
        white: p_value above the level (B,).
        lags: L.
    """

    statistic: np.ndarray
    p_value: np.ndarray
    white: np.ndarray
    lags: int


def whiteness(residuals, lags: int = 20, level: float = 0.01) -> Whiteness:
    """The Ljung–Box whiteness test of residuals (B, n, 3), rad/s (module docstring)."""
    residuals = np.asarray(residuals, dtype=float)
    if residuals.ndim != 3 or residuals.shape[2] != 3:
        raise ValueError(f"residuals must have shape (B, n, 3), got {residuals.shape}")
    n = residuals.shape[1]
    if not (isinstance(lags, (int, np.integer)) and 1 <= lags < n - 1):
        raise ValueError(f"lags must be an integer in 1..{n - 2}, got {lags!r}")
    if not np.all(np.isfinite(residuals)):
        raise ValueError("residuals contain NaN or inf")
    centred = residuals - residuals.mean(axis=1, keepdims=True)
    power = np.sum(centred**2, axis=1)  # (B, 3)
    q = np.zeros(residuals.shape[0])
    for tau in range(1, lags + 1):
        lagged = np.sum(centred[:, tau:] * centred[:, :-tau], axis=1)
        rho = np.divide(lagged, power, out=np.zeros_like(lagged), where=power > 0)
        q += np.sum(rho**2, axis=1) / (n - tau)
    q *= n * (n + 2)
    p_value = stats.chi2.sf(q, 3 * lags)
    return Whiteness(q, p_value, p_value > level, int(lags))


@dataclass(frozen=True, eq=False)
class MAPResult:
    """MAP estimates of B data sets (leading axis B).

    Attributes:
        model: the calibrated output-error model the estimate's parameters follow.
        theta: the estimate (B, n_params), SI units (the start where the fit failed).
        sd: posterior SDs sqrt(diag J_B^-1) at the estimate (B, n_params): 0 for known
            parameters, the prior's for the jets a body never fired (held at zero), inf where
            the fit failed or J_B is singular.
        converged: the fit reached a stationary point of the cost (B,).
        iterations: Levenberg–Marquardt iterations over every attempt (B,).
        cost: the MAP objective at the estimate (data and penalty), rad^2/s^2 (B,).
        data_cost: its data part, sum_k |y_k - G w_k - b|^2 (B,).
        normalized_cost: data_cost / (3 x samples x noise_sd^2), about 1 for a model that
            explains the data down to the noise (B,).
        posterior: the posterior bounds at the estimate (`information.PosteriorBounds`).
        whiteness: the residuals' whiteness test (`Whiteness`).
        attempt: index into the schedule of the attempt each body took (B,).
    """

    model: OutputErrorModel
    theta: np.ndarray
    sd: np.ndarray
    converged: np.ndarray
    iterations: np.ndarray
    cost: np.ndarray
    data_cost: np.ndarray
    normalized_cost: np.ndarray
    posterior: PosteriorBounds
    whiteness: Whiteness
    attempt: np.ndarray

    @property
    def white(self) -> np.ndarray:
        """The residuals passed the whiteness test (B,)."""
        return self.whiteness.white


def _check(data: GyroData, model: OutputErrorModel) -> None:
    if not data.noise_sd > 0:
        raise ValueError(
            "map needs the gyro noise SD to weigh the priors against the data "
            f"(data.noise_sd > 0, got {data.noise_sd!r})"
        )
    data.check_fit(model)


def _ml_bias_start(
    model: OutputErrorModel, data: GyroData, known_values, settings: MAPSettings
) -> np.ndarray:
    """The start from the bias- and torque-augmented ML estimate (one fit over the whole
    record from the bias-compensated LSE where it is trusted, else the paper's LSE: the first
    of `ml.estimate`'s attempts; the later ones are for data the model explains, which flight
    data are not): its inertia (and c.m.), and its torque and bias where the MAP model has
    them; nominal calibration. Where that fit fails, its LSE start."""
    augmented = OutputErrorModel(
        estimate_com=model.estimate_com,
        known=model.known,
        estimate_torque=True,
        estimate_bias=True,
    )
    lse = best_least_squares_start(augmented, data, known_values)
    loose = MLSettings(
        (1.0,), settings.max_iterations, START_TOLERANCE, settings.initial_damping, line_search=True
    )
    result = fit(augmented, data, lse, loose)
    start = np.zeros((data.batch, model.n_params))
    k = 9 if model.estimate_com else 6
    start[:, :k] = result.theta[:, :k]
    for block in START_BLOCKS:
        if model.has(block):
            start[:, model.index(block)] = result.theta[:, augmented.index(block)]
    return start


def estimate(
    data: GyroData,
    priors: Priors,
    estimate_com: bool = False,
    known: tuple[str, ...] = (),
    known_values=None,
    settings: MAPSettings | None = None,
) -> MAPResult:
    """The MAP estimate of every body of ``data`` under ``priors`` (module docstring).

    Args:
        data: the maneuvers; with jet calibration (a nonzero thrust or misalignment prior)
            they must say which jets fired (``data.jets``).
        priors: the calibration's Gaussian priors; zero SDs are known exactly.
        estimate_com: the c.m. is a parameter too (it needs jet forces in the data).
        known: inertia or c.m. entries held at ``known_values`` (B, len(known)).
        settings: the attempts, iterations and the whiteness test.
    """
    settings = settings or MAPSettings()
    if not isinstance(priors, Priors):
        raise ValueError(f"priors must be a calibration.Priors, got {type(priors).__name__}")
    if not isinstance(data, GyroData):
        raise ValueError(f"data must be a GyroData, got {type(data).__name__}")
    jet_names = data.jets.jet_names if data.jets is not None else ()
    if priors.jets and data.jets is None:
        raise ValueError(
            "map with jet priors needs the jets fired over every interval (GyroData.jets; "
            "calibration.JetFiring.from_commands recovers them from the nominal commands)"
        )
    model = OutputErrorModel.calibrated(priors, jet_names, estimate_com=estimate_com, known=known)
    _check(data, model)
    n_rates = 3 * (data.n_samples - model.first_sample)

    def attempt(schedule, todo: np.ndarray) -> tuple[MLResult, np.ndarray]:
        start_name, windows = schedule
        subset = data.subset(todo)
        values = None if known_values is None else np.asarray(known_values, float)[todo]
        if start_name == "ml_bias":
            start = _ml_bias_start(model, subset, values, settings)
        else:
            start = least_squares_start(model, subset, known_values=values)
        trial = fit(model, subset, start, settings.ml_settings(windows), priors)
        return trial, _consistent(trial, model, subset, priors, n_rates)

    result, taken = fit_in_turn(data.batch, settings.schedule, attempt)
    return _finish(model, data, priors, result, taken, settings)


def _data_cost(model, data, theta) -> tuple[np.ndarray, np.ndarray]:
    """(sum_k |y_k - G w_k - b|^2 (B,), the residuals (B, K+1, 3)) at ``theta``."""
    residuals = data.measured - predict(model, data, theta)
    residuals[:, : model.first_sample] = 0.0
    return np.sum(residuals**2, axis=(1, 2)), residuals


def _consistent(result: MLResult, model, data, priors, n_rates: int) -> np.ndarray:
    """Converged, with the data part of the cost at the noise's level (`ml.consistent`)."""
    penalty = np.sum(data.noise_sd**2 * prior_precision(model, priors) * result.theta**2, axis=1)
    data_only = MLResult(
        result.theta,
        result.sd,
        result.converged,
        result.iterations,
        result.cost - penalty,
        (result.cost - penalty) / (n_rates * data.noise_sd**2),
        result.start,
    )
    return consistent(data_only, n_rates)


def _finish(model, data, priors, result: MLResult, attempt, settings) -> MAPResult:
    theta = result.theta
    data_cost, residuals = _data_cost(model, data, theta)
    bounds = posterior(model, data, theta, priors)
    sd = np.where(result.converged[:, None], bounds.sd, np.inf)
    # Not estimated: known exactly (0), or a jet the body never fired (its prior SD).
    prior = model.prior_sd(priors)
    unfired = ~bounds.free & (np.isfinite(prior) & (prior > 0))[None, :]
    unfired &= result.converged[:, None]
    sd[unfired] = np.broadcast_to(prior, sd.shape)[unfired]
    sd[:, ~np.isin(np.arange(model.n_params), model.free)] = 0.0
    fitted = residuals[:, model.first_sample :]
    n_rates = 3 * fitted.shape[1]
    return MAPResult(
        model=model,
        theta=theta,
        sd=sd,
        converged=result.converged,
        iterations=result.iterations,
        cost=result.cost,
        data_cost=data_cost,
        normalized_cost=data_cost / (n_rates * data.noise_sd**2),
        posterior=bounds,
        whiteness=whiteness(fitted, settings.whiteness_lags, settings.whiteness_level),
        attempt=attempt,
    )


def nees(result: MAPResult, truth, block: slice | None = None) -> np.ndarray:
    """The normalized estimation error squared e^T C^-1 e of each body (B,), e = theta_hat -
    theta over the free parameters of ``block`` (all by default; ``result.model.index(...)``
    names one), C their block of the posterior covariance J_B^-1 at the estimate:
    chi-square with as many degrees of freedom as parameters when the errors are as the
    bound says (inf where the fit failed or J_B is singular).

    Over the whole parameter vector the curved near-null valleys (the common thrust scale
    with the inertia and the gyro scale, each of them bending the others' coordinates) put
    part of the error where the linearized metric is sharp, and the mean exceeds the count
    even for noise-free data; the inertia block and each parameter alone do not."""
    truth = np.asarray(truth, dtype=float)
    if truth.shape != result.theta.shape:
        raise ValueError(f"truth must have shape {result.theta.shape}, got {truth.shape}")
    chosen = np.zeros(result.theta.shape[1], dtype=bool)
    chosen[block if block is not None else slice(None)] = True
    out = np.full(result.theta.shape[0], np.inf)
    for b in range(result.theta.shape[0]):
        free = result.posterior.free[b] & chosen
        if not result.converged[b] or result.posterior.singular[b]:
            continue
        error = (result.theta[b] - truth[b])[free]
        cov = result.posterior.covariance[b][np.ix_(free, free)]
        out[b] = float(error @ np.linalg.solve(cov, error))
    return out
