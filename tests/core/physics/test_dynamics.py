"""Eq. 1 integration: an independent high-accuracy integrator, conservation laws, zero input."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from massprops_env.core.physics.dynamics import angular_momentum, kinetic_energy, propagate
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.physics.simulate import simulate_maneuver

NOMINAL = SaferModel().nominal


def _dop853_reference(inertia, moments, dt):
    """Eq. 1 by scipy's DOP853 at rtol 1e-12, restarted at every sample (jets switch there)."""
    inertia_inv = np.linalg.inv(inertia)
    w = np.zeros(3)
    out = [w]
    for moment in moments:
        sol = solve_ivp(
            lambda _t, w, m=moment: inertia_inv @ (m - np.cross(w, inertia @ w)),
            (0.0, dt),
            w,
            method="DOP853",
            rtol=1e-12,
            atol=1e-14,
        )
        w = sol.y[:, -1]
        out.append(w)
    return np.array(out)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(MANEUVERS))
def test_rk4_agrees_with_dop853_on_the_paper_maneuvers(name):
    record = simulate_maneuver(MANEUVERS[name], NOMINAL)
    reference = _dop853_reference(NOMINAL.inertia, record.moment_cm[0], record.dt)
    error = np.abs(record.true_rates[0] - reference).max() / np.abs(reference).max()
    assert error < 1e-8


@pytest.mark.parametrize("w0", [[0.5, 0.3, -0.4], [0.05, 0.6, 0.1], [0.9, 0.1, 0.1]])
def test_coast_conserves_energy_and_momentum_magnitude(w0):
    w0 = np.array([w0])
    rates = propagate(w0, NOMINAL.inertia[None], np.zeros((1, 3000, 3)), dt=0.02)[0]  # 60 s
    energy = kinetic_energy(rates, NOMINAL.inertia)
    momentum = np.linalg.norm(angular_momentum(rates, NOMINAL.inertia), axis=-1)
    assert np.abs(energy / kinetic_energy(w0[0], NOMINAL.inertia) - 1).max() < 1e-10
    h0 = np.linalg.norm(angular_momentum(w0[0], NOMINAL.inertia))
    assert np.abs(momentum / h0 - 1).max() < 1e-10
    # The rates do move (a generic spin tumbles), so conservation is not trivially met.
    assert np.ptp(rates, axis=0).max() > 0.01


def test_no_jets_from_rest_stays_at_rest():
    rates = propagate(
        np.zeros((2, 3)), np.stack([NOMINAL.inertia] * 2), np.zeros((2, 500, 3)), 0.02
    )
    assert np.all(rates == 0.0)


def test_constant_moment_about_a_principal_axis_spins_up_linearly():
    inertia = np.diag([10.0, 20.0, 30.0])
    moment = np.zeros((1, 100, 3))
    moment[..., 1] = 2.0
    rates = propagate(np.zeros((1, 3)), inertia[None], moment, dt=0.01)[0]
    t = np.arange(1, 101) * 0.01
    np.testing.assert_allclose(rates[:, 1], 2.0 / 20.0 * t, rtol=1e-13)
    assert np.all(rates[:, [0, 2]] == 0.0)


def test_batch_equals_bodies_one_by_one():
    rng = np.random.default_rng(3)
    inertia = np.stack([NOMINAL.inertia, np.diag([30.0, 40.0, 50.0]), NOMINAL.inertia * 1.3] * 12)
    w0 = rng.normal(size=(inertia.shape[0], 3)) * 0.3
    moments = rng.normal(size=(inertia.shape[0], 40, 3))
    together = propagate(w0, inertia, moments, 0.02)  # parallel kernel (B >= 32)
    for b in range(inertia.shape[0]):
        alone = propagate(w0[b : b + 1], inertia[b : b + 1], moments[b : b + 1], 0.02)
        np.testing.assert_array_equal(together[b], alone[0])


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"w0": np.zeros((1, 2))}, "w0 must have shape"),
        ({"inertia": np.zeros((2, 3, 3))}, "inertia must have shape"),
        ({"moments": np.zeros((1, 5, 2))}, "moments must have shape"),
        ({"n_substeps": 0}, "n_substeps"),
        ({"dt": -0.02}, "dt must be positive"),
    ],
)
def test_bad_arguments_are_named(kwargs, message):
    args = {
        "w0": np.zeros((1, 3)),
        "inertia": NOMINAL.inertia[None],
        "moments": np.zeros((1, 5, 3)),
        "dt": 0.02,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=message):
        propagate(**args)


