"""The compiled passes over one body's gyro data at given parameters: the simulated rates,
the residuals and the sensitivities S_k = dy_k/dtheta, with J^T J and J^T r.

S_k = dy_k/dtheta. The dynamic columns come from `dynamics.rk4_sensitivity_sample` (the exact
derivatives of the RK4 rates); the output-side ones are analytic: dy_k/dD_rc = e_r w_c(t_k),
dy_k/db = I_3, and the dynamic ones are G dw/dtheta. The jets' columns are not integrated one
by one: the variational equations (and their RK4) are linear in the forcing, and parameter p
of jet j forces the moment by the constant vector g_p = (r_j - R) x dF_j/dp while j fires.
So with Z_u the 3x3 response of w to a unit moment held whenever the *response unit* u is
active (a command group: the intervals with one jet set; or a single jet: whenever it fires),

    dw_k/dp = sum_{u containing j} Z_u(t_k) g_p,

exactly, and only 3 columns per unit are integrated (units are the groups when there are no
more groups than fired jets, else the fired jets). The constant torque's columns are the
response to a moment held always. The information is then assembled from sums over the
samples of products of these few columns (`sums`).

Used by `fisher` (the information kernel), `posterior` (`inertia_of`, `group_commands`) and
`running_posterior` (`jet_forcing_at`) here, by `estimation.ml` (`evaluate_pass` in the fit),
by `engine.kernel` (`integrate_with_sensitivities`: the env's information of the data so
far) and by the greedy planners' scorers (`sensitivity_rollout`, agents/greedy_scorers.py).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from massprops_env.core.information.sums import (
    GRAM_BLOCK,
    InformationSums,
    add_gram,
    add_rates,
    block_offsets,
    information_from_sums,
    new_sums,
    parameter_transform,
    psi_columns,
    stage_rows,
)
from massprops_env.core.physics.dynamics import (
    Held,
    Integration,
    RigidBody,
    VariationalState,
    rk4_sample,
    rk4_sensitivity_sample,
    rk4_sensitivity_samples,
)


@njit(cache=True)
def inertia_of(theta, inertia, inertia_inv) -> bool:
    """Fill the inertia matrix of theta[:6] and its inverse; False unless positive definite."""
    inertia[0, 0], inertia[1, 1], inertia[2, 2] = theta[0], theta[1], theta[2]
    inertia[0, 1] = inertia[1, 0] = theta[3]
    inertia[0, 2] = inertia[2, 0] = theta[4]
    inertia[1, 2] = inertia[2, 1] = theta[5]
    # Sylvester: leading minors positive.
    m1 = theta[0]
    m2 = theta[0] * theta[1] - theta[3] * theta[3]
    c00 = theta[1] * theta[2] - theta[5] * theta[5]
    c01 = theta[4] * theta[5] - theta[3] * theta[2]
    c02 = theta[3] * theta[5] - theta[1] * theta[4]
    det = theta[0] * c00 + theta[3] * c01 + theta[4] * c02
    if not (m1 > 0.0 and m2 > 0.0 and det > 0.0):
        return False
    inv = 1.0 / det
    inertia_inv[0, 0] = c00 * inv
    inertia_inv[0, 1] = inertia_inv[1, 0] = c01 * inv
    inertia_inv[0, 2] = inertia_inv[2, 0] = c02 * inv
    inertia_inv[1, 1] = (theta[0] * theta[2] - theta[4] * theta[4]) * inv
    inertia_inv[1, 2] = inertia_inv[2, 1] = (theta[3] * theta[4] - theta[0] * theta[5]) * inv
    inertia_inv[2, 2] = m2 * inv
    return True


@njit(cache=True, inline="always")
def accumulate_information(sens, n_dynamic, has_bias, jtj):
    """jtj += J^T J for one sample, J = [sens (3, n_dynamic) | I_3 if has_bias] (upper
    triangle and mirror kept symmetric)."""
    for i in range(n_dynamic):
        for j in range(i, n_dynamic):
            acc = sens[0, i] * sens[0, j] + sens[1, i] * sens[1, j] + sens[2, i] * sens[2, j]
            jtj[i, j] += acc
            if j != i:
                jtj[j, i] += acc
    if has_bias:
        for i in range(n_dynamic):
            for r in range(3):
                jtj[i, n_dynamic + r] += sens[r, i]
                jtj[n_dynamic + r, i] += sens[r, i]
        for r in range(3):
            jtj[n_dynamic + r, n_dynamic + r] += 1.0


@njit(cache=True, fastmath={"contract"})
def integrate_with_sensitivities(state, body, moment, force, integration, n_com, rates, rows):
    """One interval of K samples of the `RigidBody` ``body`` under a held ``moment`` (about
    the c.m.) and ``force`` over the `Integration` ``integration``: the `VariationalState`
    ``state`` (w (3,), momentum = I S (3, p)) advanced in place, every sample's rates into
    ``rates`` (K, 3) and its sensitivity rows S (3, p) into the columns 3k..3k+2 of ``rows``
    (p, 3K), for `add_gram`. One call per interval (not per sample) keeps the loop in one
    compiled body."""
    work = np.empty((4, 3, state.momentum.shape[1] + 3))
    held = Held(moment, force, np.zeros((3, 0)))
    rk4_sensitivity_samples(state, body, held, integration, n_com, rates, rows, work)


class PassRequest(NamedTuple):
    """What a pass over one body's data computes (`evaluate_pass`).

    Attributes:
        first: the first gyro sample fitted.
        last: the last gyro sample fitted.
        jacobian: also assemble J^T J and J^T r.
    """

    first: int
    last: int
    jacobian: bool


class PassOutput(NamedTuple):
    """Where a pass writes besides its cost.

    Attributes:
        jtj: J^T J (n, n), overwritten with a jacobian.
        jtr: J^T r (n,), r the residuals, overwritten with a jacobian.
        predicted: the model's gyro samples at k = first..last, rad/s (K+1, 3), or empty.
    """

    jtj: np.ndarray
    jtr: np.ndarray
    predicted: np.ndarray


@njit(cache=True, inline="always")
def _nominal_start(theta, com, layout, first, inertia, w, sens, momentum):
    """The c.m. (the known ``com`` unless the model estimates it), torque and bias of
    ``theta``, and the first simulated sample: ``first`` with the initial rates as parameters
    (``w``, ``sens`` and ``momentum`` set to them), else 0."""
    base = 6
    if layout.n_com > 0:
        rx, ry, rz = theta[base], theta[base + 1], theta[base + 2]
        base += 3
    else:
        rx, ry, rz = com[0], com[1], com[2]
    tx, ty, tz = 0.0, 0.0, 0.0
    if layout.n_torque > 0:
        tx, ty, tz = theta[base], theta[base + 1], theta[base + 2]
        base += 3
    start = 0
    if layout.has_w0:
        w[0], w[1], w[2] = theta[base], theta[base + 1], theta[base + 2]
        for r in range(3):
            sens[r, base + r] = 1.0
            for c in range(3):
                momentum[c, base + r] = inertia[c, r]
        start = first
        base += 3
    bx, by, bz = 0.0, 0.0, 0.0
    if layout.has_bias:
        bx, by, bz = theta[base], theta[base + 1], theta[base + 2]
    return (rx, ry, rz), (tx, ty, tz), (bx, by, bz), start


@njit(cache=True, inline="always")
def _add_nominal_sample(sens, n_dynamic, has_bias, r0, r1, r2, jtj, jtr):
    """One sample's J^T J and J^T r, residuals (r0, r1, r2), into ``jtj`` and ``jtr``."""
    accumulate_information(sens, n_dynamic, has_bias, jtj)
    for i in range(n_dynamic):
        jtr[i] += sens[0, i] * r0 + sens[1, i] * r1 + sens[2, i] * r2
    if has_bias:
        jtr[n_dynamic] += r0
        jtr[n_dynamic + 1] += r1
        jtr[n_dynamic + 2] += r2


