"""The Tanygin–Williams least-squares estimator (Eqs. 2-15), batch and incremental, and a
bias-compensated variant.

Regressor
---------
For gyro sample k at t_k (k = 1..N after a start t_0 at rest, T_r0 = 0) the row is

    z_k = [chi_k, y_k],   chi_k = [1/2 Omega_I(w_k), Omega_F(t_k)],   Phi theta = Y

    1/2 Omega_I(w) = [wx^2/2, wy^2/2, wz^2/2, wx wy, wx wz, wy wz]               (Eqs. 8, 10a)
    y_k      = sum_j (dt/2) (w_{j-1} + w_j) . M_j                                 (Eqs. 10b, 15b)
    Omega_F  = sum_j (dt/2) F_bar_j x (w_{j-1} + w_j)                             (Eq. 14)

with j over the sample intervals up to k and M_j, F_bar_j the moment and net force *held over
interval j* (the trapezoid over each interval uses the command that was actually fired; taking
it from the end samples would smear every switch). In the inertia-only model M is the moment
about the known c.m. and theta = [I11 I22 I33 I12 I13 I23]; in the full model M is the moment
about the body origin, theta adds [Rx Ry Rz] and Omega_F is in the row. Both are "linear parts"
of the row: L_k = sum_j (dt/2) G_j (w_{j-1} + w_j) with G_j the (nL, 3) matrix [F_bar_j x; M_j^T].

Known parameters (case 3) move to the right-hand side: y' = y - sum chi_i theta_i. A data
window (case 2) keeps only some rows; the sums for y and Omega_F still run over all intervals.

Least squares
-------------
The state is the upper-triangular factor R_aug of [Phi Y] (the square-root information form):
batch by Householder QR of the whole record (Eq. 3b), incremental by Givens rotations that fold
one row at a time (conditioning is never squared). Both are solved by the same routine
(`sqrt_information.solve_body`: theta = R^+ z, cond(Phi), Phi's singular values and the SDs).

Bias compensation (beyond the paper)
------------------------------------
Gyro noise n ~ N(0, s^2 I) enters Phi (errors in variables), so E[Phi^T Phi] and E[Phi^T Y]
carry noise terms and the LSE is biased. With the known s, every second moment of the row is
replaced by an unbiased estimate of its noise-free value (adjusted least squares):
- chi_a chi_b, a degree-4 monomial of w_k: the product of per-axis Hermite polynomials
  H_n(w; s^2) (E[H_n(w + n)] = w^n);
- chi_a L_l: minus 1/2 s^2 L_l for the squares and minus s^2 grad chi_a(w_k) . (dt/2) G_k[l]
  (n_k enters both);
- L_l L_m: minus s^2 times the sum over every sample's noise coefficient in L_l and L_m.
The compensated normal equations A theta = b, A = Phi^T Phi - C_ff, b = Phi^T Y - C_fy, are
solved through R (`sqrt_information`); where too little information survives compensation
(`EstimatorSpec.trust_threshold`) the result carries the plain LSE and says so.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from massprops_env.core.estimation.sqrt_information import (
    Solution,
    SolveSettings,
    givens_fold,
    householder_fold,
    solve_factors,
)
from massprops_env.core.physics.params import INERTIA_PARAMETER_NAMES, PARAMETER_NAMES

# Exponents and coefficients of chi = [x^2/2, y^2/2, z^2/2, xy, xz, yz] as monomials of w.
_CHI_EXPONENTS = np.array(
    [[2, 0, 0], [0, 2, 0], [0, 0, 2], [1, 1, 0], [1, 0, 1], [0, 1, 1]], dtype=np.int64
)
_CHI_COEFFS = np.array([0.5, 0.5, 0.5, 1.0, 1.0, 1.0])
REGRESSOR_RANK_TOL = 1e-7
"""Singular values of the regressor Phi below this x the largest count as zero (Phi's
numerical rank).