# ----------------------------------------------------------------------------------------------
# Sensitivities
# ----------------------------------------------------------------------------------------------


def _simulate_with_parameters(params, moments_origin, forces, dt, n_substeps, sensitivities):
    """Rates after each interval for params = [I (6), R (3), tau (3), w0 (3)]; with
    ``sensitivities`` also dw/dparams by `rk4_sensitivity_sample`."""
    from massprops_env.core.physics.dynamics import (
        Held,
        Integration,
        RigidBody,
        VariationalState,
        rk4_sample,
        rk4_sensitivity_sample,
    )
    from massprops_env.core.physics.params import theta_to_inertia

    inertia = theta_to_inertia(params[:6])
    inertia_inv = np.linalg.inv(inertia)
    com, torque, w = params[6:9], params[9:12], params[12:15].copy()
    sens = np.zeros((3, 15))
    sens[:, 12:] = np.eye(3)
    momentum, work, out = inertia @ sens, np.zeros((4, 3, 18)), np.zeros(3)
    rates, jacobians = [], []
    for m_origin, force in zip(moments_origin, forces, strict=True):
        moment = m_origin - np.cross(com, force) + torque
        if sensitivities:
            rk4_sensitivity_sample(
                VariationalState(w, momentum),
                RigidBody(inertia, inertia_inv),
                Held(moment, force, np.eye(3)),
                Integration(dt, n_substeps),
                3,
                out,
                sens,
                work,
            )
        else:
            rk4_sample(w, inertia, inertia_inv, moment, dt, n_substeps, out)
            w = out.copy()
        rates.append(out.copy())
        jacobians.append(sens.copy())
    return np.array(rates), np.array(jacobians)


def _sensitivity_case():
    rng = np.random.default_rng(7)
    from massprops_env.core.physics.params import inertia_to_theta

    params = np.concatenate(
        [inertia_to_theta(NOMINAL.inertia), NOMINAL.com, [7e-4, -3e-4, 5e-4], [0.1, -0.2, 0.3]]
    )
    moments, forces = rng.normal(0, 2.0, (150, 3)), rng.normal(0, 3.6, (150, 3))
    return params, moments, forces


def test_sensitivities_match_central_differences_of_the_simulator():
    """Every column (inertia entries, c.m., torque, initial rates) against central
    differences with 1e-4 relative steps."""
    params, moments, forces = _sensitivity_case()
    _, analytic = _simulate_with_parameters(params, moments, forces, 0.02, 2, True)
    for j in range(params.size):
        step = 1e-4 * max(abs(params[j]), 1e-2)
        up, down = params.copy(), params.copy()
        up[j] += step
        down[j] -= step
        numeric = (
            _simulate_with_parameters(up, moments, forces, 0.02, 2, False)[0]
            - _simulate_with_parameters(down, moments, forces, 0.02, 2, False)[0]
        ) / (2 * step)
        scale = np.abs(analytic[:, :, j]).max()
        assert scale > 0
        assert np.abs(numeric - analytic[:, :, j]).max() < 1e-6 * scale, j


def test_rates_integrated_with_their_sensitivities_are_the_rk4_rates():
    params, moments, forces = _sensitivity_case()
    with_sens, _ = _simulate_with_parameters(params, moments, forces, 0.02, 2, True)
    plain, _ = _simulate_with_parameters(params, moments, forces, 0.02, 2, False)
    np.testing.assert_allclose(with_sens, plain, rtol=1e-13, atol=1e-15)
