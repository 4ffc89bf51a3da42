"""What the information room's tests share (and the engine's planning tests): the SAFER
model, the flight world's priors, gyro data of the paper's maneuvers with and without jet
calibration, and the engine's episode parameters with the posterior followed."""

import math

import numpy as np

from massprops_env.core.engine.params import EpisodeParams
from massprops_env.core.estimation.lse import EstimatorSpec
from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.fisher import predict
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.params import GyroParams
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.physics.simulate import simulate_maneuver
from massprops_env.core.world.calibration import JetFiring, Priors
from massprops_env.core.world.plants import PlantDistribution
from tests.core.flight_data import FLIGHT

MODEL = SaferModel()
NOISE_SD = MODEL.gyro.noise_sd
PRIORS = Priors.from_sources(FLIGHT)
ENGINE_MODEL = SaferModel(gyro=GyroParams(noise_sd=math.radians(0.1)))
"""The engine tests' model: a gyro of 0.1 deg/s noise."""


def maneuver_data(name: str, maneuver=None) -> GyroData:
    """Noise-free gyro data of a paper maneuver (or ``maneuver``) on the nominal plant."""
    record = simulate_maneuver(maneuver or MANEUVERS[name], MODEL.nominal, model=MODEL)
    return GyroData.from_record(record, NOISE_SD)


def true_theta(model: OutputErrorModel, data: GyroData) -> np.ndarray:
    """The nominal plant's parameters of ``model`` for every body of ``data``."""
    return np.tile(MODEL.nominal.theta[: model.n_params], (data.batch, 1))


def calibrated_data(name: str) -> GyroData:
    """`maneuver_data` with the jets fired over every interval (for jet calibration)."""
    record = simulate_maneuver(MANEUVERS[name], MODEL.nominal, model=MODEL)
    return GyroData.from_record(record, NOISE_SD, model=MODEL)


def many_groups_data() -> GyroData:
    """A sequence of 7 distinct jet sets made of 4 jets (the +roll couple, +x, +y): more
    groups than fired jets, so the jets themselves are the response units."""
    roll, x, y = MODEL.jets_of("+roll"), MODEL.jets_of("+x"), MODEL.jets_of("+y")
    sets = [roll, x, y, roll + x, roll + y, x + y, roll + x + y]
    per_interval = []
    for jets in sets:
        per_interval += [jets] * 60 + [()] * 40
    moment, force, _ = MODEL.jet_set_vectors(per_interval)
    k = len(per_interval)
    return GyroData(
        np.zeros((1, k + 1, 3)),
        moment[None],
        force[None],
        MODEL.nominal.com[None],
        MODEL.gyro.dt,
        NOISE_SD,
        jets=JetFiring.from_jet_sets(MODEL, [per_interval]),
    )


def calibrated_theta(model: OutputErrorModel, data: GyroData, seed: int = 1) -> np.ndarray:
    """The nominal plant with calibration errors of the priors' size (random, fixed seed)."""
    theta = np.zeros((1, model.n_params))
    theta[0, : 9 if model.estimate_com else 6] = MODEL.nominal.theta[
        : 9 if model.estimate_com else 6
    ]
    sd = model.prior_sd(PRIORS)
    calibrated = np.isfinite(sd)
    theta[0, calibrated] = sd[calibrated] * np.random.default_rng(seed).normal(
        size=calibrated.sum()
    )
    return theta


def central_difference_jacobian(model, data, theta) -> np.ndarray:
    """dy/dtheta by central differences of `predict` (K+1 x 3, n_params), relative steps
    1e-6 of the inertia's norm and the c.m.'s (the thrusting maneuver's rates are so
    nonlinear in the inertia that 1e-5 leaves truncation errors of 1e-6 in J^T J), 1e-4 of
    each prior SD."""
    sd = model.prior_sd(PRIORS)
    steps = np.where(np.isfinite(sd), 1e-4 * sd, 0.0)
    steps[:6] = 1e-6 * np.linalg.norm(theta[0, :6])
    if model.estimate_com:
        steps[6:9] = 1e-6 * np.linalg.norm(theta[0, 6:9])
    jacobian = np.empty((data.n_samples * 3, model.n_params))
    for j in range(model.n_params):
        up, down = theta.copy(), theta.copy()
        up[0, j] += steps[j]
        down[0, j] -= steps[j]
        jacobian[:, j] = (
            (predict(model, data, up) - predict(model, data, down)) / (2 * steps[j])
        ).ravel()
    return jacobian


def engine_params(estimate_com=False, action_mode="discrete", priors=PRIORS, **overrides):
    """The engine's `EpisodeParams` with the posterior followed under ``priors``: the
    flight world on the nominal plant, recorded, ``overrides`` replacing any field."""
    fields = {
        "model": ENGINE_MODEL,
        "estimator": EstimatorSpec(estimate_com=estimate_com, noise_sd=ENGINE_MODEL.gyro.noise_sd),
        "plants": PlantDistribution(ENGINE_MODEL.nominal),
        "action_mode": action_mode,
        "track_information": True,
        "priors": priors,
        "record_episode": True,
        "errors": FLIGHT,
        **overrides,
    }
    return EpisodeParams(**fields)