It sits far from both sides: the smallest relative singular value of noise-free coast-only
data (case 2d, whose exact Phi is rank-deficient) is at round-off (RK4 keeps energy and
momentum, hence the null vector, to round-off), that of the weakest full-rank case of the
paper (1d) orders of magnitude above it.
"""
COND_CAP = 1e16
"""cond(Phi) of a rank-deficient or empty regressor is reported as this (never inf or NaN)."""


# ----------------------------------------------------------------------------------------------
# Compiled building blocks (shared by the batch and incremental paths)
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def _hermite(x, n, s):
    """Probabilists' Hermite polynomial with variance s: E[H_n(x + N(0, s))] = x^n."""
    if n == 0:
        return 1.0
    if n == 1:
        return x
    x2 = x * x
    if n == 2:
        return x2 - s
    if n == 3:
        return x * (x2 - 3.0 * s)
    return x2 * x2 - 6.0 * s * x2 + 3.0 * s * s


class RowSettings(NamedTuple):
    """How the regressor rows are built (scalars the row kernels take together).

    Attributes:
        dt: gyro sample interval, s.
        estimate_com: the row carries Omega_F (the full model).
        compensate: accumulate the noise bias of z z^T (bias compensation).
        noise_var: the gyro noise variance the compensation assumes, rad^2/s^2.
    """

    dt: float
    estimate_com: bool
    compensate: bool
    noise_var: float


class RowLayout(NamedTuple):
    """Which entries of a row are estimated, and the monomials of chi (shared by all bodies).

    Attributes:
        free_idx: estimated parameters' indices in the full row (p,).
        known_idx: a-priori known parameters' indices (k,).
        chi_exponents: exponents of chi's entries as monomials of w (6, 3).
        chi_coefficients: their coefficients (6,).
    """

    free_idx: np.ndarray
    known_idx: np.ndarray
    chi_exponents: np.ndarray
    chi_coefficients: np.ndarray


class EstimatorState(NamedTuple):
    """The incremental estimator of B bodies (leading axis B): the running sums that build
    each row, and the square-root information factor the rows are folded into.

    Attributes:
        w_prev: the last gyro sample folded, rad/s (B, 3).
        lin: the row's running linear part L = [Omega_F, y] (B, nL).
        g_prev: the last interval's coefficients G (compensation only) (B, nL, 3).
        q: sum of past samples' noise-coefficient products (compensation only) (B, nL, nL).
        r_aug: upper-triangular factor of [Phi Y], reduced (B, p+1, p+1).
        corr: accumulated noise bias of z z^T, full rows (compensation only) (B, P+1, P+1).
        n_rows: rows folded (B,).
        known_values: values of the known parameters (B, k).
    """

    w_prev: np.ndarray
    lin: np.ndarray
    g_prev: np.ndarray
    q: np.ndarray
    r_aug: np.ndarray
    corr: np.ndarray
    n_rows: np.ndarray
    known_values: np.ndarray