@njit(cache=True)
def output_error_pass(theta, body, layout, request, out):
    """Simulate one body at ``theta`` and return sum_{k=first}^{last} |y_k - w_k - b|^2, for a
    model without calibration (``layout``: a `PassLayout` with gyro_at = jets_at = -1;
    ``body``: a `BodyData`, its jet arrays unused; ``request``: a `PassRequest`).

    With ``request.jacobian``, also J^T J and J^T r into ``out`` (a `PassOutput`). If
    ``out.predicted`` is not empty, the model's gyro samples w_k + b go there for
    k = first..last. Returns inf if theta's inertia is not positive definite or the
    simulation leaves the finite numbers.
    """
    measured, moment_origin, force = body.measured, body.moment_origin, body.force
    jacobian, jtj, jtr, predicted = request.jacobian, out.jtj, out.jtr, out.predicted
    has_bias = layout.has_bias
    n_dynamic = theta.shape[0] - (3 if has_bias else 0)
    inertia, inertia_inv = np.empty((3, 3)), np.empty((3, 3))
    if not inertia_of(theta, inertia, inertia_inv):
        return np.inf
    sens = np.zeros((3, n_dynamic))
    momentum = np.zeros((3, n_dynamic))  # I S, the sensitivity integrator's state
    work = np.empty((4, 3, n_dynamic + 3))
    w, w_next, moment = np.zeros(3), np.empty(3), np.empty(3)
    forcing = np.eye(3) if layout.n_torque > 0 else np.zeros((3, 0))  # dM/dtau
    integration = Integration(layout.dt, layout.n_substeps)
    (rx, ry, rz), (tx, ty, tz), (bx, by, bz), start = _nominal_start(
        theta, body.com, layout, request.first, inertia, w, sens, momentum
    )
    if jacobian:
        jtj[:, :] = 0.0
        jtr[:] = 0.0
    cost = 0.0
    for k in range(start, request.last + 1):
        if k > start:
            m, f = moment_origin[k - 1], force[k - 1]
            moment[0] = m[0] - (ry * f[2] - rz * f[1]) + tx
            moment[1] = m[1] - (rz * f[0] - rx * f[2]) + ty
            moment[2] = m[2] - (rx * f[1] - ry * f[0]) + tz
            if jacobian:
                held = Held(moment, f, forcing)
                rk4_sensitivity_sample(
                    VariationalState(w, momentum), RigidBody(inertia, inertia_inv), held,
                    integration, layout.n_com, w_next, sens, work,
                )  # fmt: skip
            else:
                rk4_sample(w, inertia, inertia_inv, moment, layout.dt, layout.n_substeps, w_next)
                w[0], w[1], w[2] = w_next[0], w_next[1], w_next[2]
            if not (abs(w[0]) < 1e6 and abs(w[1]) < 1e6 and abs(w[2]) < 1e6):
                return np.inf  # diverged (also catches NaN)
        if k < request.first:
            continue
        if predicted.shape[0] > 0:
            predicted[k, 0], predicted[k, 1], predicted[k, 2] = w[0] + bx, w[1] + by, w[2] + bz
        y = measured[k]
        r0, r1, r2 = y[0] - w[0] - bx, y[1] - w[1] - by, y[2] - w[2] - bz
        cost += r0 * r0 + r1 * r1 + r2 * r2
        if jacobian:
            _add_nominal_sample(sens, n_dynamic, has_bias, r0, r1, r2, jtj, jtr)
    return cost


