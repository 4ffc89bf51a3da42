"""Every estimator on the same recorded episodes: what `massprops evaluate --estimators` runs.

An evaluation rollout with ``record_episode=True`` hands over each episode's gyro samples and
commands (`massprops_env.core.engine.recording.EpisodeRecording`); here they are estimated afresh by
each named estimator from the core, so every estimator sees exactly the data the policy
produced:

- ``lse``: the paper's least squares (the env's own estimator; same numbers as the env's);
- ``bias_compensated``: the errors-in-variables-corrected LSE with the gyro's noise SD
  (untrusted estimates fall back to the plain LSE, as in the env);
- ``ml``: the output-error maximum-likelihood estimate
  (`massprops_env.core.estimation.ml.estimate`);

and, for a true plant with errors the nominal model lacks (`massprops_env.core.world.errors`):

- ``lse_bias``, ``bias_compensated_bias``: the same with a constant gyro bias estimated
  jointly (`massprops_env.core.estimation.augmented.estimate_with_bias`);
- ``ml_bias``: the ML estimate with a constant gyro bias and a constant disturbance torque
  as parameters too;
- ``lse_commands``: inertia, gyro bias and every fired command's moment at once
  (`massprops_env.core.estimation.augmented.estimate_command_moments`; inertia-only): I's scale is
  then the nominal thrust's assumption, but its shape and each command's I^-1 m are
  measured;
- ``map``: the maximum a posteriori estimate with the calibration parameters (each fired
  jet's thrust scale and misalignment, the gyro matrix, the bias, a constant torque) under
  Gaussian priors (`massprops_env.core.estimation.map`): by default the priors of the world
  the episodes were flown in (``world``, its error bounds), or any ``priors`` (a preset name such as
  ``flight``, or a `massprops_env.core.world.calibration.Priors`), so that a flight computer can
  assume its hardware specification in any world. The jets each interval fired are
  recovered from its nominal commands. Beside its eps it reports each episode's posterior
  bounds at the true plant (`massprops_env.core.information.posterior.posterior`: posterior_I,
  posterior_shape, posterior_R, posterior_Iinv_m) under those priors, and whether its
  residuals are white.

Beside eps(I) (and eps(R)) each estimator is scored on the two errors that separate the
causes: eps(shape), the error of I / trace(I), and eps(I^-1 m), the RMS relative error of
the angular acceleration I^-1 m_c of every command the episode fired, against the true
plant's (true jets, true c.m.); the estimate's is its inertia with the nominal moments
(about its c.m. estimate in the full env), or its own moments for ``lse_commands``.

Each episode's eps is also divided by its own Cramér–Rao bound (the env's ``crlb_I`` /
``crlb_R`` at the episode's end), the efficiency at a glance, and for ``map`` by its
posterior bound.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from massprops_env.config import ESTIMATORS as ENV_ESTIMATORS
from massprops_env.core.estimation.metrics import (
    acceleration_error,
    relative_error,
    shape_error,
)
from massprops_env.core.information.posterior import POSTERIOR_FIGURES

BASE_ESTIMATORS = (*ENV_ESTIMATORS, "ml")
"""The estimators of the idealised world (no jet, gyro or environment errors): the env's own
(`massprops_env.config.ESTIMATORS`, the ones an episode can run online) and the ML."""
ESTIMATORS = (
    *BASE_ESTIMATORS,
    "lse_bias",
    "bias_compensated_bias",
    "ml_bias",
    "lse_commands",
    "map",
)
"""Every estimator an evaluation can run on recorded episodes (``--estimators``)."""
CALIBRATED_ESTIMATORS = ("map",)
"""The estimators that take priors on the calibration (and report posterior bounds)."""


def parse_estimators(text: str) -> tuple[str, ...]:
    """Comma-separated estimator names, in order, each once; ValueError naming an unknown."""
    names = tuple(dict.fromkeys(s.strip() for s in str(text).split(",") if s.strip()))
    if not names:
        raise ValueError(f"--estimators {text!r}: name at least one of {', '.join(ESTIMATORS)}")
    for name in names:
        if name not in ESTIMATORS:
            raise ValueError(f"unknown estimator {name!r}; known: {', '.join(ESTIMATORS)}")
    return names


@dataclass(frozen=True, eq=False)
class EstimatorEpisodes:
    """One estimator's outcome on N episodes.

    Attributes:
        eps_I, eps_R: relative errors, percent (N,) (eps_R None without the c.m.).
        converged: the estimate is what the estimator means to give (LSE: full rank;
            bias-compensated: trusted; ML: converged) (N,).
        eps_shape: relative error of I / trace(I), percent (N,).
        eps_Iinv_m: RMS relative error of the fired commands' I^-1 m, percent (N,); NaN
            for an episode that fired nothing (left out of every statistic).
        posterior_I, posterior_shape, posterior_R, posterior_Iinv_m: the posterior bounds of
            the episode's data at its true plant under the estimator's priors, percent (N,)
            (inf where singular; posterior_R None without the c.m.); None for estimators
            without priors.
        white: the estimate's residuals passed the whiteness test (N,); None if not tested.
    """

    eps_I: np.ndarray
    eps_R: np.ndarray | None
    converged: np.ndarray
    eps_shape: np.ndarray | None = None
    eps_Iinv_m: np.ndarray | None = None
    posterior_I: np.ndarray | None = None
    posterior_shape: np.ndarray | None = None
    posterior_R: np.ndarray | None = None
    posterior_Iinv_m: np.ndarray | None = None
    white: np.ndarray | None = None


def resolve_priors(priors):
    """The `massprops_env.core.world.calibration.Priors` that ``priors`` names: a preset name
    (``configs/env/<name>.yaml``'s error bounds, e.g. "flight"), an
    `massprops_env.core.world.errors.ErrorSources` (a world's bounds) or a `Priors` itself.
    ValueError naming an unknown preset or anything else."""
    from massprops_env.core.world.calibration import Priors
    from massprops_env.core.world.errors import ErrorSources

    if isinstance(priors, Priors):
        return priors
    if isinstance(priors, ErrorSources):
        return Priors.from_sources(priors)
    if isinstance(priors, str):
        from massprops_env.config import EnvConfig, error_preset

        return Priors.from_sources(EnvConfig(**error_preset(priors)).error_sources())
    raise ValueError(
        f"priors must be a preset name, an ErrorSources or a Priors, got {type(priors).__name__}"
    )


def _world_priors(recordings: Sequence, priors, world):
    """The priors of a calibrated estimator: ``priors`` if given, else the world's
    (``world``: its ErrorSources), else, for episodes flown without any error, none at all
    (the clean world's); ValueError where neither says what the errors may be."""
    from massprops_env.core.world.calibration import Priors

    if priors is not None:
        return resolve_priors(priors)
    if world is not None:
        return resolve_priors(world)
    if all(r.errors is None for r in recordings):
        return Priors()
    raise ValueError(
        "estimator 'map' needs priors: these episodes were flown with drawn errors, and the "
        "recordings do not say what bounds they were drawn within; pass world= (the env's "
        "ErrorSources) or priors= (a preset name such as 'flight', or a Priors)"
    )


def estimate_episodes(
    recordings: Sequence, names: Sequence[str], priors=None, world=None
) -> dict[str, EstimatorEpisodes]:
    """Run each estimator in ``names`` on every recording (grouped by length: an episode that
    hit the rate limit is shorter).

    Args:
        priors: the calibrated estimators' priors (`resolve_priors`: a preset name, an
            ErrorSources or a Priors); by default the world's.
        world: the bounds of the errors the episodes were flown with (an ErrorSources), for
            the default priors; not needed for episodes flown without errors.
    """
    from massprops_env.core.engine.recording import stack_recordings
    from massprops_env.core.estimation.augmented import command_groups

    n = len(recordings)
    if n == 0:
        raise ValueError("no recorded episodes to estimate")
    calibrated_priors = None
    if any(name in CALIBRATED_ESTIMATORS for name in names):
        calibrated_priors = _world_priors(recordings, priors, world)
    estimate_com = recordings[0].estimate_com
    if "lse_commands" in names and estimate_com:
        raise ValueError(
            "estimator 'lse_commands' estimates every command's moment, which absorbs the "
            "c.m.: it has no full (c.m.-estimating) form; use it in the inertia env"
        )
    truth = np.array([r.true_theta for r in recordings])
    out: dict[str, dict[str, np.ndarray]] = {
        name: {
            "theta": np.zeros((n, 9 if estimate_com else 6)),
            "ok": np.zeros(n, dtype=bool),
            "accel": np.full(n, np.nan),
            **(
                {field: np.full(n, np.inf) for field in POSTERIOR_FIELDS}
                | {"white": np.zeros(n, dtype=bool)}
                if name in CALIBRATED_ESTIMATORS
                else {}
            ),
        }
        for name in names
    }
    lengths: dict[int, list[int]] = {}
    for i, recording in enumerate(recordings):
        lengths.setdefault(recording.measured.shape[0], []).append(i)
    for index in lengths.values():
        batch = [recordings[i] for i in index]
        data = stack_recordings(batch)
        groups = command_groups(data)
        true_inertia = np.array([r.inertia for r in batch])
        true_moments = _true_moments(batch, groups)
        for name in names:
            if name in CALIBRATED_ESTIMATORS:
                theta, ok, moments, extra = _estimate_map(
                    batch, data, estimate_com, groups, calibrated_priors
                )
                for field, values in extra.items():
                    out[name][field][index] = values
            else:
                theta, ok, moments = _estimate(name, data, estimate_com, groups)
            out[name]["theta"][index] = theta
            out[name]["ok"][index] = ok
            out[name]["accel"][index] = _acceleration_errors(
                theta, moments, groups, data.com, true_inertia, true_moments
            )
    return {name: _scored(name, out[name], truth, estimate_com) for name in names}


def _scored(name: str, out: dict, truth: np.ndarray, estimate_com: bool) -> EstimatorEpisodes:
    """One estimator's `EstimatorEpisodes` from its collected estimates ``out`` (theta, ok,
    accel and, with priors, the posterior fields and white) against the true ``truth``."""
    theta = out["theta"]
    eps_i = relative_error(theta[:, :6], truth[:, :6])
    eps_r = relative_error(theta[:, 6:9], truth[:, 6:9]) if estimate_com else None
    extra = {}
    if name in CALIBRATED_ESTIMATORS:
        extra = {field: out[field] for field in (*POSTERIOR_FIELDS, "white")}
        if not estimate_com:
            extra["posterior_R"] = None
    return EstimatorEpisodes(
        eps_i, eps_r, out["ok"], shape_error(theta, truth), out["accel"], **extra
    )


POSTERIOR_FIELDS = POSTERIOR_FIGURES


def _estimate_map(recordings: Sequence, data, estimate_com: bool, groups, priors):
    """`map` on one batch of equal length: (theta (B, 6 or 9), converged (B,), the command
    groups' estimated moments about the estimated c.m. (B, C, 3), and per episode its
    posterior bounds at the true plant and whether its residuals are white). Without a net
    jet force the c.m. has no information: the LSE's answer there, not converged, and an
    infinite bound."""
    from massprops_env.core.estimation import map as map_estimator
    from massprops_env.core.information.posterior import bound_targets, posterior
    from massprops_env.core.physics.safer import SaferModel
    from massprops_env.core.world.calibration import JetFiring, calibration_values

    model = SaferModel()
    jets = JetFiring.from_commands(model, data.moment_origin, data.force)
    data = dataclasses.replace(data, jets=jets)
    k = 9 if estimate_com else 6
    theta = np.zeros((data.batch, k))
    converged = np.zeros(data.batch, dtype=bool)
    moments = np.zeros(groups.moment_origin.shape)
    extra = {field: np.full(data.batch, np.inf) for field in POSTERIOR_FIELDS}
    extra["white"] = np.zeros(data.batch, dtype=bool)
    moved = np.any(data.force != 0.0, axis=(1, 2))
    fit = np.flatnonzero(moved if estimate_com else np.ones(data.batch, dtype=bool))
    if fit.size:
        subset = data.subset(fit)
        result = map_estimator.estimate(subset, priors, estimate_com=estimate_com)
        theta[fit], converged[fit] = result.theta[:, :k], result.converged
        extra["white"][fit] = result.white
        truth = np.array(
            [
                result.model.theta_of(
                    recordings[i].true_theta, calibration_values(recordings[i].errors, model)
                )
                for i in fit
            ]
        )
        bounds = posterior(result.model, subset, truth, priors)
        for field in POSTERIOR_FIELDS:
            value = getattr(bounds, field)
            if value is not None:
                extra[field][fit] = value
        targets_of = bound_targets(result.model, subset, result.theta)
        for row, targets in zip(fit, targets_of, strict=True):
            moments[row] = _aligned_moments(targets, jets.commands(), row, groups)
    rest = np.flatnonzero(~np.isin(np.arange(data.batch), fit))
    if rest.size:  # no information on the c.m.: the LSE's answer, not converged
        theta[rest] = _estimate("lse", data.subset(rest), estimate_com)[0]
    return theta, converged, moments, extra


def _aligned_moments(targets, commands, b: int, groups) -> np.ndarray:
    """The estimate's moments of the firing's groups, in the order of `command_groups`
    (matched by their nominal moment and force) (C, 3)."""
    nominal_m, nominal_f = commands
    out = np.zeros(groups.moment_origin.shape[1:])
    for c in np.flatnonzero(groups.valid[b]):
        pair = np.concatenate([groups.moment_origin[b, c], groups.force[b, c]])
        table = np.concatenate([nominal_m[b], nominal_f[b]], axis=1)
        match = int(np.argmin(np.abs(table - pair).max(axis=1)))
        out[c] = targets.group_moment[match]
    return out


def _true_moments(recordings: Sequence, groups) -> np.ndarray:
    """Each command group's true moment about the true c.m., M - R x F of the true jets
    (B, C, 3) N m (0 for padding)."""
    from massprops_env.core.physics.safer import moment_about_com

    moments = np.zeros(groups.moment_origin.shape)
    for b, r in enumerate(recordings):
        true_m = r.true_moment_origin if r.true_moment_origin is not None else r.moment_origin
        true_f = r.true_force if r.true_force is not None else r.force
        for c in np.flatnonzero(groups.valid[b]):
            fired = groups.labels[b] == c
            # the same nominal command always fires the same true jets in an episode
            moments[b, c] = moment_about_com(
                true_m[fired].mean(axis=0), true_f[fired].mean(axis=0), r.com
            )
    return moments


def _acceleration_errors(theta, moments, groups, com, true_inertia, true_moments) -> np.ndarray:
    """eps(I^-1 m) per body (`massprops_env.core.estimation.metrics.acceleration_error`),
    percent: the estimate's inertia with its own moments about the c.m. (``moments``) or the
    nominal ones about its c.m.; NaN where nothing fired, 100 % for a singular estimate."""
    from massprops_env.core.physics.params import theta_to_inertia
    from massprops_env.core.physics.safer import moment_about_com

    inertia = theta_to_inertia(theta[:, :6])
    if moments is None:
        centre = theta[:, 6:9] if theta.shape[1] == 9 else com
        moments = moment_about_com(groups.moment_origin, groups.force, centre[:, None])
    out = np.full(theta.shape[0], np.nan)
    fired = groups.valid.any(axis=1)
    singular = fired & (np.linalg.matrix_rank(inertia) < 3)
    out[singular] = 100.0
    scored = np.flatnonzero(fired & ~singular)
    if scored.size:
        out[scored] = acceleration_error(
            inertia[scored],
            moments[scored],
            true_inertia[scored],
            true_moments[scored],
            groups.valid[scored],
        )
    return out


def _estimate(name: str, data, estimate_com: bool, groups=None):
    """(theta (B, 6 or 9), converged (B,), the command groups' moments about the c.m.
    (B, C, 3) if the estimator estimates them, else None) of one estimator on one batch of
    equal length."""
    from massprops_env.core.estimation.augmented import (
        command_groups,
        estimate_command_moments,
        estimate_with_bias,
    )
    from massprops_env.core.estimation.lse import EstimatorSpec, estimate_batch
    from massprops_env.core.estimation.ml import estimate as ml_estimate
    from massprops_env.core.information.data import OutputErrorModel

    if name in ("lse_bias", "bias_compensated_bias"):
        result = estimate_with_bias(data, estimate_com, compensate=name != "lse_bias")
        return result.theta, result.ok, None
    if name == "lse_commands":
        # a body that fired nothing has no command to estimate: the LSE's answer, not ok
        groups = command_groups(data) if groups is None else groups
        theta, ok, _ = _estimate("lse", data, estimate_com)
        ok = np.zeros(data.batch, dtype=bool)
        moments = np.zeros(groups.moment_origin.shape)
        fired = np.flatnonzero(groups.valid.any(axis=1))
        if fired.size:
            result = estimate_command_moments(data.subset(fired), estimate_bias=True)
            n = result.moments.shape[1]
            theta[fired], ok[fired], moments[fired, :n] = result.theta, result.ok, result.moments
        return theta, ok, moments
    if name in ("lse", "bias_compensated"):
        compensate = name == "bias_compensated"
        spec = EstimatorSpec(
            estimate_com=estimate_com,
            compensate_bias=compensate,
            noise_sd=data.noise_sd if compensate else 0.0,
        )
        moment = data.estimator_moment(estimate_com)
        result = estimate_batch(spec, data.dt, data.measured, moment, data.force)
        ok = result.compensated if compensate else ~result.rank_deficient
        return result.theta, ok, None
    augmented = name == "ml_bias"
    model = OutputErrorModel(
        estimate_com=estimate_com, estimate_torque=augmented, estimate_bias=augmented
    )
    moved = np.any(data.force != 0.0, axis=(1, 2))  # the c.m. needs a net jet force
    theta = np.zeros((data.batch, model.n_params))
    converged = np.zeros(data.batch, dtype=bool)
    fit = moved if estimate_com else np.ones(data.batch, dtype=bool)
    if fit.any():
        result = ml_estimate(model, data.subset(np.flatnonzero(fit)))
        theta[fit], converged[fit] = result.theta, result.converged
    if not fit.all():  # no information on the c.m.: the LSE's answer, not converged
        rest = np.flatnonzero(~fit)
        k = 9 if estimate_com else 6
        theta[rest, :k] = _estimate("lse", data.subset(rest), estimate_com)[0]
    return theta[:, : 9 if estimate_com else 6], converged, None


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values**2))) if values.size else None


