"""What a body observes after each interval: the entries' names and bounds, and the compiled
function that writes them.

The observation is [w_last (3), w_mean (3), elapsed fraction, propellant-left fraction] and,
with the estimator observed, [log10 cond(Phi) scaled, the estimates (P), their SDs (P)]
relative to the nominal parameter norms.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from massprops_env.core.engine.params import EpisodeParams

OBS_RATE_BOUND = 2.0
"""Rates are observed as w / rate limit, clipped to +-2."""
OBS_ESTIMATE_BOUND = 5.0
"""Normalized estimates and SDs are clipped to +-5."""

# Where each part of the observation starts.
OBS_RATES = 0
"""The last and the mean gyro sample of the interval (6 entries)."""
OBS_ELAPSED = 6
OBS_PROPELLANT = 7
OBS_COND = 8
OBS_ESTIMATES = 9
"""The estimates (P entries), then their SDs (P)."""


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


@njit(cache=True, inline="always")
def observe_body(b, consts, theta_scale, body, estimates, obs):
    """Body ``b``'s observation (see `observation_names`) into ``obs`` (n_obs,), the
    estimates relative to ``theta_scale`` (`state.StepTables.theta_scale`)."""
    rate_limit = consts.rate_limit
    rates_obs = body.rates_obs
    k = OBS_RATES
    for which in range(2):  # `state.RATES_LAST`, then `state.RATES_MEAN`
        for c in range(3):
            v = rates_obs[b, which, c] / rate_limit
            obs[k] = min(max(v, -OBS_RATE_BOUND), OBS_RATE_BOUND)
            k += 1
    obs[OBS_ELAPSED] = body.steps[b] / consts.max_steps
    budget = consts.jet_budget
    left = min(max(1.0 - body.jet_seconds[b] / budget, 0.0), 1.0) if budget > 0 else 0.0
    obs[OBS_PROPELLANT] = left
    if consts.observe_estimator:
        cap = consts.log_cond_cap
        obs[OBS_COND] = min(np.log10(estimates.cond[b]), cap) / cap
        n = estimates.theta_hat.shape[1]
        scale = theta_scale
        for i in range(n):
            v = estimates.theta_hat[b, i] / scale[i]
            obs[OBS_ESTIMATES + i] = min(max(v, -OBS_ESTIMATE_BOUND), OBS_ESTIMATE_BOUND)
            obs[OBS_ESTIMATES + n + i] = min(
                estimates.theta_sd[b, i] / scale[i], OBS_ESTIMATE_BOUND
            )