@njit(cache=True)
def jet_forcing_at(geometry, com, out):
    """(r_j - R) x dF_j/dp for p = (s_j, a_j1, a_j2) of every jet into ``out`` (n_jets, 3, 3),
    N m (`calibration.jet_forcing`), about the c.m. ``com`` (3,)."""
    for j in range(geometry.positions.shape[0]):
        x = geometry.positions[j, 0] - com[0]
        y = geometry.positions[j, 1] - com[1]
        z = geometry.positions[j, 2] - com[2]
        for k in range(3):
            if k == 0:
                f = geometry.forces[j]
            else:
                f = geometry.perpendicular_forces[j, k - 1]
            out[j, k, 0] = y * f[2] - z * f[1]
            out[j, k, 1] = z * f[0] - x * f[2]
            out[j, k, 2] = x * f[1] - y * f[0]


@njit(cache=True)
def group_commands(theta, jets_at, geometry, group_jets, forcing, moment, force):
    """Each group's calibrated moment about the c.m. and net force at ``theta`` into
    ``moment`` and ``force`` (C, 3): sum over its jets of (r_j - R) x F_j' and F_j', with
    ``forcing`` the jets' dm/dp (`jet_forcing_at`, at the same c.m.). ``jets_at`` < 0: the
    nominal jets."""
    for c in range(group_jets.shape[0]):
        for r in range(3):
            moment[c, r] = 0.0
            force[c, r] = 0.0
        for j in range(group_jets.shape[1]):
            if group_jets[c, j] == 0.0:
                continue
            s, a1, a2 = 0.0, 0.0, 0.0
            if jets_at >= 0:
                s, a1, a2 = (
                    theta[jets_at + 3 * j],
                    theta[jets_at + 3 * j + 1],
                    theta[jets_at + 3 * j + 2],
                )
            f, p1, p2 = (
                geometry.forces[j],
                geometry.perpendicular_forces[j, 0],
                geometry.perpendicular_forces[j, 1],
            )
            for r in range(3):
                moment[c, r] += (
                    forcing[j, 0, r]
                    + s * forcing[j, 0, r]
                    + a1 * forcing[j, 1, r]
                    + a2 * forcing[j, 2, r]
                )
                force[c, r] += f[r] + s * f[r] + a1 * p1[r] + a2 * p2[r]


