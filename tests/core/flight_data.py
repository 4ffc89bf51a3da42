"""Maneuvers flown by a true plant with drawn jet, gyro and environment errors, recorded as the
env records them (nominal commands beside the true ones): the flight world without the env.

Built from the core's pieces (`errors.draw_errors`, `errors.true_jet_vectors`,
`dynamics.propagate`), so that the estimators' tests do not depend on the env's step kernel.
"""

from __future__ import annotations

import numpy as np

from massprops_env.core.engine.recording import EpisodeRecording
from massprops_env.core.physics.dynamics import propagate
from massprops_env.core.physics.maneuvers import Maneuver
from massprops_env.core.physics.params import MassProperties
from massprops_env.core.physics.safer import COMMAND_NAMES, SaferModel, moment_about_com
from massprops_env.core.world.errors import (
    EpisodeErrors,
    ErrorSources,
    draw_errors,
    quantize,
    true_jet_vectors,
)

MODEL = SaferModel()
FLIGHT = ErrorSources(
    thrust_error=0.05,
    jet_misalignment=np.deg2rad(1.0),
    gyro_bias=np.deg2rad(0.05),
    gyro_scale_error=0.01,
    gyro_misalignment=np.deg2rad(0.5),
    gyro_quantization=np.deg2rad(0.025),
    gravity_gradient_torque=7.6e-5,
    aero_torque=7.0e-4,
    solar_torque=5.0e-6,
)
"""The `flight` preset's bounds in SI units (configs/env/flight.yaml)."""


def command_jet_sets(maneuver: Maneuver, dt: float, model: SaferModel = MODEL) -> list[tuple]:
    """The jets each sample interval of ``maneuver`` fires (K tuples of jet indices)."""
    return [model.jets_of(COMMAND_NAMES[c]) for c in maneuver.command_per_interval(dt)]


def fly_with_errors(
    maneuver: Maneuver,
    seed: int,
    sources: ErrorSources | None = None,
    errors: EpisodeErrors | None = None,
    plant: MassProperties | None = None,
    noise_sd: float | None = None,
    estimate_com: bool = False,
    model: SaferModel = MODEL,
) -> EpisodeRecording:
    """One episode of ``maneuver`` from rest on ``plant`` (nominal by default) whose errors are
    ``errors``, or drawn from ``sources`` with ``np.random.default_rng(seed)`` (after the
    gyro noise, as the env draws them). ``noise_sd`` (rad/s) defaults to the model gyro's.
    """
    plant = plant or model.nominal
    noise_sd = model.gyro.noise_sd if noise_sd is None else float(noise_sd)
    rng = np.random.default_rng(seed)
    dt = model.gyro.dt
    jet_sets = command_jet_sets(maneuver, dt, model)
    k = len(jet_sets)
    noise = noise_sd * rng.standard_normal((k + 1, 3))
    directions = np.array([jet.direction for jet in model.jets])
    positions = np.array([jet.position for jet in model.jets])
    if errors is None and sources is not None and sources.any:
        errors = draw_errors(sources, rng, directions)
    nominal_m, nominal_f, _ = model.jet_set_vectors(jet_sets)
    if errors is None:
        true_m, true_f = nominal_m, nominal_f
        gyro_matrix, bias, torque, quantization = np.eye(3), np.zeros(3), np.zeros(3), 0.0
    else:
        jet_m, jet_f = true_jet_vectors(positions, model.thrust, errors)
        mask = np.zeros((k, len(model.jets)))
        for row, jets in enumerate(jet_sets):
            mask[row, list(jets)] = 1.0
        true_m, true_f = mask @ jet_m, mask @ jet_f
        gyro_matrix, bias, torque = errors.gyro_matrix, errors.gyro_bias, errors.torque
        quantization = errors.quantization
    moment_cm = moment_about_com(true_m, true_f, plant.com) + torque
    rates = np.zeros((k + 1, 3))
    rates[1:] = propagate(np.zeros((1, 3)), plant.inertia[None], moment_cm[None], dt)[0]
    measured = quantize(rates @ gyro_matrix.T + bias + noise, quantization)
    return EpisodeRecording(
        measured=measured,
        moment_origin=nominal_m,
        force=nominal_f,
        inertia=plant.inertia.copy(),
        com=plant.com.copy(),
        dt=dt,
        noise_sd=noise_sd,
        n_substeps=1,
        estimate_com=estimate_com,
        true_moment_origin=true_m,
        true_force=true_f,
        errors=errors,
    )


def errors_from_parameters(model, theta: np.ndarray, safer: SaferModel = MODEL) -> EpisodeErrors:
    """The `EpisodeErrors` whose jets, gyro and torque are the calibration parameters of
    ``theta`` (n_params,) of the calibrated output-error ``model`` (zero where it has none):
    jet j's force T [(1 + s_j) d_j + a_j1 u_j1 + a_j2 u_j2] as thrust factor and direction,
    G = I + D, the bias b and the torque d."""
    from massprops_env.core.world.calibration import perpendicular_basis

    directions = np.array([jet.direction for jet in safer.jets])
    factor, direction = np.ones(len(safer.jets)), directions.copy()
    if model.jet_names:
        jets = theta[model.index("jets")].reshape(-1, 3)
        basis = np.array([perpendicular_basis(d) for d in directions])
        force = (1.0 + jets[:, :1]) * directions + np.einsum("jk,jkc->jc", jets[:, 1:], basis)
        factor = np.linalg.norm(force, axis=1)
        direction = force / factor[:, None]
    gyro = np.eye(3)
    if model.estimate_gyro_matrix:
        gyro = gyro + theta[model.index("gyro_matrix")].reshape(3, 3)
    bias = theta[model.index("bias")] if model.estimate_bias else np.zeros(3)
    torque = theta[model.index("torque")] if model.estimate_torque else np.zeros(3)
    return EpisodeErrors(factor, direction, gyro, np.array(bias), 0.0, np.array(torque))
