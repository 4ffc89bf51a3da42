"""The priors' price in the clean world, predicted: what an estimator that models the
calibration under the flight priors must pay when the hardware is in fact perfect.

For the paper's maneuvers on the nominal plant (c.m. known, 0.1 deg/s gyro noise), with the
`flight` preset's error bounds as Gaussian priors: the posterior information J_B = F + P
(`massprops_env.core.information.posterior.posterior`) and, for the linearized MAP estimate
theta_hat = J_B^-1 (J^T r / s^2 + P theta_prior), its error covariance when the calibration
sits exactly at the prior's mean (the clean world): J_B^-1 F J_B^-1. Its inertia block, as a
relative RMS, against the clean Cramér–Rao bound of plain ML (no calibration in the model):
the ratio is what MAP with these priors costs in the clean world, whatever the estimator's
implementation. Prints one row per maneuver.

    python scripts/priors_price.py
"""

from __future__ import annotations

import numpy as np

from massprops.reproduce import (
    FLIGHT_MANEUVERS,
    calibrated_at_nominal,
    flight_priors,
    flight_world_data,
)
from massprops_env.core.information.data import OutputErrorModel
from massprops_env.core.information.fisher import cramer_rao, full_information
from massprops_env.core.information.posterior import posterior


def clean_world_price(name: str) -> dict[str, float]:
    """Maneuver ``name``'s clean Cramér–Rao bound, its posterior bound under the flight priors
    and the linearized MAP's clean-world RMS relative inertia error, percent."""
    data = flight_world_data(name)
    priors = flight_priors()["flight"]
    model, theta = calibrated_at_nominal(priors, data)
    info = full_information(model, data, theta)
    bounds = posterior(model, data, theta, priors, info=info)
    free = np.flatnonzero(bounds.free[0])
    cov = bounds.covariance[0][np.ix_(free, free)]
    fisher = info[0][np.ix_(free, free)] / data.noise_sd**2
    inertia = [int(np.flatnonzero(free == i)[0]) for i in range(6)]  # the inertia is free
    map_cov = (cov @ fisher @ cov)[np.ix_(inertia, inertia)]
    norm = np.linalg.norm(theta[0, :6])
    clean = cramer_rao(OutputErrorModel(), data, theta[:, :6]).crlb_I[0]
    return {
        "crlb_I": float(clean),
        "posterior_I": float(bounds.posterior_I[0]),
        "map_clean_rms_I": float(100.0 * np.sqrt(np.trace(map_cov)) / norm),
    }


def main() -> None:
    print("maneuver   clean crlb_I %  flight posterior_I %  MAP clean-world RMS eps(I) %  / crlb_I")
    for name in FLIGHT_MANEUVERS:
        row = clean_world_price(name)
        print(
            f"{name:<10} {row['crlb_I']:<14.3g} {row['posterior_I']:<21.3g} "
            f"{row['map_clean_rms_I']:<28.3g} {row['map_clean_rms_I'] / row['crlb_I']:.2f}"
        )


if __name__ == "__main__":
    main()