@njit(cache=True, inline="always")
def _add_correction(w, z, g, q, corr, settings, layout):
    """Add a row's noise bias of z z^T to ``corr`` (P+1, P+1): z z^T - corr is then unbiased
    for the noise-free row's. ``w`` (3-tuple) is the gyro sample, ``z`` (P+1,) its full row,
    ``g`` (nL, 3) the interval's coefficients and ``q`` (nL, nL) the past samples' noise
    coefficient products."""
    chi_exp, chi_coef, s = layout.chi_exponents, layout.chi_coefficients, settings.noise_var
    n_lin = g.shape[0]
    # chi chi^T: monomial minus its Hermite (unbiased) version.
    for a in range(6):
        for c in range(a, 6):
            raw = 1.0
            unbiased = 1.0
            for axis in range(3):
                p = chi_exp[a, axis] + chi_exp[c, axis]
                raw *= w[axis] ** p
                unbiased *= _hermite(w[axis], p, s)
            value = chi_coef[a] * chi_coef[c] * (raw - unbiased)
            corr[a, c] += value
            if c != a:
                corr[c, a] += value
    # chi L^T: E[chi~ L~] = chi L + (s/2) L [a is a square] + s grad chi_a . (dt/2) G_k[l].
    half = 0.5 * settings.dt
    for a in range(6):
        gx, gy, gz = 0.0, 0.0, 0.0
        if a == 0:
            gx = w[0]
        elif a == 1:
            gy = w[1]
        elif a == 2:
            gz = w[2]
        elif a == 3:
            gx, gy = w[1], w[0]
        elif a == 4:
            gx, gz = w[2], w[0]
        else:
            gy, gz = w[2], w[1]
        for l in range(n_lin):
            value = s * half * (gx * g[l, 0] + gy * g[l, 1] + gz * g[l, 2])
            if a < 3:
                value += 0.5 * s * z[6 + l]
            corr[a, 6 + l] += value
            corr[6 + l, a] += value
    # L L^T: s times the sum of every sample's coefficient products (current sample: (dt/2) G_k).
    for l in range(n_lin):
        for m in range(n_lin):
            acc = 0.0
            for c in range(3):
                acc += g[l, c] * g[m, c]
            corr[6 + l, 6 + m] += s * (q[l, m] + half * half * acc)


@njit(cache=True)
def interval_rows(data, settings, layout, state, b, full, reduced):
    """Advance body ``b``'s running sums over K sample intervals and build their rows: the one
    implementation of the regressor row (Eqs. 8-15, see the module docstring).

    Args:
        data: the body's `RowData` (K, ...): the gyro samples at the end of each interval,
            rad/s (K, 3), the moment and force held over each, N m and N (K, 3), and which
            samples' rows enter Phi (K,).
        settings, layout: the `RowSettings` and `RowLayout`.
        state, b: the `EstimatorState` and the body (its sums advance; its factor is not
            touched: the caller folds).
        full: receives every sample's full row z_k = [chi, L] (K, P+1), if it has rows.
        reduced: receives the in-window rows, reduced (known parameters to the right-hand
            side), as its first m columns (p+1, K).

    Returns m, the number of in-window rows. With ``settings.compensate``, also advances Q
    (sample k-1's coefficient in L is (dt/2) (G_{k-1} + G_k)) and adds each in-window row's
    noise bias to the body's ``corr``. The per-sample work is written out in this one loop
    (the arrays bound once per interval): an inline phase handed arrays costs a reference
    count per array per sample.
    """
    measured, moment, force, in_window = data.measured, data.moment, data.force, data.in_window
    lin, g_prev, q, w_prev = state.lin[b], state.g_prev[b], state.q[b], state.w_prev[b]
    corr, known = state.corr[b], state.known_values[b]
    n_lin = lin.shape[0]
    g = np.empty((n_lin, 3))
    z = np.empty(6 + n_lin)
    half = 0.5 * settings.dt
    keep_full = full.shape[0] > 0
    m = 0
    free_idx, known_idx = layout.free_idx, layout.known_idx
    n_free = free_idx.shape[0]
    for k in range(measured.shape[0]):
        w0, w1, w2 = measured[k, 0], measured[k, 1], measured[k, 2]
        if settings.estimate_com:
            g[0, 0], g[0, 1], g[0, 2] = 0.0, -force[k, 2], force[k, 1]
            g[1, 0], g[1, 1], g[1, 2] = force[k, 2], 0.0, -force[k, 0]
            g[2, 0], g[2, 1], g[2, 2] = -force[k, 1], force[k, 0], 0.0
            g[3, 0], g[3, 1], g[3, 2] = moment[k, 0], moment[k, 1], moment[k, 2]
        else:
            g[0, 0], g[0, 1], g[0, 2] = moment[k, 0], moment[k, 1], moment[k, 2]
        s0, s1, s2 = w_prev[0] + w0, w_prev[1] + w1, w_prev[2] + w2
        for l in range(n_lin):
            lin[l] += half * (g[l, 0] * s0 + g[l, 1] * s1 + g[l, 2] * s2)
        if settings.compensate:
            for l in range(n_lin):
                for c2 in range(n_lin):
                    acc = 0.0
                    for c in range(3):
                        acc += (g_prev[l, c] + g[l, c]) * (g_prev[c2, c] + g[c2, c])
                    q[l, c2] += half * half * acc
            for l in range(n_lin):
                for c in range(3):
                    g_prev[l, c] = g[l, c]
        z[0], z[1], z[2] = 0.5 * w0 * w0, 0.5 * w1 * w1, 0.5 * w2 * w2
        z[3], z[4], z[5] = w0 * w1, w0 * w2, w1 * w2
        for l in range(n_lin):
            z[6 + l] = lin[l]
        if keep_full:
            for i in range(z.shape[0]):
                full[k, i] = z[i]
        if in_window[k]:
            for i in range(n_free):
                reduced[i, m] = z[free_idx[i]]
            y = z[z.shape[0] - 1]
            for i in range(known_idx.shape[0]):
                y -= known[i] * z[known_idx[i]]
            reduced[n_free, m] = y
            if settings.compensate:
                _add_correction((w0, w1, w2), z, g, q, corr, settings, layout)
            m += 1
        w_prev[0], w_prev[1], w_prev[2] = w0, w1, w2
    return m