class CalibratedPlant(NamedTuple):
    """The calibrated model at theta as `calibrated_pass` integrates it.

    Attributes:
        inertia, inertia_inv: the inertia and its inverse (3, 3), kg m^2 and 1/(kg m^2).
        com: the c.m., m (3,).
        torque: the constant torque, N m (3,).
        bias: the gyro bias, rad/s (3,).
        gyro: the gyro matrix G = I_3 + D (3, 3).
        jet_forcing: the jets' dm/dp at the c.m. (n_jets, 3, 3) (`jet_forcing_at`).
        group_moment: each command group's calibrated moment about the c.m., N m (C, 3).
        group_force: each command group's calibrated net force, N (C, 3).
    """

    inertia: np.ndarray
    inertia_inv: np.ndarray
    com: np.ndarray
    torque: np.ndarray
    bias: np.ndarray
    gyro: np.ndarray
    jet_forcing: np.ndarray
    group_moment: np.ndarray
    group_force: np.ndarray


class CalibratedState(NamedTuple):
    """What `calibrated_pass` carries from sample to sample.

    Attributes:
        w: the rates, rad/s (3,); w_next: scratch (3,).
        moment, force: the moment about the c.m. (N m) and net force (N) held over the
            current interval (3,).
        sens: psi at the current sample (3, q); momentum: I psi, the sensitivity
            integrator's state (3, q); work: its scratch (4, 3, q + 3); gs: G psi (3, q).
        forcing: dM/d(torque, unit moments) over the current interval (3, n_torque + 3 U).
        sums: the samples' `InformationSums`; block: rows staged for `add_gram`
            (q, 3 GRAM_BLOCK).
        sens_r, gyro_r, bias_r: J^T r of the integrated columns (q,), of D (9,) and of b (3,).
    """

    w: np.ndarray
    w_next: np.ndarray
    moment: np.ndarray
    force: np.ndarray
    sens: np.ndarray
    momentum: np.ndarray
    work: np.ndarray
    gs: np.ndarray
    forcing: np.ndarray
    sums: InformationSums
    block: np.ndarray
    sens_r: np.ndarray
    gyro_r: np.ndarray
    bias_r: np.ndarray


@njit(cache=True, inline="always")
def _calibrated_plant(theta, body, geometry, layout, inertia, inertia_inv):
    """The `CalibratedPlant` of ``theta`` (``inertia`` and its inverse already filled): its
    c.m. (else the data's), torque, bias, gyro matrix, and the command groups' calibrated
    moments and forces (the nominal jets without jet calibration)."""
    torque_at, _, bias_at = block_offsets(layout)
    com = theta[6:9] if layout.n_com > 0 else body.com
    tau = np.zeros(3)
    if torque_at >= 0:
        tau[:] = theta[torque_at : torque_at + 3]
    bias = np.zeros(3)
    if bias_at >= 0:
        bias[:] = theta[bias_at : bias_at + 3]
    gyro = np.eye(3)
    if layout.gyro_at >= 0:
        for r in range(3):
            for c in range(3):
                gyro[r, c] += theta[layout.gyro_at + 3 * r + c]
    has_jets = layout.jets_at >= 0
    n_jets = geometry.positions.shape[0]
    forcing_vectors = np.empty((n_jets, 3, 3))
    jet_forcing_at(geometry, com, forcing_vectors)
    n_groups = body.group_jets.shape[0] if has_jets else 0
    group_moment, group_force = np.zeros((n_groups, 3)), np.zeros((n_groups, 3))
    if has_jets:
        group_commands(
            theta, layout.jets_at, geometry, body.group_jets, forcing_vectors, group_moment,
            group_force,
        )  # fmt: skip
    return CalibratedPlant(
        inertia, inertia_inv, com, tau, bias, gyro, forcing_vectors, group_moment, group_force
    )