def summarize(
    per_estimator: dict[str, EstimatorEpisodes],
    crlb_I: np.ndarray,
    crlb_R: np.ndarray | None,
) -> dict[str, Any]:
    """The JSON-ready summary of one policy: its median bounds and, per estimator, the
    median, RMS and p90 of eps, the RMS of eps / own bound (over episodes with a finite
    bound) and the converged fraction; for an estimator with priors also its median
    posterior bounds, the RMS of eps(I) and eps(shape) over them and the fraction of
    episodes with white residuals. A median bound that is infinite (the data cannot
    determine every parameter) is None."""
    out: dict[str, Any] = {
        "crlb_I_median": _finite(np.median(crlb_I)),
        "crlb_R_median": None if crlb_R is None else _finite(np.median(crlb_R)),
        "estimators": {},
    }
    for name, result in per_estimator.items():
        entry = {
            "eps_I_median": float(np.median(result.eps_I)),
            "eps_I_rms": _rms(result.eps_I),
            "eps_I_p90": float(np.percentile(result.eps_I, 90)),
            "eps_R_median": None,
            "eps_R_rms": None,
            "eps_I_over_crlb_rms": ratio_rms(result.eps_I, crlb_I),
            "eps_R_over_crlb_rms": None,
            "converged_fraction": float(np.mean(result.converged)),
        }
        if result.eps_R is not None and crlb_R is not None:
            entry["eps_R_median"] = float(np.median(result.eps_R))
            entry["eps_R_rms"] = _rms(result.eps_R)
            entry["eps_R_over_crlb_rms"] = ratio_rms(result.eps_R, crlb_R)
        if result.posterior_I is not None:
            entry.update(_posterior_summary(result))
        out["estimators"][name] = entry
    return out