class RowData(NamedTuple):
    """K samples of B bodies to fold: the gyro samples at the end of each interval (B, K, 3)
    rad/s, the moment and force held over it (B, K, 3) N m and N, and which rows enter Phi
    (B, K) bool; or one body's, without the leading B (`interval_rows`)."""

    measured: np.ndarray
    moment: np.ndarray
    force: np.ndarray
    in_window: np.ndarray


@njit(cache=True)
def update_body(data, settings, layout, state, b, history):
    """Fold K samples of body ``b`` into its estimator state (see `EstimatorBatch.update`).

    Recording the state after every sample (``history`` (B, K, ...) not empty) folds each row
    by Givens rotations; otherwise the rows are folded together by one Householder block
    update at the end.
    """
    measured, moment, force, window = (
        data.measured[b],
        data.moment[b],
        data.force[b],
        data.in_window[b],
    )
    k_samples = measured.shape[0]
    n_red = state.r_aug.shape[1]
    no_rows = np.empty((0, 6 + state.lin.shape[1]))
    if history.shape[1] == 0:
        block = np.empty((n_red, k_samples))
        m = interval_rows(
            RowData(measured, moment, force, window), settings, layout, state, b, no_rows, block
        )
        if m > 0:
            householder_fold(state.r_aug[b], block, m)
        state.n_rows[b] += m
        return
    column = np.empty((n_red, 1))
    row = np.empty(n_red)
    for k in range(k_samples):
        m = interval_rows(
            RowData(measured[k : k + 1], moment[k : k + 1], force[k : k + 1], window[k : k + 1]),
            settings,
            layout,
            state,
            b,
            no_rows,
            column,
        )
        if m:
            for i in range(n_red):
                row[i] = column[i, 0]
            givens_fold(state.r_aug[b], row)
            state.n_rows[b] += 1
        history[b, k] = state.r_aug[b]


def _make_update_kernel(parallel: bool):
    loop = prange if parallel else range

    def kernel(data, settings, layout, state, history):
        for b in loop(data.measured.shape[0]):
            update_body(data, settings, layout, state, b, history)

    return njit(cache=True, parallel=parallel)(kernel)


_update_serial = _make_update_kernel(parallel=False)
_update_parallel = _make_update_kernel(parallel=True)