@njit(cache=True, inline="always")
def _calibrated_start(theta, layout, n_units, inertia, first):
    """The `CalibratedState` at the first simulated sample and that sample: ``first`` with
    the initial rates as parameters (the state set to them), else 0 (at rest)."""
    col_w0, q = psi_columns(layout, n_units)[2:]
    sens = np.zeros((3, q))
    momentum = np.zeros((3, q))
    forcing = np.zeros((3, layout.n_torque + 3 * n_units))
    for r in range(layout.n_torque):
        forcing[r, r] = 1.0
    w = np.zeros(3)
    w0_at = block_offsets(layout)[1]
    start = 0
    if w0_at >= 0:
        for r in range(3):
            w[r] = theta[w0_at + r]
            sens[r, col_w0 + r] = 1.0
            for c in range(3):
                momentum[c, col_w0 + r] = inertia[c, r]
        start = first
    state = CalibratedState(
        w, np.empty(3), np.empty(3), np.zeros(3), sens, momentum, np.empty((4, 3, q + 3)),
        np.empty((3, q)), forcing, new_sums(q), np.empty((q, 3 * GRAM_BLOCK)), np.zeros(q),
        np.zeros(9), np.zeros(3),
    )  # fmt: skip
    return state, start


@njit(cache=True, inline="always")
def _group_held(label, tau, group_moment, group_force, moment, force):
    """The moment (N m) and force (N) held over an interval of command group ``label`` (-1:
    no jet) into ``moment`` and ``force`` (3,): the group's calibrated ones, plus ``tau``."""
    for r in range(3):
        moment[r] = tau[r] + (group_moment[label, r] if label >= 0 else 0.0)
        force[r] = group_force[label, r] if label >= 0 else 0.0


@njit(cache=True, inline="always")
def _unit_forcing(label, group_units, n_torque, forcing):
    """dM/d(unit moments) of command group ``label``: 1 on the units it activates, else 0,
    into the unit columns of ``forcing`` (3, n_torque + 3 U)."""
    for u in range(group_units.shape[1]):
        on = label >= 0 and group_units[label, u] != 0.0
        for r in range(3):
            forcing[r, n_torque + 3 * u + r] = 1.0 if on else 0.0


@njit(cache=True, inline="always")
def _nominal_held(m, f, com, tau, moment, force):
    """The moment about the c.m. ``com`` (N m) of the data's moment ``m`` about the origin and
    force ``f`` (N), plus ``tau``, into ``moment``; ``f`` into ``force``."""
    moment[0] = m[0] - (com[1] * f[2] - com[2] * f[1]) + tau[0]
    moment[1] = m[1] - (com[2] * f[0] - com[0] * f[2]) + tau[1]
    moment[2] = m[2] - (com[0] * f[1] - com[1] * f[0]) + tau[2]
    force[:] = f


@njit(cache=True, inline="always")
def _calibrated_residual(measured, k, gyro, bias, w, predicted):
    """Sample k's residual y_k - G w_k - b (rad/s, a 3-tuple); G w_k + b into ``predicted``
    (K+1, 3) unless it is empty."""
    y = measured[k]
    r0 = y[0] - (gyro[0, 0] * w[0] + gyro[0, 1] * w[1] + gyro[0, 2] * w[2]) - bias[0]
    r1 = y[1] - (gyro[1, 0] * w[0] + gyro[1, 1] * w[1] + gyro[1, 2] * w[2]) - bias[1]
    r2 = y[2] - (gyro[2, 0] * w[0] + gyro[2, 1] * w[1] + gyro[2, 2] * w[2]) - bias[2]
    if predicted.shape[0] > 0:
        predicted[k, 0], predicted[k, 1], predicted[k, 2] = y[0] - r0, y[1] - r1, y[2] - r2
    return r0, r1, r2