POSTERIOR_KEYS = (
    "posterior_I_median",
    "posterior_shape_median",
    "posterior_R_median",
    "eps_I_over_posterior_rms",
    "eps_shape_over_posterior_rms",
    "eps_R_over_posterior_rms",
    "white_fraction",
)
"""What `summarize` adds for an estimator with priors."""


def _posterior_summary(result: EstimatorEpisodes) -> dict[str, Any]:
    posterior_r = result.posterior_R
    return {
        "posterior_I_median": _finite(np.median(result.posterior_I)),
        "posterior_shape_median": _finite(np.median(result.posterior_shape)),
        "posterior_R_median": None if posterior_r is None else _finite(np.median(posterior_r)),
        "eps_I_over_posterior_rms": ratio_rms(result.eps_I, result.posterior_I),
        "eps_shape_over_posterior_rms": ratio_rms(result.eps_shape, result.posterior_shape),
        "eps_R_over_posterior_rms": (
            None
            if posterior_r is None or result.eps_R is None
            else ratio_rms(result.eps_R, posterior_r)
        ),
        "white_fraction": float(np.mean(result.white)),
    }


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def ratio_rms(eps: np.ndarray, bound: np.ndarray) -> float | None:
    """RMS over episodes of eps / the episode's own bound (finite, positive bounds only)."""
    ok = np.isfinite(bound) & (bound > 0)
    return _rms(eps[ok] / bound[ok]) if ok.any() else None