@njit(cache=True)
def _build_rows_body(data, settings, layout, state, b, rows):
    """Body ``b``'s full rows z_k (K, P+1) into ``rows[b]`` (every row; the window only
    decides which rows' noise bias goes into ``state.corr``)."""
    reduced = np.empty((state.r_aug.shape[1], data.measured.shape[1]))
    interval_rows(
        RowData(data.measured[b], data.moment[b], data.force[b], data.in_window[b]),
        settings,
        layout,
        state,
        b,
        rows[b],
        reduced,
    )


# ----------------------------------------------------------------------------------------------
# Python API
# ----------------------------------------------------------------------------------------------

UPDATE_PARALLEL_MIN_BATCH = 32
"""`EstimatorBatch.update` folds the bodies in a parallel loop from this many on."""


@dataclass(frozen=True)
class EstimatorSpec:
    """What the estimator estimates and how.

    Attributes:
        estimate_com: estimate the c.m. too (Eqs. 13-15); otherwise it is known (Eq. 10).
        known: names (from `PARAMETER_NAMES`) of parameters known a priori and moved to the
            right-hand side (case 3 knows "I23", the matrix entry -Iyz); their values are
            given per body to `EstimatorBatch`.
        compensate_bias: solve the bias-compensated normal equations instead of plain LSE.
        noise_sd: gyro noise SD the compensation assumes, rad/s.
        trust_threshold: smallest share of the weakest direction's measured information that
            must survive compensation for the compensated estimate to be trusted (0-1).
        rank_tol: relative singular-value threshold of Phi's numerical rank.
    """

    estimate_com: bool = False
    known: tuple[str, ...] = ()
    compensate_bias: bool = False
    noise_sd: float = 0.0
    trust_threshold: float = 0.5
    rank_tol: float = REGRESSOR_RANK_TOL
    names: tuple[str, ...] = field(init=False)

    def __post_init__(self) -> None:
        names = PARAMETER_NAMES if self.estimate_com else INERTIA_PARAMETER_NAMES
        object.__setattr__(self, "names", names)
        known = tuple(self.known)
        for name in known:
            if name not in names:
                raise ValueError(f"known parameter {name!r} is not one of {', '.join(names)}")
        if len(set(known)) != len(known):
            raise ValueError(f"known parameters repeat: {known}")
        if len(known) >= len(names):
            raise ValueError("at least one parameter must be estimated")
        object.__setattr__(self, "known", known)
        if not (np.isfinite(self.noise_sd) and self.noise_sd >= 0):
            raise ValueError(f"noise_sd must be non-negative and finite, got {self.noise_sd!r}")
        if not 0.0 < self.trust_threshold < 1.0:
            raise ValueError(f"trust_threshold must lie in (0, 1), got {self.trust_threshold!r}")
        if not 0.0 < self.rank_tol < 1.0:
            raise ValueError(f"rank_tol must lie in (0, 1), got {self.rank_tol!r}")

    @property
    def n_params(self) -> int:
        """Parameters in the full model (6 or 9)."""
        return len(self.names)

    @property
    def n_lin(self) -> int:
        """Linear entries of a row: [Omega_F (3), y] or [y]."""
        return 4 if self.estimate_com else 1

    @property
    def free_idx(self) -> np.ndarray:
        return np.array(
            [i for i, n in enumerate(self.names) if n not in self.known], dtype=np.int64
        )

    @property
    def known_idx(self) -> np.ndarray:
        return np.array([self.names.index(n) for n in self.known], dtype=np.int64)


def row_settings(spec: EstimatorSpec, dt: float) -> RowSettings:
    """The row kernels' settings of ``spec`` at gyro interval ``dt`` (s)."""
    return RowSettings(float(dt), spec.estimate_com, spec.compensate_bias, spec.noise_sd**2)


def row_layout(spec: EstimatorSpec) -> RowLayout:
    """The row layout of ``spec`` (free and known indices, chi's monomials)."""
    return RowLayout(spec.free_idx, spec.known_idx, _CHI_EXPONENTS, _CHI_COEFFS)