@njit(cache=True, inline="always")
def _residual_columns(sens, gyro, residual, gs, sens_r):
    """One sample's G psi into ``gs`` (3, q) and its J^T r terms into ``sens_r`` (q,)."""
    r0, r1, r2 = residual
    for i in range(sens.shape[1]):
        s0, s1, s2 = sens[0, i], sens[1, i], sens[2, i]
        gs[0, i] = gyro[0, 0] * s0 + gyro[0, 1] * s1 + gyro[0, 2] * s2
        gs[1, i] = gyro[1, 0] * s0 + gyro[1, 1] * s1 + gyro[1, 2] * s2
        gs[2, i] = gyro[2, 0] * s0 + gyro[2, 1] * s1 + gyro[2, 2] * s2
        sens_r[i] += gs[0, i] * r0 + gs[1, i] * r1 + gs[2, i] * r2


@njit(cache=True, inline="always")
def _residual_calibration(w, residual, gyro_r, bias_r):
    """One sample's J^T r terms of the gyro matrix D (9,) and the bias b (3,)."""
    r0, r1, r2 = residual
    for c in range(3):
        gyro_r[c] += r0 * w[c]
        gyro_r[3 + c] += r1 * w[c]
        gyro_r[6 + c] += r2 * w[c]
    bias_r[0] += r0
    bias_r[1] += r1
    bias_r[2] += r2


@njit(cache=True, inline="always")
def _calibrated_jacobian(body, layout, plant, state, staged, n, out):
    """J^T J and J^T r of the ``n`` parameters into ``out`` from the state's sums (the last
    ``staged`` rows folded in first)."""
    q = state.sens.shape[1]
    n_units = body.unit_jets.shape[0] if layout.jets_at >= 0 else 0
    add_gram(state.block, 3 * staged, state.sums.gram)
    information_from_sums(state.sums, layout, n, body.unit_jets, plant.jet_forcing, out.jtj)
    m = q + (9 if layout.gyro_at >= 0 else 0) + 3 * layout.has_bias
    extended = np.empty(m)
    extended[:q] = state.sens_r
    ext = q
    if layout.gyro_at >= 0:
        extended[q : q + 9] = state.gyro_r
        ext += 9
    if layout.has_bias:
        extended[ext : ext + 3] = state.bias_r
    transform = np.empty((m, n))
    parameter_transform(layout, n, n_units, body.unit_jets, plant.jet_forcing, transform)
    jtr = out.jtr
    for p in range(n):
        acc = 0.0
        for e in range(m):
            if transform[e, p] != 0.0:
                acc += transform[e, p] * extended[e]
        jtr[p] = acc


@njit(cache=True)
def calibrated_pass(theta, body, geometry, layout, request, out):
    """`output_error_pass` for a model with the gyro matrix and/or jet calibration: returns
    sum_{k=first}^{last} |y_k - G w_k - b|^2 at ``theta``, with the moments of the data's
    jets (``body.labels``, ``body.group_jets``) calibrated, or the nominal ones.

    With ``request.jacobian``, J^T J and J^T r (into ``out``, a `PassOutput`) are assembled
    from the samples' `InformationSums` of the integrated columns psi
    (`information_from_sums`): 3 per response unit (``body.group_units``, ``body.unit_jets``)
    instead of 3 per jet. ``out.predicted`` (K+1, 3), if not empty, receives G w_k + b. inf
    if the inertia is not positive definite or the simulation leaves the finite numbers.
    """
    inertia, inertia_inv = np.empty((3, 3)), np.empty((3, 3))
    if not inertia_of(theta, inertia, inertia_inv):
        return np.inf
    plant = _calibrated_plant(theta, body, geometry, layout, inertia, inertia_inv)
    has_jets = layout.jets_at >= 0
    n_units = body.unit_jets.shape[0] if has_jets else 0
    state, start = _calibrated_start(theta, layout, n_units, inertia, request.first)
    integration = Integration(layout.dt, layout.n_substeps)
    jacobian, n_torque, predicted = request.jacobian, layout.n_torque, out.predicted
    # The sample loop reads locals, not the groups' fields: a field read inside the loop
    # costs a reference count per sample, which made the pass several times slower.
    tau, com, gyro, bias = plant.torque, plant.com, plant.gyro, plant.bias
    group_moment, group_force = plant.group_moment, plant.group_force
    w, w_next, moment, force = state.w, state.w_next, state.moment, state.force
    sens, momentum, work, gs, forcing = (
        state.sens, state.momentum, state.work, state.gs, state.forcing
    )  # fmt: skip
    sums, block, sens_r, gyro_r, bias_r = (
        state.sums, state.block, state.sens_r, state.gyro_r, state.bias_r
    )  # fmt: skip
    staged = 0
    active = -2
    cost = 0.0
    for k in range(start, request.last + 1):
        if k > start:
            if has_jets:
                label = body.labels[k - 1]
                _group_held(label, tau, group_moment, group_force, moment, force)
                if jacobian and label != active:
                    _unit_forcing(label, body.group_units, n_torque, forcing)
                    active = label
            else:
                _nominal_held(body.moment_origin[k - 1], body.force[k - 1], com, tau, moment, force)
            if jacobian:
                rk4_sensitivity_sample(
                    VariationalState(w, momentum), RigidBody(inertia, inertia_inv),
                    Held(moment, force, forcing), integration, layout.n_com, w_next, sens, work,
                )  # fmt: skip
            else:
                rk4_sample(w, inertia, inertia_inv, moment, layout.dt, layout.n_substeps, w_next)
                w[0], w[1], w[2] = w_next[0], w_next[1], w_next[2]
            if not (abs(w[0]) < 1e6 and abs(w[1]) < 1e6 and abs(w[2]) < 1e6):
                return np.inf  # diverged (also catches NaN)
        if k < request.first:
            continue
        r0, r1, r2 = _calibrated_residual(body.measured, k, gyro, bias, w, predicted)
        cost += r0 * r0 + r1 * r1 + r2 * r2
        if jacobian:
            _residual_columns(sens, gyro, (r0, r1, r2), gs, sens_r)
            add_rates(sums, gs, w)
            stage_rows(gs, block, 3 * staged)
            staged += 1
            if staged == GRAM_BLOCK:
                add_gram(block, 3 * staged, sums.gram)
                staged = 0
            _residual_calibration(w, (r0, r1, r2), gyro_r, bias_r)
    if jacobian:
        _calibrated_jacobian(body, layout, plant, state, staged, theta.shape[0], out)
    return cost


