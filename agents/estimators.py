"""Every estimator on the same recorded episodes: what `massprops evaluate --estimators` runs.

An evaluation rollout with ``record_episode=True`` hands over each episode's gyro samples and
commands (`massprops_env.core.episodes.EpisodeRecording`); here they are estimated afresh by
each named estimator from the core, so every estimator sees exactly the data the policy
produced:

- ``lse``: the paper's least squares (the env's own estimator; same numbers as the env's);
- ``bias_compensated``: the errors-in-variables-corrected LSE with the gyro's noise SD
  (untrusted estimates fall back to the plain LSE, as in the env);
- ``ml``: the output-error maximum-likelihood estimate (`massprops_env.core.ml.estimate`).

Each episode's eps is also divided by its own Cramér–Rao bound (the env's ``crlb_I`` /
``crlb_R`` at the episode's end), the efficiency at a glance.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

ESTIMATORS = ("lse", "bias_compensated", "ml")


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
    """

    eps_I: np.ndarray
    eps_R: np.ndarray | None
    converged: np.ndarray


def estimate_episodes(recordings: Sequence, names: Sequence[str]) -> dict[str, EstimatorEpisodes]:
    """Run each estimator in ``names`` on every recording (grouped by length: an episode that
    hit the rate limit is shorter)."""
    from massprops_env.core.episodes import stack_recordings

    n = len(recordings)
    if n == 0:
        raise ValueError("no recorded episodes to estimate")
    estimate_com = recordings[0].estimate_com
    truth = np.array([r.true_theta for r in recordings])
    out: dict[str, dict[str, np.ndarray]] = {
        name: {"theta": np.zeros((n, 9 if estimate_com else 6)), "ok": np.zeros(n, dtype=bool)}
        for name in names
    }
    lengths: dict[int, list[int]] = {}
    for i, recording in enumerate(recordings):
        lengths.setdefault(recording.measured.shape[0], []).append(i)
    for index in lengths.values():
        data = stack_recordings([recordings[i] for i in index])
        for name in names:
            theta, ok = _estimate(name, data, estimate_com)
            out[name]["theta"][index] = theta
            out[name]["ok"][index] = ok
    results = {}
    for name in names:
        theta = out[name]["theta"]
        eps_i = _relative_error(theta[:, :6], truth[:, :6])
        eps_r = _relative_error(theta[:, 6:9], truth[:, 6:9]) if estimate_com else None
        results[name] = EstimatorEpisodes(eps_i, eps_r, out[name]["ok"])
    return results


def _relative_error(estimate: np.ndarray, truth: np.ndarray) -> np.ndarray:
    from massprops_env.core.estimator import relative_error

    return relative_error(estimate, truth)


def _estimate(name: str, data, estimate_com: bool) -> tuple[np.ndarray, np.ndarray]:
    """(theta (B, 6 or 9), converged (B,)) of one estimator on one batch of equal length."""
    from massprops_env.core.estimator import EstimatorSpec, estimate_batch
    from massprops_env.core.information import OutputErrorModel
    from massprops_env.core.ml import estimate as ml_estimate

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
        return result.theta, ok
    model = OutputErrorModel(estimate_com=estimate_com)
    moved = np.any(data.force != 0.0, axis=(1, 2))  # the c.m. needs a net jet force
    theta = np.zeros((data.batch, model.n_params))
    converged = np.zeros(data.batch, dtype=bool)
    fit = moved if estimate_com else np.ones(data.batch, dtype=bool)
    if fit.any():
        result = ml_estimate(model, data.subset(np.flatnonzero(fit)))
        theta[fit], converged[fit] = result.theta, result.converged
    if not fit.all():  # no information on the c.m.: the LSE's answer, not converged
        rest = np.flatnonzero(~fit)
        theta[rest] = _estimate("lse", data.subset(rest), estimate_com)[0]
    return theta, converged


def _rms(values: np.ndarray) -> float | None:
    return float(np.sqrt(np.mean(values**2))) if values.size else None


def summarize(
    per_estimator: dict[str, EstimatorEpisodes],
    crlb_I: np.ndarray,
    crlb_R: np.ndarray | None,
) -> dict[str, Any]:
    """The JSON-ready summary of one policy: its median bounds and, per estimator, the
    median, RMS and p90 of eps, the RMS of eps / own bound (over episodes with a finite
    bound) and the converged fraction. A median bound that is infinite (the data cannot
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
            "eps_I_over_crlb_rms": _ratio_rms(result.eps_I, crlb_I),
            "eps_R_over_crlb_rms": None,
            "converged_fraction": float(np.mean(result.converged)),
        }
        if result.eps_R is not None and crlb_R is not None:
            entry["eps_R_median"] = float(np.median(result.eps_R))
            entry["eps_R_rms"] = _rms(result.eps_R)
            entry["eps_R_over_crlb_rms"] = _ratio_rms(result.eps_R, crlb_R)
        out["estimators"][name] = entry
    return out


def _finite(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _ratio_rms(eps: np.ndarray, bound: np.ndarray) -> float | None:
    """RMS over episodes of eps / the episode's own bound (finite, positive bounds only)."""
    ok = np.isfinite(bound) & (bound > 0)
    return _rms(eps[ok] / bound[ok]) if ok.any() else None