def solve_settings(spec: EstimatorSpec) -> SolveSettings:
    """The solve kernels' settings of ``spec``."""
    return SolveSettings(spec.compensate_bias, spec.rank_tol, spec.trust_threshold, COND_CAP)


def empty_state(spec: EstimatorSpec, batch: int) -> EstimatorState:
    """A zero `EstimatorState` of ``batch`` bodies for ``spec``."""
    n_red, n_lin = len(spec.free_idx) + 1, spec.n_lin
    return EstimatorState(
        w_prev=np.zeros((batch, 3)),
        lin=np.zeros((batch, n_lin)),
        g_prev=np.zeros((batch, n_lin, 3)),
        q=np.zeros((batch, n_lin, n_lin)),
        r_aug=np.zeros((batch, n_red, n_red)),
        corr=np.zeros((batch, 6 + n_lin, 6 + n_lin)),
        n_rows=np.zeros(batch, dtype=np.int64),
        known_values=np.zeros((batch, len(spec.known))),
    )


@dataclass(frozen=True, eq=False)
class Estimate:
    """Estimates of B bodies (leading axis B everywhere).

    Attributes:
        theta: the full parameter vector, known entries filled in (B, 6 or 9), kg m^2 and m.
        sd: parameter SDs, 0 for known entries (B, 6 or 9).
        cond: cond(Phi) of the (reduced) regressor, `COND_CAP` if rank-deficient (B,).
        singular_values: of the reduced Phi, descending (B, p).
        rank_deficient: numerical rank below p at `REGRESSOR_RANK_TOL` (B,).
        n_rows: rows in Phi (B,).
        compensated: the bias-compensated estimate is the one in ``theta`` (B,).
        information_retained: smallest eigenvalue of I - G, the share of the weakest
            direction's measured information left after compensation; negative where the
            noise accounts for all of it; 1 without compensation, 0 if rank-deficient (B,).
    """

    theta: np.ndarray
    sd: np.ndarray
    cond: np.ndarray
    singular_values: np.ndarray
    rank_deficient: np.ndarray
    n_rows: np.ndarray
    compensated: np.ndarray
    information_retained: np.ndarray