@njit(cache=True)
def evaluate_pass(theta, body, geometry, layout, request, out):
    """`calibrated_pass` for a model with calibration, else `output_error_pass`: the cost over
    samples ``request.first``..``request.last`` at ``theta`` (a `PassRequest`), with
    ``request.jacobian`` J^T J into ``out.jtj`` and J^T r into ``out.jtr``, and the predicted
    gyro samples into ``out.predicted`` if it is not empty (a `PassOutput`)."""
    if layout.gyro_at >= 0 or layout.jets_at >= 0:
        return calibrated_pass(theta, body, geometry, layout, request, out)
    return output_error_pass(theta, body, layout, request, out)


@njit(cache=True, parallel=True)
def sensitivity_rollout(state, body, moment, force, integration, n_com, weight, jtj):
    """Advance B bodies over K intervals with their sensitivities, adding up the information.

    The `VariationalState` ``state``, ``w`` (B, 3) and ``momentum`` (B, 3, p) = I S, of the
    `RigidBody` ``body`` (B of each) is advanced in place under ``moment``
    (about the c.m.) and ``force`` (B, K, 3) held over each interval; weight x S^T S of every
    sample is added to ``jtj`` (B, p, p) (a weight above 1 stands for samples left out of a
    sparse sampling), each interval integrated by ``integration``. Returns the peak |w| of
    each body (B,), rad/s.
    """
    # Unpacked before the parallel loop, so that its body indexes plain arrays.
    w, momentum, inertia, inertia_inv = state.w, state.momentum, body.inertia, body.inertia_inv
    batch, p = w.shape[0], momentum.shape[2]
    peak = np.zeros(batch)
    for b in prange(batch):
        sens = np.empty((3, p))
        work = np.empty((4, 3, p + 3))
        out = np.empty(3)
        no_forcing = np.zeros((3, 0))
        for k in range(moment.shape[1]):
            rk4_sensitivity_sample(
                VariationalState(w[b], momentum[b]),
                RigidBody(inertia[b], inertia_inv[b]),
                Held(moment[b, k], force[b, k], no_forcing),
                integration,
                n_com,
                out,
                sens,
                work,
            )
            peak[b] = max(peak[b], math.sqrt(out[0] ** 2 + out[1] ** 2 + out[2] ** 2))
            for i in range(p):
                for j in range(i, p):
                    acc = weight * (
                        sens[0, i] * sens[0, j] + sens[1, i] * sens[1, j] + sens[2, i] * sens[2, j]
                    )
                    jtj[b, i, j] += acc
                    if j != i:
                        jtj[b, j, i] += acc
    return peak