class EstimatorBatch:
    """Incremental (square-root information) estimator state of B bodies.

    Start it at t_0 with the gyro's first samples, then feed it samples with the command held
    over each interval; `solve` gives the estimate after any number of samples.

    Args:
        spec: what to estimate.
        batch: number of bodies B.
        dt: gyro sample interval, s.
        initial_rates: measured rates at t_0, rad/s (B, 3).
        known_values: values of ``spec.known`` per body (B, len(known)).
    """

    def __init__(
        self, spec: EstimatorSpec, batch: int, dt: float, initial_rates, known_values=None
    ):
        self.spec = spec
        self.batch = int(batch)
        self.dt = float(dt)
        if not (np.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive and finite, got {dt!r}")
        self.state = empty_state(spec, self.batch)
        # The state's arrays by name (the same arrays: updates through either are one).
        (
            self.w_prev,
            self.lin,
            self.g_prev,
            self.q,
            self.r_aug,
            self.corr,
            self.n_rows,
            self.known_values,
        ) = self.state
        self.reset(np.ones(self.batch, dtype=bool), initial_rates, known_values)

    def reset(self, mask, initial_rates, known_values=None) -> None:
        """Restart the bodies in ``mask`` (B,) at t_0 with measured ``initial_rates`` (B, 3)."""
        mask = np.asarray(mask, dtype=bool)
        initial_rates = _checked(initial_rates, (self.batch, 3), "initial_rates")
        self.w_prev[mask] = initial_rates[mask]
        for array in (self.lin, self.g_prev, self.q, self.r_aug, self.corr, self.n_rows):
            array[mask] = 0
        if self.spec.known:
            known_values = _checked(
                known_values, (self.batch, len(self.spec.known)), "known_values"
            )
            self.known_values[mask] = known_values[mask]

    def update(self, measured, moment, force=None, in_window=None, record: bool = False):
        """Fold K new samples per body.

        Args:
            measured: gyro samples at the end of each interval, rad/s (B, K, 3).
            moment: moment held over each interval, N m (B, K, 3): about the c.m. for the
                inertia-only model, about the body origin for the full model.
            force: net jet force held over each interval, N (B, K, 3); full model only.
            in_window: which samples' rows enter Phi (B, K) bool; all by default.
            record: also return R_aug after every sample (B, K, p+1, p+1).
        """
        measured = _checked(measured, (self.batch, None, 3), "measured")
        k = measured.shape[1]
        moment = _checked(moment, (self.batch, k, 3), "moment")
        force = (
            np.zeros_like(moment) if force is None else _checked(force, (self.batch, k, 3), "force")
        )
        in_window = _checked_window(in_window, self.batch, k)
        n_red = self.r_aug.shape[1]
        history = np.empty((self.batch, k if record else 0, n_red, n_red))
        parallel = self.batch >= UPDATE_PARALLEL_MIN_BATCH
        kernel = _update_parallel if parallel else _update_serial
        kernel(
            RowData(measured, moment, force, in_window),
            row_settings(self.spec, self.dt),
            row_layout(self.spec),
            self.state,
            history,
        )
        return history if record else None

    def solve(self) -> Estimate:
        """The estimate from all rows folded so far."""
        return solve_sqrt_information(
            self.spec, self.r_aug, self.n_rows, self.corr, self.known_values
        )


def _checked(value, shape, name) -> np.ndarray:
    array = np.ascontiguousarray(value, dtype=float)
    if array.ndim != len(shape) or any(
        s is not None and s != a for s, a in zip(shape, array.shape, strict=True)
    ):
        expected = tuple("K" if s is None else s for s in shape)
        raise ValueError(f"{name} must have shape {expected}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or inf")
    return array


def _checked_window(in_window, batch: int, k: int) -> np.ndarray:
    """The rows that enter Phi (B, K) bool, contiguous: all by default."""
    if in_window is None:
        return np.ones((batch, k), dtype=np.bool_)
    window = np.ascontiguousarray(in_window, dtype=np.bool_)
    if window.shape != (batch, k):
        raise ValueError(f"in_window must have shape {(batch, k)}, got {window.shape}")
    return window


def reduction_matrix(spec: EstimatorSpec, known_values: np.ndarray) -> np.ndarray:
    """T (B, p+1, P+1) with z' = T z: free entries, then y - sum theta_known z_known."""
    batch = known_values.shape[0]
    free, known = spec.free_idx, spec.known_idx
    t = np.zeros((batch, free.size + 1, spec.n_params + 1))
    t[:, np.arange(free.size), free] = 1.0
    t[:, -1, -1] = 1.0
    for i, j in enumerate(known):
        t[:, -1, j] = -known_values[:, i]
    return t


def solve_sqrt_information(
    spec: EstimatorSpec, r_aug, n_rows, corr=None, known_values=None
) -> Estimate:
    """Solve square-root information factors R_aug (B, p+1, p+1) of [Phi Y].

    With ``spec.compensate_bias``, ``corr`` (B, P+1, P+1) is the accumulated noise bias of
    z z^T (full rows, before known parameters are moved right).
    """
    r_aug = np.ascontiguousarray(r_aug, dtype=float)
    batch, n_red = r_aug.shape[0], r_aug.shape[1]
    p = n_red - 1
    n_rows = np.ascontiguousarray(n_rows, dtype=np.int64)
    if known_values is None:
        known_values = np.zeros((batch, len(spec.known)))
    known_values = np.asarray(known_values, dtype=float)
    if spec.compensate_bias and corr is None:
        raise ValueError("bias compensation needs the accumulated corrections")
    if corr is None:
        corr = np.zeros((batch, spec.n_params + 1, spec.n_params + 1))
    solution = Solution(
        np.empty((batch, p)),
        np.empty((batch, p)),
        np.empty((batch, p)),
        np.empty(batch),
        np.empty((batch, 2)),
    )
    solve_factors(
        r_aug,
        n_rows,
        np.ascontiguousarray(corr, dtype=float),
        reduction_matrix(spec, known_values),
        solve_settings(spec),
        solution,
    )
    theta_red, sd_red, sv, cond, status = solution
    theta = np.zeros((batch, spec.n_params))
    sd = np.zeros((batch, spec.n_params))
    theta[:, spec.free_idx] = theta_red
    sd[:, spec.free_idx] = sd_red
    theta[:, spec.known_idx] = known_values
    rank_deficient = sv[:, -1] <= spec.rank_tol * sv[:, 0]
    return Estimate(
        theta, sd, cond, sv, rank_deficient, n_rows.copy(), status[:, 1] > 0.5, status[:, 0]
    )


def build_rows(spec: EstimatorSpec, dt: float, measured, moment, force=None, in_window=None):
    """The full regressor rows z_k = [chi_k, L_k] of one record per body, by the shared kernel.

    Args:
        measured: gyro samples at t_0..t_K, rad/s (B, K+1, 3).
        moment, force: held over each of the K intervals (B, K, 3).
        in_window: rows that enter Phi (B, K) bool, all by default (every row is returned;
            the window decides which rows' noise bias is summed).

    Returns:
        rows (B, K, P+1) (last column y), the window (B, K) and, with
        ``spec.compensate_bias``, the noise bias of sum z z^T over the window's rows
        (B, P+1, P+1), else None.
    """
    measured = _checked(measured, (None, None, 3), "measured")
    batch, k = measured.shape[0], measured.shape[1] - 1
    if k < 1:
        raise ValueError("measured must hold the start sample and at least one more")
    moment = _checked(moment, (batch, k, 3), "moment")
    force = np.zeros_like(moment) if force is None else _checked(force, (batch, k, 3), "force")
    window = _checked_window(in_window, batch, k)
    n_lin = spec.n_lin
    rows = np.zeros((batch, k, 6 + n_lin))
    state = empty_state(spec, batch)
    state.w_prev[:] = measured[:, 0]
    data = RowData(np.ascontiguousarray(measured[:, 1:]), moment, force, window)
    settings, layout = row_settings(spec, dt), row_layout(spec)
    for b in range(batch):
        _build_rows_body(data, settings, layout, state, b, rows)
    return rows, window, (state.corr if spec.compensate_bias else None)


def estimate_batch(
    spec: EstimatorSpec, dt: float, measured, moment, force=None, in_window=None, known_values=None
) -> Estimate:
    """Batch LSE (Eq. 3b) of whole records: Householder QR of [Phi Y], then the shared solve.

    Arguments as in `build_rows`; ``in_window`` (B, K) selects the rows of Phi; ``known_values``
    (B, len(spec.known)).
    """
    rows, window, corr = build_rows(spec, dt, measured, moment, force, in_window)
    batch = rows.shape[0]
    if known_values is None:
        if spec.known:
            raise ValueError(f"known_values are needed for the known parameters {spec.known}")
        known_values = np.zeros((batch, 0))
    known_values = _checked(known_values, (batch, len(spec.known)), "known_values")
    t = reduction_matrix(spec, known_values)
    p = len(spec.free_idx)
    r_aug = np.zeros((batch, p + 1, p + 1))
    for b in range(batch):
        reduced = rows[b, window[b]] @ t[b].T
        if reduced.shape[0] < p:
            raise ValueError(f"body {b}: {reduced.shape[0]} rows cannot determine {p} parameters")
        factor = np.linalg.qr(reduced, mode="r")
        r_aug[b, : factor.shape[0]] = factor[: p + 1]
    return solve_sqrt_information(spec, r_aug, window.sum(axis=1), corr, known_values)
