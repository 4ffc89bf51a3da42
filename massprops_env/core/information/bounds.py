"""What the gyro data say about the mass properties: the output-error model, its sensitivities,
the Fisher information, the Cramér–Rao bounds and the posterior (Van Trees) bounds.

Model
-----
Gyro samples y_k = (I_3 + D) w(t_k; theta) + b + v_k, v_k ~ N(0, s^2 I_3), k = first..last,
where w follows Eq. 1 from rest at t_0 (or from unknown rates w_0 at t_first) under the jets'
moments and forces (plus a constant torque d), integrated by the same RK4 as the simulator
(`dynamics`). The parameter vector has blocks, each present when the model has it
(`OutputErrorModel`):

    [I11 I22 I33 I12 I13 I23 | Rx Ry Rz | d_x d_y d_z | w0_x w0_y w0_z | b_x b_y b_z |
      inertia, kg m^2          c.m., m    torque, N m   initial rates     gyro bias
                                                        rad/s             rad/s
     D_xx D_xy .. D_zz | s_j a1_j a2_j for every jet j]
      gyro matrix - I     jet calibration (`calibration`)

Without jet calibration the moment about the c.m. is the data's nominal one,
M = M_origin - R x F (+ d). With it, the data's `calibration.JetFiring` says which jets fired
over every interval, and each jet contributes (r_j - R) x F_j', F_j' = (1 + s_j) F_j +
T (u_j1 a_j1 + u_j2 a_j2); the c.m. columns take the calibrated net force. A priori known
entries (``known``) are held at their given values.

Sensitivities
-------------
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
samples of products of these few columns (`InformationSums`, `information_from_sums`).

Fisher information and bounds
-----------------------------
F = sum_k S_k^T S_k / s^2 over the free parameters; the Cramér–Rao covariance C = F^-1 bounds
any unbiased estimator. As a relative figure comparable to eps,

    crlb_I = sqrt(trace C_II) / |theta_I| x 100 %,   crlb_R likewise for the c.m.,

the RMS relative error of an efficient estimator (its median eps is about 0.7-0.75 of it for a
6-parameter group). Information with a null direction has an infinite bound, reported with
the rank (`RANK_TOL`), never as NaN.

With priors on the calibration (`calibration.Priors`: zero-mean Gaussians), the posterior
(Bayesian, Van Trees) information is J_B = F + P, P = diag(1 / sigma_p^2) on the parameters
with a prior (none on the inertia, the c.m. and the initial rates). Its inverse bounds the
error covariance of any estimator; the inertia's block of J_B^-1 is the Schur complement over
the nuisance parameters. `posterior_bounds` reports, in percent,

    posterior_I      = sqrt(trace C_II) / |theta_I|,
    posterior_shape  = sqrt(trace(G_s C_II G_s^T)) / |s|,  s = theta_I / trace(I),
                       G_s = ds/dtheta_I = (I_6 - s e^T) / trace(I), e = [1 1 1 0 0 0],
    posterior_R      = sqrt(trace C_RR) / |R|  (0 without the c.m.),
    posterior_Iinv_m = sqrt(sum_c trace(A_c C A_c^T) / sum_c |a_c|^2),  a_c = I^-1 m_c,
                       A_c = da_c/dtheta, over the fired command groups c (as
                       `augmented.acceleration_error` scores eps(I^-1 m)).

The bounds as an episode runs (the env's step): per body a `PosteriorState`
(`new_posterior_state`: the sample at rest counted), each decision interval's samples added
by `posterior_interval` under the true plant's moment with the command's response units
active, and `posterior_from_sums` for the four figures (it works in the free parameters'
subspace: the jets fired so far, the calibration with nonzero priors, the inertia and c.m.).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit, prange

from massprops_env.core.physics.dynamics import (
    Held,
    Integration,
    rk4_sample,
    rk4_sensitivity_sample,
    rk4_sensitivity_samples,
)
from massprops_env.core.physics.params import COM_PARAMETER_NAMES, INERTIA_PARAMETER_NAMES
from massprops_env.core.world.calibration import (
    GYRO_MATRIX_NAMES,
    CalibrationValues,
    JetFiring,
    JetGeometry,
    Priors,
    jet_parameter_names,
)

TORQUE_NAMES = ("tau_x", "tau_y", "tau_z")
INITIAL_RATE_NAMES = ("w0_x", "w0_y", "w0_z")
BIAS_NAMES = ("b_x", "b_y", "b_z")
RANK_TOL = 1e-12
"""Eigenvalues of the scaled information below RANK_TOL x the largest count as zero (about
1e-6 on the singular values of the sensitivities: the information's conditioning is squared)."""


class PassLayout(NamedTuple):
    """Where a model's blocks sit in theta and how its data are integrated, as the compiled
    passes take it (`OutputErrorModel.layout`).

    Attributes:
        dt: gyro sample interval, s.
        n_substeps: RK4 steps per sample interval.
        n_com: 3 if the c.m. is a parameter, else 0.
        n_torque: 3 if a constant torque is a parameter, else 0.
        has_w0: 1 if the initial rates are parameters, else 0.
        has_bias: 1 if a gyro bias is a parameter, else 0.
        gyro_at: index of D_xx in theta, -1 without the gyro matrix.
        jets_at: index of the first jet parameter in theta, -1 without jet calibration.
    """

    dt: float
    n_substeps: int
    n_com: int
    n_torque: int
    has_w0: int
    has_bias: int
    gyro_at: int
    jets_at: int


@dataclass(frozen=True)
class OutputErrorModel:
    """Which parameters an output-error model of the gyro data has, and which data it fits.

    Attributes:
        estimate_com: the c.m. is a parameter (else the data's known c.m. is used).
        known: inertia or c.m. names (`PARAMETER_NAMES`) held at given values, not estimated.
        estimate_torque: a constant disturbance torque is a parameter, N m.
        estimate_initial_rate: the rates at the first fitted sample are parameters (the fit
            then needs no data before it); otherwise the body starts at rest at t_0.
        estimate_bias: a constant gyro bias is a parameter, rad/s.
        first_sample: index of the first gyro sample in the fit (0 = t_0, the start at rest).
        estimate_gyro_matrix: the gyro matrix G = I_3 + D is a parameter (D's 9 entries).
        jet_names: the jets whose thrust scale and two misalignments are parameters (every jet
            of the data's `calibration.JetFiring`, in its order; empty: the nominal jets).
        names: every parameter's name, in order (derived).
        free: indices of the estimated parameters (derived).
    """

    estimate_com: bool = False
    known: tuple[str, ...] = ()
    estimate_torque: bool = False
    estimate_initial_rate: bool = False
    estimate_bias: bool = False
    first_sample: int = 0
    estimate_gyro_matrix: bool = False
    jet_names: tuple[str, ...] = ()
    names: tuple[str, ...] = field(init=False)
    free: np.ndarray = field(init=False, compare=False, repr=False)

    def __post_init__(self) -> None:
        jet_names = tuple(str(n) for n in self.jet_names)
        if len(set(jet_names)) != len(jet_names):
            raise ValueError(f"jet_names repeat: {jet_names}")
        object.__setattr__(self, "jet_names", jet_names)
        names = INERTIA_PARAMETER_NAMES + (COM_PARAMETER_NAMES if self.estimate_com else ())
        names += TORQUE_NAMES if self.estimate_torque else ()
        names += INITIAL_RATE_NAMES if self.estimate_initial_rate else ()
        names += BIAS_NAMES if self.estimate_bias else ()
        names += GYRO_MATRIX_NAMES if self.estimate_gyro_matrix else ()
        names += jet_parameter_names(jet_names)
        object.__setattr__(self, "names", names)
        known = tuple(self.known)
        groups = INERTIA_PARAMETER_NAMES + (COM_PARAMETER_NAMES if self.estimate_com else ())
        for name in known:
            if name not in groups:
                raise ValueError(f"known parameter {name!r} is not one of {', '.join(groups)}")
        if len(set(known)) != len(known):
            raise ValueError(f"known parameters repeat: {known}")
        if all(n in known for n in INERTIA_PARAMETER_NAMES):
            raise ValueError("at least one inertia entry must be estimated")
        object.__setattr__(self, "known", known)
        if not (isinstance(self.first_sample, (int, np.integer)) and self.first_sample >= 0):
            raise ValueError(
                f"first_sample must be a non-negative integer, got {self.first_sample!r}"
            )
        free = np.array([i for i, n in enumerate(names) if n not in known], dtype=np.int64)
        object.__setattr__(self, "free", free)

    @classmethod
    def calibrated(
        cls, priors: Priors, jet_names, estimate_com: bool = False, known: tuple[str, ...] = ()
    ) -> OutputErrorModel:
        """The model with a block for every calibration parameter ``priors`` gives a nonzero
        SD (the torque, the bias, the gyro matrix, the jets of ``jet_names``); the blocks with
        zero SDs are known exactly and left out."""
        if not isinstance(priors, Priors):
            raise ValueError(f"priors must be a Priors, got {type(priors).__name__}")
        return cls(
            estimate_com=bool(estimate_com),
            known=tuple(known),
            estimate_torque=priors.torque > 0,
            estimate_bias=priors.gyro_bias > 0,
            estimate_gyro_matrix=priors.gyro_matrix,
            jet_names=tuple(jet_names) if priors.jets else (),
        )

    @property
    def n_params(self) -> int:
        """Parameters in the model, known ones included."""
        return len(self.names)

    @property
    def n_dynamic(self) -> int:
        """Columns of the sensitivity block that the dynamics carry in a model without
        calibration (all but the bias)."""
        return self.n_params - (3 if self.estimate_bias else 0)

    @property
    def calibrates(self) -> bool:
        """The model has the gyro matrix or jet calibration (`calibrated_pass` fits it)."""
        return self.estimate_gyro_matrix or bool(self.jet_names)

    def index(self, block: str) -> slice:
        """Where a block ("inertia", "com", "torque", "initial_rate", "bias", "gyro_matrix",
        "jets") sits in theta."""
        start = 0
        for name, size, present in self._blocks():
            if name == block:
                if not present:
                    raise ValueError(f"the model has no {block} parameters")
                return slice(start, start + size)
            start += size if present else 0
        raise ValueError(f"unknown parameter block {block!r}")

    def _blocks(self) -> tuple[tuple[str, int, bool], ...]:
        return (
            ("inertia", 6, True),
            ("com", 3, self.estimate_com),
            ("torque", 3, self.estimate_torque),
            ("initial_rate", 3, self.estimate_initial_rate),
            ("bias", 3, self.estimate_bias),
            ("gyro_matrix", 9, self.estimate_gyro_matrix),
            ("jets", 3 * len(self.jet_names), bool(self.jet_names)),
        )

    def has(self, block: str) -> bool:
        """The model has the parameter block ``block``."""
        return any(name == block and present for name, _, present in self._blocks())

    def flags(self) -> tuple[int, int, int, int]:
        """(n_com, n_torque, has_initial_rate, has_bias) as the kernels take them."""
        return (
            3 if self.estimate_com else 0,
            3 if self.estimate_torque else 0,
            int(self.estimate_initial_rate),
            int(self.estimate_bias),
        )

    def layout(self, dt: float, n_substeps: int) -> PassLayout:
        """The compiled passes' `PassLayout` of this model for data sampled every ``dt`` (s)
        with ``n_substeps`` RK4 steps per sample."""
        gyro_at = self.index("gyro_matrix").start if self.estimate_gyro_matrix else -1
        jets_at = self.index("jets").start if self.jet_names else -1
        return PassLayout(float(dt), int(n_substeps), *self.flags(), gyro_at, jets_at)

    def theta_of(self, mass_properties, calibration: CalibrationValues | None = None):
        """The parameter vector (n_params,) of the inertia (and c.m.) ``mass_properties``
        (6 or 9,) and ``calibration`` (`calibration.calibration_values`; None: nominal):
        every block the model has, from them; the initial rates zero."""
        mass_properties = np.asarray(mass_properties, dtype=float)
        theta = np.zeros(self.n_params)
        k = 9 if self.estimate_com else 6
        if mass_properties.shape[0] < k:
            raise ValueError(f"mass_properties must have {k} entries, got {mass_properties.shape}")
        theta[:k] = mass_properties[:k]
        if calibration is not None:
            for block, value in (
                ("torque", calibration.torque),
                ("bias", calibration.bias),
                ("gyro_matrix", calibration.gyro_matrix),
                ("jets", np.asarray(calibration.jets).ravel()),
            ):
                if self.has(block):
                    theta[self.index(block)] = value
        return theta

    def prior_sd(self, priors: Priors | None) -> np.ndarray:
        """Every parameter's prior SD (n_params,): inf where it has none (the inertia, the
        c.m., the initial rates, and everything without ``priors``), 0 where it is known
        exactly."""
        sd = np.full(self.n_params, np.inf)
        if priors is None:
            return sd
        if not isinstance(priors, Priors):
            raise ValueError(f"priors must be a Priors or None, got {type(priors).__name__}")
        for block, value in (
            ("torque", priors.torque),
            ("bias", priors.gyro_bias),
            ("gyro_matrix", priors.gyro_matrix_sd()),
            ("jets", priors.jet_sd(len(self.jet_names))),
        ):
            if self.has(block):
                sd[self.index(block)] = value
        return sd


@dataclass(frozen=True, eq=False)
class GyroData:
    """Gyro samples of B maneuvers and what the jets did over every sample interval.

    Attributes:
        measured: gyro samples at t_0..t_K, rad/s (B, K+1, 3).
        moment_origin: the jets' moment about the body origin held over each interval,
            N m (B, K, 3).
        force: the jets' net force held over each interval, N (B, K, 3).
        com: the c.m. the model uses when it does not estimate it, m (B, 3).
        dt: sample interval, s.
        noise_sd: the gyro's white-noise SD per axis, rad/s.
        n_substeps: RK4 steps per sample interval (the simulator's).
        jets: which jets fired over every interval (`calibration.JetFiring`), for models
            that calibrate the jets; None if not known.
    """

    measured: np.ndarray
    moment_origin: np.ndarray
    force: np.ndarray
    com: np.ndarray
    dt: float
    noise_sd: float
    n_substeps: int = 1
    jets: JetFiring | None = None

    def __post_init__(self) -> None:
        measured = _finite(self.measured, "measured")
        if measured.ndim != 3 or measured.shape[2] != 3 or measured.shape[1] < 2:
            raise ValueError(
                f"measured must have shape (B, K+1, 3) with K >= 1, got {measured.shape}"
            )
        batch, k = measured.shape[0], measured.shape[1] - 1
        arrays = {"measured": measured}
        for name, shape in (
            ("moment_origin", (batch, k, 3)),
            ("force", (batch, k, 3)),
            ("com", (batch, 3)),
        ):
            array = _finite(getattr(self, name), name)
            if array.shape != shape:
                raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
            arrays[name] = array
        for name, array in arrays.items():
            object.__setattr__(self, name, array)
        if not (math.isfinite(self.dt) and self.dt > 0):
            raise ValueError(f"dt must be positive, got {self.dt!r}")
        if not (math.isfinite(self.noise_sd) and self.noise_sd >= 0):
            raise ValueError(f"noise_sd must be non-negative, got {self.noise_sd!r}")
        if not (isinstance(self.n_substeps, (int, np.integer)) and self.n_substeps >= 1):
            raise ValueError(f"n_substeps must be a positive integer, got {self.n_substeps!r}")
        object.__setattr__(self, "dt", float(self.dt))
        object.__setattr__(self, "noise_sd", float(self.noise_sd))
        object.__setattr__(self, "n_substeps", int(self.n_substeps))
        if self.jets is not None:
            if not isinstance(self.jets, JetFiring):
                raise ValueError(f"jets must be a JetFiring, got {type(self.jets).__name__}")
            self.jets.check_commands(self.moment_origin, self.force)

    @property
    def batch(self) -> int:
        return self.measured.shape[0]

    @property
    def n_samples(self) -> int:
        """K + 1."""
        return self.measured.shape[1]

    @classmethod
    def from_record(cls, record, noise_sd: float, n_substeps: int = 1, model=None) -> GyroData:
        """The data of a `simulate.Record` (its plants' c.m. as the known c.m.); with the
        record's `safer.SaferModel` ``model``, also which jets fired (`jets`)."""
        jets = None
        if model is not None:
            from massprops_env.core.physics.safer import COMMAND_NAMES

            sets = [model.jets_of(COMMAND_NAMES[c]) for c in record.command]
            jets = JetFiring.from_jet_sets(model, [sets] * record.measured.shape[0])
        return cls(
            measured=record.measured,
            moment_origin=record.moment_origin,
            force=record.force,
            com=np.array([plant.com for plant in record.plants]),
            dt=record.dt,
            noise_sd=noise_sd,
            n_substeps=n_substeps,
            jets=jets,
        )

    def subset(self, index) -> GyroData:
        """The data of the bodies ``index`` only."""
        jets = None if self.jets is None else self.jets.subset(index)
        return GyroData(
            self.measured[index],
            self.moment_origin[index],
            self.force[index],
            self.com[index],
            self.dt,
            self.noise_sd,
            self.n_substeps,
            jets,
        )

    def estimator_moment(self, estimate_com: bool) -> np.ndarray:
        """The moment the paper's LSE takes (B, K, 3), N m: about the body origin when it
        estimates the c.m., else about the known c.m."""
        if estimate_com:
            return self.moment_origin
        return self.moment_origin - np.cross(self.com[:, None, :], self.force)

    def check_fit(self, model: OutputErrorModel) -> None:
        """ValueError if ``model`` cannot be fitted to these data (too few samples)."""
        fitted = self.n_samples - model.first_sample
        if fitted < 1:
            raise ValueError(
                f"first_sample={model.first_sample} is past the data's last sample "
                f"({self.n_samples - 1})"
            )
        if 3 * fitted < len(model.free):
            raise ValueError(
                f"{fitted} gyro samples ({3 * fitted} rates) cannot determine "
                f"{len(model.free)} parameters"
            )
        if model.estimate_com and not np.any(self.force):
            raise ValueError(
                "the c.m. cannot be estimated from these data: no jet force acts in them (only "
                "couples fired), so the c.m. does not enter the motion; fit a model without it"
            )
        if model.jet_names:
            if self.jets is None:
                raise ValueError(
                    "a model that calibrates the jets needs the jets fired over every interval "
                    "(GyroData.jets, a calibration.JetFiring; JetFiring.from_commands recovers "
                    "them from the nominal commands)"
                )
            if model.jet_names != self.jets.jet_names:
                raise ValueError(
                    f"the model calibrates jets {model.jet_names}, the data's jets are "
                    f"{self.jets.jet_names}"
                )


def _finite(value, name: str) -> np.ndarray:
    array = np.ascontiguousarray(value, dtype=float)
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or inf")
    return array


# ----------------------------------------------------------------------------------------------
# Compiled: one pass over a body's data at given parameters
# ----------------------------------------------------------------------------------------------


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
def accumulate_information(sens, n_dynamic, has_bias, info):
    """info += J^T J for one sample, J = [sens (3, n_dynamic) | I_3 if has_bias] (upper
    triangle and mirror kept symmetric)."""
    for i in range(n_dynamic):
        for j in range(i, n_dynamic):
            acc = sens[0, i] * sens[0, j] + sens[1, i] * sens[1, j] + sens[2, i] * sens[2, j]
            info[i, j] += acc
            if j != i:
                info[j, i] += acc
    if has_bias:
        for i in range(n_dynamic):
            for r in range(3):
                info[i, n_dynamic + r] += sens[r, i]
                info[n_dynamic + r, i] += sens[r, i]
        for r in range(3):
            info[n_dynamic + r, n_dynamic + r] += 1.0


@njit(cache=True, fastmath={"contract"})
def integrate_with_sensitivities(
    w, momentum, inertia, inertia_inv, moment, force, dt, n_substeps, n_com, rates, rows
):
    """One interval of K samples under a held ``moment`` (about the c.m.) and ``force``:
    ``w`` (3,) and ``momentum`` = I S (3, p) advanced in place, every sample's rates into
    ``rates`` (K, 3) and its sensitivity rows S (3, p) into the columns 3k..3k+2 of ``rows``
    (p, 3K), for `add_gram`. One call per interval (not per sample) keeps the loop in one
    compiled body."""
    work = np.empty((4, 3, momentum.shape[1] + 3))
    rk4_sensitivity_samples(
        w, momentum, inertia, inertia_inv, Held(moment, force, np.zeros((3, 0))),
        Integration(dt, n_substeps), n_com, rates, rows, work,
    )  # fmt: skip


@njit(cache=True, fastmath={"reassoc", "contract"})
def add_gram(block, m, info):
    """info += B B^T over the first ``m`` columns of ``block`` (p, M): the information of m
    rows of sensitivities stored as columns (contiguous, so the dot products vectorize;
    reassociating their sums is what lets them)."""
    p = block.shape[0]
    for i in range(p):
        for j in range(i, p):
            acc = 0.0
            for k in range(m):
                acc += block[i, k] * block[j, k]
            info[i, j] += acc
            if j != i:
                info[j, i] += acc


class BodyData(NamedTuple):
    """One body's data as the compiled passes take them (`GyroData` row b, `body_of`).

    Attributes:
        measured: gyro samples at t_0..t_K, rad/s (K+1, 3).
        moment_origin: nominal moment about the body origin over each interval, N m (K, 3).
        force: nominal net force over each interval, N (K, 3).
        com: the known c.m., m (3,).
        labels: command group of each interval, -1 coast (K,) (empty without jet calibration).
        group_jets: the jets of each group, 0/1 (C, n_jets).
        group_units: the response units each group activates, 0/1 (C, U).
        unit_jets: the jets each response unit stands for, 0/1 (U, n_jets).
    """

    measured: np.ndarray
    moment_origin: np.ndarray
    force: np.ndarray
    com: np.ndarray
    labels: np.ndarray
    group_jets: np.ndarray
    group_units: np.ndarray
    unit_jets: np.ndarray


class BatchData(NamedTuple):
    """`BodyData` of B bodies, each array with a leading axis B (units padded to the most)."""

    measured: np.ndarray
    moment_origin: np.ndarray
    force: np.ndarray
    com: np.ndarray
    labels: np.ndarray
    group_jets: np.ndarray
    group_units: np.ndarray
    unit_jets: np.ndarray


@njit(cache=True, inline="always")
def body_of(batch, b):
    """Body ``b``'s `BodyData` of a `BatchData` (views, no copies)."""
    return BodyData(
        batch.measured[b],
        batch.moment_origin[b],
        batch.force[b],
        batch.com[b],
        batch.labels[b],
        batch.group_jets[b],
        batch.group_units[b],
        batch.unit_jets[b],
    )


@njit(cache=True)
def output_error_pass(theta, body, layout, first, last, jacobian, jtj, jtr, predicted):
    """Simulate one body at ``theta`` and return sum_{k=first}^{last} |y_k - w_k - b|^2, for a
    model without calibration (``layout``: a `PassLayout` with gyro_at = jets_at = -1;
    ``body``: a `BodyData`, its jet arrays unused).

    With ``jacobian``, also J^T J into ``jtj`` (n, n) and J^T r into ``jtr`` (n,), r the
    residuals (both overwritten). If ``predicted`` (K+1, 3) is not empty, the model's gyro
    samples w_k + b go there for k = first..last. Returns inf if theta's inertia is not
    positive definite or the simulation leaves the finite numbers.
    """
    measured, moment_origin, force, com = body.measured, body.moment_origin, body.force, body.com
    dt, n_substeps = layout.dt, layout.n_substeps
    n_com, n_torque = layout.n_com, layout.n_torque
    has_w0, has_bias = layout.has_w0, layout.has_bias
    n = theta.shape[0]
    n_dynamic = n - (3 if has_bias else 0)
    inertia, inertia_inv = np.empty((3, 3)), np.empty((3, 3))
    if not inertia_of(theta, inertia, inertia_inv):
        return np.inf
    base = 6
    if n_com > 0:
        rx, ry, rz = theta[base], theta[base + 1], theta[base + 2]
        base += 3
    else:
        rx, ry, rz = com[0], com[1], com[2]
    tx, ty, tz = 0.0, 0.0, 0.0
    if n_torque > 0:
        tx, ty, tz = theta[base], theta[base + 1], theta[base + 2]
        base += 3
    sens = np.zeros((3, n_dynamic))
    momentum = np.zeros((3, n_dynamic))  # I S, the sensitivity integrator's state
    work = np.empty((4, 3, n_dynamic + 3))
    w, w_next, moment = np.zeros(3), np.empty(3), np.empty(3)
    forcing = np.eye(3) if n_torque > 0 else np.zeros((3, 0))  # dM/dtau
    integration = Integration(dt, n_substeps)
    start = 0
    if has_w0:
        w[0], w[1], w[2] = theta[base], theta[base + 1], theta[base + 2]
        for r in range(3):
            sens[r, base + r] = 1.0
            for c in range(3):
                momentum[c, base + r] = inertia[c, r]
        start = first
        base += 3
    bx, by, bz = 0.0, 0.0, 0.0
    if has_bias:
        bx, by, bz = theta[base], theta[base + 1], theta[base + 2]
    if jacobian:
        jtj[:, :] = 0.0
        jtr[:] = 0.0
    cost = 0.0
    for k in range(start, last + 1):
        if k > start:
            m, f = moment_origin[k - 1], force[k - 1]
            moment[0] = m[0] - (ry * f[2] - rz * f[1]) + tx
            moment[1] = m[1] - (rz * f[0] - rx * f[2]) + ty
            moment[2] = m[2] - (rx * f[1] - ry * f[0]) + tz
            if jacobian:
                rk4_sensitivity_sample(
                    w,
                    momentum,
                    inertia,
                    inertia_inv,
                    Held(moment, f, forcing),
                    integration,
                    n_com,
                    w_next,
                    sens,
                    work,
                )
            else:
                rk4_sample(w, inertia, inertia_inv, moment, dt, n_substeps, w_next)
                w[0], w[1], w[2] = w_next[0], w_next[1], w_next[2]
            if not (abs(w[0]) < 1e6 and abs(w[1]) < 1e6 and abs(w[2]) < 1e6):
                return np.inf  # diverged (also catches NaN)
        if k < first:
            continue
        if predicted.shape[0] > 0:
            predicted[k, 0], predicted[k, 1], predicted[k, 2] = w[0] + bx, w[1] + by, w[2] + bz
        y = measured[k]
        r0, r1, r2 = y[0] - w[0] - bx, y[1] - w[1] - by, y[2] - w[2] - bz
        cost += r0 * r0 + r1 * r1 + r2 * r2
        if jacobian:
            accumulate_information(sens, n_dynamic, has_bias, jtj)
            for i in range(n_dynamic):
                jtr[i] += sens[0, i] * r0 + sens[1, i] * r1 + sens[2, i] * r2
            if has_bias:
                jtr[n_dynamic] += r0
                jtr[n_dynamic + 1] += r1
                jtr[n_dynamic + 2] += r2
    return cost


# ----------------------------------------------------------------------------------------------
# Compiled: the calibrated model (gyro matrix, jets), its information from a few sums
# ----------------------------------------------------------------------------------------------


class InformationSums(NamedTuple):
    """Sums over gyro samples from which the information of every parameter follows
    (`information_from_sums`). psi_k (3, q) are the integrated sensitivity columns at sample
    k (`psi_columns`: inertia, c.m., the torque's response, 3 per response unit, initial rates),
    G the gyro matrix and w_k the rates (rad/s).

    Attributes:
        gram: sum_k (G psi_k)^T (G psi_k) (q, q), symmetric.
        rate_cross: sum_k w_k[c] (G psi_k)[r, i] at [3 r + c, i] (9, q).
        sens_sum: sum_k (G psi_k) (3, q).
        rate_gram: sum_k w_k w_k^T (3, 3).
        rate_sum: sum_k w_k (3,).
        count: the number of samples summed, in a (1,) array (the sample at rest counts).
    """

    gram: np.ndarray
    rate_cross: np.ndarray
    sens_sum: np.ndarray
    rate_gram: np.ndarray
    rate_sum: np.ndarray
    count: np.ndarray


@njit(cache=True)
def new_sums(q):
    """Zero `InformationSums` for q integrated columns."""
    return InformationSums(
        np.zeros((q, q)),
        np.zeros((9, q)),
        np.zeros((3, q)),
        np.zeros((3, 3)),
        np.zeros(3),
        np.zeros(1),
    )


@njit(cache=True, inline="always")
def add_rates(sums, gs, w):
    """Add one sample's output-side terms to ``sums`` (all but the Gram, which `add_gram`
    adds from a block of samples' rows): ``gs`` = G psi_k (3, q), ``w`` = w_k (3,)."""
    q = gs.shape[1]
    cross, ssum = sums.rate_cross, sums.sens_sum
    for r in range(3):
        for c in range(3):
            wc = w[c]
            row = cross[3 * r + c]
            for i in range(q):
                row[i] += gs[r, i] * wc
        for i in range(q):
            ssum[r, i] += gs[r, i]
    for r in range(3):
        for c in range(3):
            sums.rate_gram[r, c] += w[r] * w[c]
        sums.rate_sum[r] += w[r]
    sums.count[0] += 1.0


@njit(cache=True, inline="always")
def stage_rows(gs, block, at):
    """Copy G psi_k (3, q) into the columns at, at+1, at+2 of ``block`` (q, M), the rows
    `add_gram` folds into the Gram in one pass."""
    for r in range(3):
        for i in range(gs.shape[1]):
            block[i, at + r] = gs[r, i]


GRAM_BLOCK = 64
"""Samples whose rows are folded into the Gram at once (vectorized dot products)."""


@njit(cache=True, inline="always")
def psi_columns(layout, n_units):
    """Where the integrated columns sit: (torque's response, first unit, initial rates, q)."""
    col_torque = 6 + layout.n_com
    col_units = col_torque + layout.n_torque
    col_w0 = col_units + 3 * n_units
    return col_torque, col_units, col_w0, col_w0 + 3 * layout.has_w0


@njit(cache=True, inline="always")
def block_offsets(layout):
    """Where the torque, the initial rates and the bias sit in theta (-1 if absent)."""
    base = 6 + layout.n_com
    torque_at = base if layout.n_torque > 0 else -1
    base += layout.n_torque
    w0_at = base if layout.has_w0 > 0 else -1
    base += 3 * layout.has_w0
    bias_at = base if layout.has_bias > 0 else -1
    return torque_at, w0_at, bias_at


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


@njit(cache=True)
def parameter_transform(layout, n_params, n_units, unit_jets, forcing, transform):
    """The map T from the extended columns [psi (q) | D (9) | b (3)] to the parameters'
    sensitivity columns, into ``transform`` (m, n_params): dy/dtheta_p = sum_e E_e T[e, p]
    (zeroed first). Jet parameter p of jet j: sum over the units u containing j of
    psi_u g_p (``forcing`` (n_jets, 3, 3) at the c.m.)."""
    col_torque, col_units, col_w0, q = psi_columns(layout, n_units)
    torque_at, w0_at, bias_at = block_offsets(layout)
    transform[:, :] = 0.0
    for i in range(6 + layout.n_com):
        transform[i, i] = 1.0
    for r in range(3):
        if torque_at >= 0:
            transform[col_torque + r, torque_at + r] = 1.0
        if w0_at >= 0:
            transform[col_w0 + r, w0_at + r] = 1.0
    ext = q
    if layout.gyro_at >= 0:
        for e in range(9):
            transform[ext + e, layout.gyro_at + e] = 1.0
        ext += 9
    if bias_at >= 0:
        for r in range(3):
            transform[ext + r, bias_at + r] = 1.0
    if layout.jets_at >= 0:
        for u in range(n_units):
            for j in range(unit_jets.shape[1]):
                if unit_jets[u, j] == 0.0:
                    continue
                for k in range(3):
                    p = layout.jets_at + 3 * j + k
                    for r in range(3):
                        transform[col_units + 3 * u + r, p] += forcing[j, k, r]


@njit(cache=True)
def _extended_gram(sums, has_gyro, has_bias, gram):
    """The Gram matrix (m, m) of the extended columns [G psi | D | b] from ``sums``:
    dy/dD_rc = e_r w_c, dy/db = I_3."""
    q = sums.gram.shape[0]
    for i in range(q):
        for j in range(q):
            gram[i, j] = sums.gram[i, j]
    ext = q
    if has_gyro:
        for i in range(q):
            for e in range(9):
                gram[i, q + e] = gram[q + e, i] = sums.rate_cross[e, i]
        for r in range(3):
            for c in range(3):
                for r2 in range(3):
                    for c2 in range(3):
                        value = sums.rate_gram[c, c2] if r == r2 else 0.0
                        gram[q + 3 * r + c, q + 3 * r2 + c2] = value
        ext += 9
    if has_bias:
        for i in range(q):
            for r in range(3):
                gram[i, ext + r] = gram[ext + r, i] = sums.sens_sum[r, i]
        if has_gyro:
            for r in range(3):
                for c in range(3):
                    for r2 in range(3):
                        value = sums.rate_sum[c] if r == r2 else 0.0
                        gram[q + 3 * r + c, ext + r2] = gram[ext + r2, q + 3 * r + c] = value
        for r in range(3):
            for r2 in range(3):
                gram[ext + r, ext + r2] = sums.count[0] if r == r2 else 0.0


@njit(cache=True)
def _congruence(transform, gram, out):
    """out = T^T gram T (n, n), skipping T's zeros (T is sparse)."""
    m, n = transform.shape
    gt = np.zeros((m, n))
    for p in range(n):
        for e in range(m):
            t = transform[e, p]
            if t != 0.0:
                for i in range(m):
                    gt[i, p] += gram[i, e] * t
    for p in range(n):
        for p2 in range(p, n):
            acc = 0.0
            for e in range(m):
                t = transform[e, p]
                if t != 0.0:
                    acc += t * gt[e, p2]
            out[p, p2] = acc
            out[p2, p] = acc


@njit(cache=True)
def information_from_sums(sums, layout, n_params, unit_jets, forcing, jtj):
    """J^T J (n_params, n_params) of every parameter from the samples' `InformationSums`
    (the information times the noise variance), into ``jtj``. ``unit_jets`` (U, n_jets):
    the jets of each response unit; ``forcing``: the jets' dm/dp at the c.m. (n_jets, 3, 3)."""
    n_units = unit_jets.shape[0] if layout.jets_at >= 0 else 0
    q = sums.gram.shape[0]
    m = q + (9 if layout.gyro_at >= 0 else 0) + 3 * layout.has_bias
    gram = np.zeros((m, m))
    _extended_gram(sums, layout.gyro_at >= 0, layout.has_bias > 0, gram)
    transform = np.empty((m, n_params))
    parameter_transform(layout, n_params, n_units, unit_jets, forcing, transform)
    _congruence(transform, gram, jtj)


@njit(cache=True)
def calibrated_pass(theta, body, geometry, layout, first, last, jacobian, jtj, jtr, predicted):
    """`output_error_pass` for a model with the gyro matrix and/or jet calibration: returns
    sum_{k=first}^{last} |y_k - G w_k - b|^2 at ``theta``, with the moments of the data's
    jets (``body.labels``, ``body.group_jets``) calibrated, or the nominal ones.

    With ``jacobian``, J^T J (``jtj``, n x n) and J^T r (``jtr``, n) are assembled from the
    samples' `InformationSums` of the integrated columns psi (`information_from_sums`):
    3 per response unit (``body.group_units``, ``body.unit_jets``) instead of 3 per jet.
    ``predicted`` (K+1, 3), if not empty, receives G w_k + b. inf if the inertia is not
    positive definite or the simulation leaves the finite numbers.
    """
    n = theta.shape[0]
    inertia, inertia_inv = np.empty((3, 3)), np.empty((3, 3))
    if not inertia_of(theta, inertia, inertia_inv):
        return np.inf
    n_com, n_torque, has_bias = layout.n_com, layout.n_torque, layout.has_bias
    torque_at, w0_at, bias_at = block_offsets(layout)
    com = theta[6:9] if n_com > 0 else body.com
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
    n_units = body.unit_jets.shape[0] if has_jets else 0
    n_jets = geometry.positions.shape[0]
    forcing_vectors = np.empty((n_jets, 3, 3))
    jet_forcing_at(geometry, com, forcing_vectors)
    n_groups = body.group_jets.shape[0] if has_jets else 0
    group_moment, group_force = np.zeros((n_groups, 3)), np.zeros((n_groups, 3))
    if has_jets:
        group_commands(
            theta,
            layout.jets_at,
            geometry,
            body.group_jets,
            forcing_vectors,
            group_moment,
            group_force,
        )
    col_w0, q = psi_columns(layout, n_units)[2:]
    sens = np.zeros((3, q))
    momentum = np.zeros((3, q))  # I psi, the sensitivity integrator's state
    work = np.empty((4, 3, q + 3))
    gs = np.empty((3, q))
    forcing = np.zeros((3, n_torque + 3 * n_units))  # dM/d(torque, unit moments)
    for r in range(n_torque):
        forcing[r, r] = 1.0
    w, w_next, moment, force = np.zeros(3), np.empty(3), np.empty(3), np.zeros(3)
    integration = Integration(layout.dt, layout.n_substeps)
    start = 0
    if w0_at >= 0:
        for r in range(3):
            w[r] = theta[w0_at + r]
            sens[r, col_w0 + r] = 1.0
            for c in range(3):
                momentum[c, col_w0 + r] = inertia[c, r]
        start = first
    sums = new_sums(q)
    block = np.empty((q, 3 * GRAM_BLOCK))
    staged = 0
    sens_r, gyro_r, bias_r = np.zeros(q), np.zeros(9), np.zeros(3)
    active = -2
    cost = 0.0
    for k in range(start, last + 1):
        if k > start:
            if has_jets:
                label = body.labels[k - 1]
                for r in range(3):
                    moment[r] = tau[r] + (group_moment[label, r] if label >= 0 else 0.0)
                    force[r] = group_force[label, r] if label >= 0 else 0.0
                if jacobian and label != active:
                    for u in range(n_units):
                        on = label >= 0 and body.group_units[label, u] != 0.0
                        for r in range(3):
                            forcing[r, n_torque + 3 * u + r] = 1.0 if on else 0.0
                    active = label
            else:
                m, f = body.moment_origin[k - 1], body.force[k - 1]
                moment[0] = m[0] - (com[1] * f[2] - com[2] * f[1]) + tau[0]
                moment[1] = m[1] - (com[2] * f[0] - com[0] * f[2]) + tau[1]
                moment[2] = m[2] - (com[0] * f[1] - com[1] * f[0]) + tau[2]
                force[:] = f
            if jacobian:
                rk4_sensitivity_sample(
                    w,
                    momentum,
                    inertia,
                    inertia_inv,
                    Held(moment, force, forcing),
                    integration,
                    n_com,
                    w_next,
                    sens,
                    work,
                )
            else:
                rk4_sample(w, inertia, inertia_inv, moment, layout.dt, layout.n_substeps, w_next)
                w[0], w[1], w[2] = w_next[0], w_next[1], w_next[2]
            if not (abs(w[0]) < 1e6 and abs(w[1]) < 1e6 and abs(w[2]) < 1e6):
                return np.inf  # diverged (also catches NaN)
        if k < first:
            continue
        y = body.measured[k]
        r0 = y[0] - (gyro[0, 0] * w[0] + gyro[0, 1] * w[1] + gyro[0, 2] * w[2]) - bias[0]
        r1 = y[1] - (gyro[1, 0] * w[0] + gyro[1, 1] * w[1] + gyro[1, 2] * w[2]) - bias[1]
        r2 = y[2] - (gyro[2, 0] * w[0] + gyro[2, 1] * w[1] + gyro[2, 2] * w[2]) - bias[2]
        if predicted.shape[0] > 0:
            predicted[k, 0], predicted[k, 1], predicted[k, 2] = y[0] - r0, y[1] - r1, y[2] - r2
        cost += r0 * r0 + r1 * r1 + r2 * r2
        if jacobian:
            for i in range(q):
                s0, s1, s2 = sens[0, i], sens[1, i], sens[2, i]
                gs[0, i] = gyro[0, 0] * s0 + gyro[0, 1] * s1 + gyro[0, 2] * s2
                gs[1, i] = gyro[1, 0] * s0 + gyro[1, 1] * s1 + gyro[1, 2] * s2
                gs[2, i] = gyro[2, 0] * s0 + gyro[2, 1] * s1 + gyro[2, 2] * s2
                sens_r[i] += gs[0, i] * r0 + gs[1, i] * r1 + gs[2, i] * r2
            add_rates(sums, gs, w)
            stage_rows(gs, block, 3 * staged)
            staged += 1
            if staged == GRAM_BLOCK:
                add_gram(block, 3 * staged, sums.gram)
                staged = 0
            for c in range(3):
                gyro_r[c] += r0 * w[c]
                gyro_r[3 + c] += r1 * w[c]
                gyro_r[6 + c] += r2 * w[c]
            bias_r[0] += r0
            bias_r[1] += r1
            bias_r[2] += r2
    if jacobian:
        add_gram(block, 3 * staged, sums.gram)
        information_from_sums(sums, layout, n, body.unit_jets, forcing_vectors, jtj)
        m = q + (9 if layout.gyro_at >= 0 else 0) + 3 * has_bias
        extended = np.empty(m)
        extended[:q] = sens_r
        ext = q
        if layout.gyro_at >= 0:
            extended[q : q + 9] = gyro_r
            ext += 9
        if has_bias:
            extended[ext : ext + 3] = bias_r
        transform = np.empty((m, n))
        parameter_transform(layout, n, n_units, body.unit_jets, forcing_vectors, transform)
        for p in range(n):
            acc = 0.0
            for e in range(m):
                if transform[e, p] != 0.0:
                    acc += transform[e, p] * extended[e]
            jtr[p] = acc
    return cost


@njit(cache=True)
def evaluate_pass(theta, body, geometry, layout, first, last, jacobian, jtj, jtr, predicted):
    """`calibrated_pass` for a model with calibration, else `output_error_pass`."""
    if layout.gyro_at >= 0 or layout.jets_at >= 0:
        return calibrated_pass(
            theta, body, geometry, layout, first, last, jacobian, jtj, jtr, predicted
        )
    return output_error_pass(theta, body, layout, first, last, jacobian, jtj, jtr, predicted)


@njit(cache=True)
def cholesky_in_place(a, floor) -> bool:
    """Cholesky factor a = L L^T into the lower triangle of ``a`` (p, p); False (``a`` left
    partly factored) if a pivot is not above ``floor``."""
    p = a.shape[0]
    for j in range(p):
        d = a[j, j]
        for k in range(j):
            d -= a[j, k] * a[j, k]
        if not d > floor:
            return False
        d = math.sqrt(d)
        a[j, j] = d
        for i in range(j + 1, p):
            acc = a[i, j]
            for k in range(j):
                acc -= a[i, k] * a[j, k]
            a[i, j] = acc / d
    return True


@njit(cache=True)
def relative_bounds(info, scale, group, noise_sd, norms, out) -> bool:
    """Cramér–Rao bounds of two parameter groups from unnormalized information J^T J.

    Args:
        info: J^T J of the free parameters (p, p), with C = noise_sd^2 (J^T J)^-1.
        scale: a typical magnitude per parameter (p,) (conditioning only: G = D info D).
        group: 0 for an inertia entry, 1 for a c.m. coordinate, -1 for other parameters (p,).
        norms: |theta_I| and |theta_R| the bounds are relative to (2,).
        out: receives [crlb_I, crlb_R] in percent (inf if the information is singular).

    Returns:
        False if the information is singular: a Cholesky pivot of G at most `RANK_TOL` x its
        largest diagonal entry (also when some parameter has no information at all).
    """
    p = info.shape[0]
    g = np.empty((p, p))
    top = 0.0
    for i in range(p):
        for j in range(p):
            g[i, j] = info[i, j] * scale[i] * scale[j]
        top = max(top, g[i, i])
    out[0], out[1] = np.inf, np.inf
    if not top > 0.0:
        return False
    if not cholesky_in_place(g, RANK_TOL * top):
        return False
    # diag(G^-1) = column sums of squares of L^-1 (lower triangular, by forward substitution).
    sums = np.zeros(2)
    column = np.empty(p)
    for c in range(p):
        for i in range(p):
            acc = 1.0 if i == c else 0.0
            for k in range(c, i):
                acc -= g[i, k] * column[k]
            column[i] = acc / g[i, i] if i >= c else 0.0
        # (G^-1)_cc = sum_i (L^-1)_ic^2
        diag = 0.0
        for i in range(c, p):
            diag += column[i] * column[i]
        if group[c] >= 0:
            sums[group[c]] += diag * scale[c] * scale[c]
    for k in range(2):
        out[k] = 100.0 * noise_sd * math.sqrt(sums[k]) / norms[k] if norms[k] > 0 else 0.0
    return True


class BoundTargets(NamedTuple):
    """What `posterior_bounds` needs beyond the information: the fired command groups.

    Attributes:
        valid: 1 for a group that fired, 0 for padding (C,).
        group_jets: the jets of each group, 0/1 (C, n_jets) (none without jet calibration).
        group_moment: each group's moment about the c.m. at theta, N m (C, 3).
        group_force: each group's net force at theta, N (C, 3).
        jet_forcing: the jets' dm/dp at the c.m. (n_jets, 3, 3) (`jet_forcing_at`).
    """

    valid: np.ndarray
    group_jets: np.ndarray
    group_moment: np.ndarray
    group_force: np.ndarray
    jet_forcing: np.ndarray


POSTERIOR_FIGURES = ("posterior_I", "posterior_shape", "posterior_R", "posterior_Iinv_m")
"""What `posterior_bounds` writes, in this order (percent)."""


@njit(cache=True)
def pivoted_rank(a, tol) -> int:
    """Numerical rank of the symmetric positive semi-definite ``a`` (p, p) by Cholesky with
    diagonal pivoting: pivots above ``tol`` x the largest diagonal entry count (``a`` is
    overwritten)."""
    p = a.shape[0]
    top = 0.0
    for i in range(p):
        top = max(top, a[i, i])
    if not top > 0.0:
        return 0
    order = np.arange(p)
    for j in range(p):
        best, at = -1.0, j
        for i in range(j, p):
            d = a[order[i], order[i]]
            for k in range(j):
                d -= a[order[i], order[k]] ** 2
            if d > best:
                best, at = d, i
        if not best > tol * top:
            return j
        order[j], order[at] = order[at], order[j]
        pj = order[j]
        root = math.sqrt(best)
        a[pj, pj] = root
        for i in range(j + 1, p):
            pi = order[i]
            acc = a[pi, pj]
            for k in range(j):
                acc -= a[pi, order[k]] * a[pj, order[k]]
            a[pi, pj] = acc / root
            a[pj, pi] = a[pi, pj]
    return p


@njit(cache=True)
def posterior_bounds(fisher, theta, layout, precision, free, targets, out, covariance) -> int:
    """The posterior (Van Trees) bounds of J_B = F + P over the free parameters.

    Args:
        fisher: F = J^T J / s^2 of every parameter (n, n) (1/units^2).
        theta: the parameters the bounds are relative to (n,), SI units.
        layout: the model's `PassLayout` (where the blocks sit).
        precision: 1 / prior SD^2 of every parameter (n,) (0: no prior).
        free: which parameters are estimated (n,) bool (the others are known exactly).
        targets: the fired command groups (`BoundTargets`), for posterior_Iinv_m.
        out: receives [posterior_I, posterior_shape, posterior_R, posterior_Iinv_m] in
            percent (module docstring; posterior_R is 0 without the c.m., posterior_Iinv_m 0
            without a fired group); all inf if J_B is singular.
        covariance: if not empty (n, n), receives J_B^-1 (zero rows and columns for the
            known parameters; inf on the diagonal of the free ones if singular).

    Returns:
        the numerical rank of J_B (scaled to a unit diagonal; `RANK_TOL`); full rank is the
        number of free parameters.
    """
    index = np.flatnonzero(free)
    p = index.shape[0]
    fisher_free = np.empty((p, p))
    for i in range(p):
        for j in range(p):
            fisher_free[i, j] = fisher[index[i], index[j]]
    return free_bounds(fisher_free, index, theta, layout, precision, targets, out, covariance)


@njit(cache=True)
def free_bounds(fisher_free, index, theta, layout, precision, targets, out, covariance) -> int:
    """`posterior_bounds` from the free parameters' information ``fisher_free`` (p, p),
    ``index`` (p,) saying which parameters they are (ascending)."""
    n = theta.shape[0]
    p = index.shape[0]
    where = np.full(n, -1)
    for i in range(p):
        where[index[i]] = i
    scale = np.empty(p)
    g = np.empty((p, p))
    for i in range(p):
        d = fisher_free[i, i] + precision[index[i]]
        scale[i] = 1.0 / math.sqrt(d) if d > 0.0 else 1.0
    for i in range(p):
        for j in range(p):
            g[i, j] = fisher_free[i, j] * scale[i] * scale[j]
        g[i, i] += precision[index[i]] * scale[i] * scale[i]
    backup = g.copy()
    top = 0.0
    for i in range(p):
        top = max(top, g[i, i])
    for k in range(out.shape[0]):
        out[k] = np.inf
    if covariance.shape[0] > 0:
        covariance[:, :] = 0.0
        for i in range(p):
            covariance[index[i], index[i]] = np.inf
    if not (top > 0.0 and cholesky_in_place(g, RANK_TOL * top)):
        return pivoted_rank(backup, RANK_TOL)
    # C = D (L^-T L^-1) D with L^-1 by forward substitution.
    linv = np.zeros((p, p))
    for c in range(p):
        for i in range(c, p):
            acc = 1.0 if i == c else 0.0
            for k in range(c, i):
                acc -= g[i, k] * linv[k, c]
            linv[i, c] = acc / g[i, i]
    cov = np.empty((p, p))
    for i in range(p):
        for j in range(i, p):
            acc = 0.0
            for k in range(j, p):
                acc += linv[k, i] * linv[k, j]
            cov[i, j] = cov[j, i] = acc * scale[i] * scale[j]
    if covariance.shape[0] > 0:
        for i in range(p):
            for j in range(p):
                covariance[index[i], index[j]] = cov[i, j]
    # The inertia's (and c.m.'s) block; known entries have no variance.
    n_block = 6 + layout.n_com
    block = np.zeros((n_block, n_block))
    for a in range(n_block):
        for b in range(n_block):
            if where[a] >= 0 and where[b] >= 0:
                block[a, b] = cov[where[a], where[b]]
    inertia_bound_figures(theta, block, layout.n_com, out)
    out[3] = _acceleration_bound(theta, layout, where, cov, targets)
    return p


@njit(cache=True)
def inertia_bound_figures(theta, cov, n_com, out):
    """posterior_I, posterior_shape and posterior_R (0 without the c.m.) of the inertia's
    (and c.m.'s) covariance ``cov`` (6 + n_com square, zero for known entries) into out[:3],
    percent: RMS relative errors of theta_I, of the shape s = theta_I / tr(I) (C_ss = G_s C_II
    G_s^T, G_s = (I_6 - s e^T) / tr) and of the c.m."""
    norm_i, trace_i = 0.0, 0.0
    for a in range(6):
        norm_i += theta[a] ** 2
        trace_i += cov[a, a]
    out[0] = 100.0 * math.sqrt(trace_i / norm_i) if norm_i > 0.0 else 0.0
    trace = theta[0] + theta[1] + theta[2]
    if trace > 0.0:
        gs = np.empty((6, 6))
        norm_s = 0.0
        for a in range(6):
            s_a = theta[a] / trace
            norm_s += s_a * s_a
            for b in range(6):
                gs[a, b] = ((1.0 if a == b else 0.0) - (s_a if b < 3 else 0.0)) / trace
        acc = 0.0
        for a in range(6):
            for b in range(6):
                for c in range(6):
                    acc += gs[a, b] * cov[b, c] * gs[a, c]
        out[1] = 100.0 * math.sqrt(max(acc, 0.0) / norm_s)
    out[2] = 0.0
    if n_com > 0:
        norm_r, trace_r = 0.0, 0.0
        for k in range(6, 9):
            norm_r += theta[k] ** 2
            trace_r += cov[k, k]
        out[2] = 100.0 * math.sqrt(trace_r / norm_r) if norm_r > 0.0 else 0.0


@njit(cache=True)
def _acceleration_bound(theta, layout, where, cov, targets) -> float:
    """100 sqrt(sum_c trace(A_c C A_c^T) / sum_c |a_c|^2), a_c = I^-1 m_c (percent)."""
    inertia, inertia_inv = np.empty((3, 3)), np.empty((3, 3))
    if not inertia_of(theta, inertia, inertia_inv):
        return np.inf
    p = cov.shape[0]
    num, den = 0.0, 0.0
    rows = np.zeros((3, p))
    basis = np.zeros(3)
    for c in range(targets.valid.shape[0]):
        if targets.valid[c] == 0.0:
            continue
        m = targets.group_moment[c]
        a = np.empty(3)
        for r in range(3):
            a[r] = inertia_inv[r, 0] * m[0] + inertia_inv[r, 1] * m[1] + inertia_inv[r, 2] * m[2]
        den += a[0] ** 2 + a[1] ** 2 + a[2] ** 2
        rows[:, :] = 0.0
        # d a / d theta_e = -I^-1 E_e a, E_e the symmetric unit matrix of inertia entry e.
        for e in range(6):
            if where[e] < 0:
                continue
            basis[:] = 0.0
            if e < 3:
                basis[e] = a[e]
            else:
                i, j = (0, 1) if e == 3 else ((0, 2) if e == 4 else (1, 2))
                basis[i] = a[j]
                basis[j] = a[i]
            for r in range(3):
                rows[r, where[e]] = -(
                    inertia_inv[r, 0] * basis[0] + inertia_inv[r, 1] * basis[1]
                    + inertia_inv[r, 2] * basis[2]
                )  # fmt: skip
        if layout.n_com > 0:  # m = M_origin - R x F: dm/dR_k = -e_k x F
            f = targets.group_force[c]
            for k in range(3):
                if where[6 + k] < 0:
                    continue
                basis[0], basis[1], basis[2] = 0.0, 0.0, 0.0
                if k == 0:
                    basis[1], basis[2] = f[2], -f[1]
                elif k == 1:
                    basis[0], basis[2] = -f[2], f[0]
                else:
                    basis[0], basis[1] = f[1], -f[0]
                for r in range(3):
                    rows[r, where[6 + k]] = (
                        inertia_inv[r, 0] * basis[0] + inertia_inv[r, 1] * basis[1]
                        + inertia_inv[r, 2] * basis[2]
                    )  # fmt: skip
        if layout.jets_at >= 0 and targets.group_jets.shape[0] > c:
            for j in range(targets.group_jets.shape[1]):
                if targets.group_jets[c, j] == 0.0:
                    continue
                for k in range(3):
                    at = where[layout.jets_at + 3 * j + k]
                    if at < 0:
                        continue
                    g = targets.jet_forcing[j, k]
                    for r in range(3):
                        rows[r, at] = (
                            inertia_inv[r, 0] * g[0]
                            + inertia_inv[r, 1] * g[1]
                            + inertia_inv[r, 2] * g[2]
                        )
        for r in range(3):
            for i in range(p):
                if rows[r, i] == 0.0:
                    continue
                acc = 0.0
                for j in range(p):
                    acc += cov[i, j] * rows[r, j]
                num += rows[r, i] * acc
    return 100.0 * math.sqrt(max(num, 0.0) / den) if den > 0.0 else 0.0


class PosteriorState(NamedTuple):
    """One body's running state for the posterior information (`posterior_interval`): the
    integrated columns psi = [inertia | c.m. | torque's response | 3 per response unit] and
    their sums.

    Attributes:
        momentum: I psi, the sensitivity integrator's state (3, q).
        sens: psi at the last sample (3, q).
        work: scratch (4, 3, q + 3).
        gs: scratch for G psi (3, q).
        forcing: dM/d(torque, unit moments) over the interval (3, n_torque + 3 U).
        sums: the `InformationSums` so far.
    """

    momentum: np.ndarray
    sens: np.ndarray
    work: np.ndarray
    gs: np.ndarray
    forcing: np.ndarray
    sums: InformationSums


@njit(cache=True)
def new_posterior_state(layout, n_units):
    """A `PosteriorState` at rest at t_0 for ``layout`` (its n_com, n_torque; no initial
    rates) with ``n_units`` response units: the sample at rest already counted (it informs
    the bias)."""
    q = psi_columns(layout, n_units)[3]
    state = PosteriorState(
        np.zeros((3, q)),
        np.zeros((3, q)),
        np.zeros((4, 3, q + 3)),
        np.zeros((3, q)),
        np.zeros((3, layout.n_torque + 3 * n_units)),
        new_sums(q),
    )
    state.sums.count[0] = 1.0
    return state


@njit(cache=True, fastmath={"contract"})
def posterior_interval(
    w, inertia, inertia_inv, moment, force, active_units, layout, gyro_matrix, state, rates
):
    """Advance one body over K gyro samples held under one jet command and add them to its
    posterior sums (what the env's step does per decision interval).

    Args:
        w: rates, rad/s (3,), advanced in place.
        inertia, inertia_inv: the true inertia and its inverse (3, 3).
        moment: the true moment about the c.m. over the interval, torque included, N m (3,).
        force: the true jets' net force, N (3,) (it drives the c.m. columns).
        active_units: 1 for each response unit the command activates, else 0 (U,).
        layout: the model's `PassLayout` (dt, n_substeps, n_com, n_torque are read).
        gyro_matrix: G, the gyro senses G w (3, 3).
        state: the body's `PosteriorState`.
        rates: receives the rates at the K samples (K, 3) (K = rates.shape[0]).
    """
    n_torque = layout.n_torque
    forcing = state.forcing
    forcing[:, :] = 0.0
    for r in range(n_torque):
        forcing[r, r] = 1.0
    for u in range(active_units.shape[0]):
        if active_units[u] != 0.0:
            for r in range(3):
                forcing[r, n_torque + 3 * u + r] = 1.0
    held = Held(moment, force, forcing)
    integration = Integration(layout.dt, layout.n_substeps)
    out = np.empty(3)
    sens, gs = state.sens, state.gs
    block = np.empty((sens.shape[1], 3 * rates.shape[0]))
    for k in range(rates.shape[0]):
        rk4_sensitivity_sample(
            w,
            state.momentum,
            inertia,
            inertia_inv,
            held,
            integration,
            layout.n_com,
            out,
            sens,
            state.work,
        )
        rates[k, 0], rates[k, 1], rates[k, 2] = out[0], out[1], out[2]
        for i in range(sens.shape[1]):
            s0, s1, s2 = sens[0, i], sens[1, i], sens[2, i]
            for r in range(3):
                gs[r, i] = gyro_matrix[r, 0] * s0 + gyro_matrix[r, 1] * s1 + gyro_matrix[r, 2] * s2
        add_rates(state.sums, gs, out)
        stage_rows(gs, block, 3 * k)
    add_gram(block, 3 * rates.shape[0], state.sums.gram)


@njit(cache=True)
def posterior_from_sums(sums, theta, layout, unit_jets, targets, noise_var, precision, free, out):
    """The posterior bounds of one body from its accumulated `InformationSums` (what the env
    keeps per body): F = J^T J / noise_var by `information_from_sums`, then
    `posterior_bounds` into ``out`` (4,). Returns the rank of J_B."""
    n = theta.shape[0]
    index = np.flatnonzero(free)
    p = index.shape[0]
    n_units = unit_jets.shape[0] if layout.jets_at >= 0 else 0
    q = sums.gram.shape[0]
    m = q + (9 if layout.gyro_at >= 0 else 0) + 3 * layout.has_bias
    gram = np.zeros((m, m))
    _extended_gram(sums, layout.gyro_at >= 0, layout.has_bias > 0, gram)
    transform = np.empty((m, n))
    parameter_transform(layout, n, n_units, unit_jets, targets.jet_forcing, transform)
    columns = np.empty((m, p))  # the free parameters' columns only
    for e in range(m):
        for i in range(p):
            columns[e, i] = transform[e, index[i]]
    fisher_free = np.empty((p, p))
    _congruence(columns, gram, fisher_free)
    for i in range(p):
        for j in range(p):
            fisher_free[i, j] /= noise_var
    return free_bounds(fisher_free, index, theta, layout, precision, targets, out, np.empty((0, 0)))


def _make_information_kernel(parallel: bool):
    loop = prange if parallel else range

    def kernel(theta, batch, geometry, layout, first, last, jacobian, info, predicted):
        # A parallel loop takes arrays and scalars only: the groups are unpacked here and
        # rebuilt inside it.
        measured, moment_origin = batch.measured, batch.moment_origin
        force, com = batch.force, batch.com
        labels, group_jets = batch.labels, batch.group_jets
        group_units, unit_jets = batch.group_units, batch.unit_jets
        positions, forces = geometry.positions, geometry.forces
        perpendicular = geometry.perpendicular_forces
        dt, n_substeps, n_com, n_torque = (
            layout.dt,
            layout.n_substeps,
            layout.n_com,
            layout.n_torque,
        )
        has_w0, has_bias = layout.has_w0, layout.has_bias
        gyro_at, jets_at = layout.gyro_at, layout.jets_at
        n = theta.shape[1]
        for b in loop(theta.shape[0]):
            evaluate_pass(
                theta[b],
                BodyData(
                    measured[b],
                    moment_origin[b],
                    force[b],
                    com[b],
                    labels[b],
                    group_jets[b],
                    group_units[b],
                    unit_jets[b],
                ),
                JetGeometry(positions, forces, perpendicular),
                PassLayout(dt, n_substeps, n_com, n_torque, has_w0, has_bias, gyro_at, jets_at),
                first,
                last,
                jacobian,
                info[b],
                np.empty(n),
                predicted[b],
            )

    return njit(cache=True, parallel=parallel)(kernel)


_information_serial = _make_information_kernel(parallel=False)
_information_parallel = _make_information_kernel(parallel=True)
PARALLEL_MIN_BATCH = 4
"""Batches at least this large are computed on all cores (a body costs milliseconds)."""

_NO_JETS = JetGeometry(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2, 3)))


def response_units(jets: JetFiring) -> tuple[np.ndarray, np.ndarray]:
    """The response units of every body (module docstring): its command groups when it has
    no more of them than fired jets, else its fired jets; padded to the most units of the
    batch. Returns (group_units (B, C, U), unit_jets (B, U, n_jets)), 0/1 floats."""
    fired = jets.fired
    n_groups = jets.group_jets.shape[1]
    per_body = []
    for b in range(jets.batch):
        used = np.unique(jets.labels[b][jets.labels[b] >= 0])
        if used.size <= np.count_nonzero(fired[b]):
            unit_jets = jets.group_jets[b, used].astype(float)
            group_units = np.zeros((n_groups, used.size))
            group_units[used, np.arange(used.size)] = 1.0
        else:
            index = np.flatnonzero(fired[b])
            unit_jets = np.zeros((index.size, jets.n_jets))
            unit_jets[np.arange(index.size), index] = 1.0
            group_units = jets.group_jets[b][:, index].astype(float)
        per_body.append((group_units, unit_jets))
    n_units = max((u.shape[0] for _, u in per_body), default=0)
    group_units = np.zeros((jets.batch, n_groups, n_units))
    unit_jets = np.zeros((jets.batch, n_units, jets.n_jets))
    for b, (g, u) in enumerate(per_body):
        group_units[b, :, : u.shape[0]] = g
        unit_jets[b, : u.shape[0]] = u
    return group_units, unit_jets


def batch_data(model: OutputErrorModel, data: GyroData) -> tuple[BatchData, JetGeometry]:
    """The compiled passes' `BatchData` of ``data`` and the jets' geometry, for ``model``
    (the jet arrays are empty unless the model calibrates the jets)."""
    b = data.batch
    if model.jet_names:
        jets = data.jets
        group_units, unit_jets = response_units(jets)
        arrays = (
            jets.labels,
            np.ascontiguousarray(jets.group_jets, dtype=float),
            group_units,
            unit_jets,
        )
        geometry = jets.geometry
    else:
        arrays = (
            np.zeros((b, 0), dtype=np.int64),
            np.zeros((b, 0, 0)),
            np.zeros((b, 0, 0)),
            np.zeros((b, 0, 0)),
        )
        geometry = _NO_JETS
    return (
        BatchData(data.measured, data.moment_origin, data.force, data.com, *arrays),
        geometry,
    )


def parameter_scale(model: OutputErrorModel, theta: np.ndarray) -> np.ndarray:
    """A typical magnitude of every parameter (B, n_params), for conditioning and step sizes:
    |theta_I| for the inertia entries, |R| (at least 0.1 m) for the c.m., 1e-3 N m for a
    torque, 1 rad/s for initial rates, 1e-3 rad/s for a gyro bias."""
    theta = np.asarray(theta, dtype=float)
    scale = np.empty(theta.shape)
    scale[:, :6] = np.linalg.norm(theta[:, :6], axis=1, keepdims=True)
    for block, value in (("torque", 1e-3), ("initial_rate", 1.0), ("bias", 1e-3)):
        if block in _blocks(model):
            scale[:, model.index(block)] = value
    if model.estimate_com:
        com = model.index("com")
        scale[:, com] = np.maximum(np.linalg.norm(theta[:, com], axis=1, keepdims=True), 0.1)
    return scale


def _blocks(model: OutputErrorModel) -> tuple[str, ...]:
    present = [("com", model.estimate_com), ("torque", model.estimate_torque)]
    present += [("initial_rate", model.estimate_initial_rate), ("bias", model.estimate_bias)]
    return tuple(name for name, on in present if on)


def groups_of(model: OutputErrorModel) -> np.ndarray:
    """Group of every free parameter: 0 inertia, 1 c.m., -1 anything else."""
    group = np.full(model.n_params, -1, dtype=np.int64)
    group[:6] = 0
    if model.estimate_com:
        group[model.index("com")] = 1
    return group[model.free]


def information(model: OutputErrorModel, data: GyroData, theta, last: int | None = None):
    """J^T J of the model's free parameters at ``theta`` (B, n_params): the Fisher
    information times the noise variance, over samples first_sample..last (all by default).

    Returns (B, p, p), p = the free parameters.
    """
    theta = _theta(model, data, theta)
    data.check_fit(model)
    last = data.n_samples - 1 if last is None else int(last)
    info = full_information(model, data, theta, last)
    return info[:, model.free[:, None], model.free[None, :]]


def full_information(model: OutputErrorModel, data: GyroData, theta, last: int | None = None):
    """`information` of every parameter, known ones included (B, n_params, n_params);
    ``theta`` as checked by the caller."""
    last = data.n_samples - 1 if last is None else int(last)
    info = np.empty((data.batch, model.n_params, model.n_params))
    batch, geometry = batch_data(model, data)
    kernel = _information_parallel if data.batch >= PARALLEL_MIN_BATCH else _information_serial
    kernel(
        theta,
        batch,
        geometry,
        model.layout(data.dt, data.n_substeps),
        model.first_sample,
        last,
        True,
        info,
        np.zeros((data.batch, 0, 3)),
    )
    return info


def predict(model: OutputErrorModel, data: GyroData, theta) -> np.ndarray:
    """The model's gyro samples G w_k + b at ``theta`` (B, n_params), rad/s (B, K+1, 3); the
    samples before ``model.first_sample`` are zero."""
    theta = _theta(model, data, theta)
    if model.jet_names:
        data.check_fit(model)
    predicted = np.zeros(data.measured.shape)
    batch, geometry = batch_data(model, data)
    kernel = _information_parallel if data.batch >= PARALLEL_MIN_BATCH else _information_serial
    kernel(
        theta,
        batch,
        geometry,
        model.layout(data.dt, data.n_substeps),
        model.first_sample,
        data.n_samples - 1,
        False,
        np.zeros((data.batch, model.n_params, model.n_params)),
        predicted,
    )
    return predicted


def _theta(model: OutputErrorModel, data: GyroData, theta) -> np.ndarray:
    theta = np.ascontiguousarray(theta, dtype=float)
    if theta.shape != (data.batch, model.n_params):
        raise ValueError(f"theta must have shape {(data.batch, model.n_params)}, got {theta.shape}")
    if not np.all(np.isfinite(theta)):
        raise ValueError("theta contains NaN or inf")
    return theta


@dataclass(frozen=True, eq=False)
class Bounds:
    """Cramér–Rao bounds of B data sets.

    Attributes:
        crlb_I: RMS relative error bound of the inertia entries, percent (inf if singular) (B,).
        crlb_R: the same for the c.m. (None if the model does not estimate it) (B,).
        sd: bound on each parameter's SD, 0 for known ones, inf if singular (B, n_params).
        rank: numerical rank of the scaled information (`RANK_TOL`) (B,).
        singular: the information has a null direction (B,).
    """

    crlb_I: np.ndarray
    crlb_R: np.ndarray | None
    sd: np.ndarray
    rank: np.ndarray
    singular: np.ndarray


def bounds(model: OutputErrorModel, info, theta, noise_sd: float) -> Bounds:
    """The Cramér–Rao bounds of information ``info`` (B, p, p) (J^T J, as `information`
    returns) at parameters ``theta`` (B, n_params) with gyro noise ``noise_sd`` (rad/s)."""
    theta = np.asarray(theta, dtype=float)
    info = np.ascontiguousarray(info, dtype=float)
    batch, p = info.shape[0], len(model.free)
    if info.shape != (batch, p, p):
        raise ValueError(f"info must have shape {(batch, p, p)}, got {info.shape}")
    scale = parameter_scale(model, theta)[:, model.free]
    group = groups_of(model)
    norms = np.zeros((batch, 2))
    norms[:, 0] = np.linalg.norm(theta[:, :6], axis=1)
    if model.estimate_com:
        norms[:, 1] = np.linalg.norm(theta[:, model.index("com")], axis=1)
    relative = np.empty((batch, 2))
    full_rank = np.empty(batch, dtype=bool)
    sd = np.zeros((batch, model.n_params))
    rank = np.empty(batch, dtype=np.int64)
    for b in range(batch):
        full_rank[b] = relative_bounds(info[b], scale[b], group, noise_sd, norms[b], relative[b])
        scaled = info[b] * scale[b][:, None] * scale[b][None, :]
        eig = np.linalg.eigvalsh(scaled)
        rank[b] = int(np.sum(eig > RANK_TOL * max(eig[-1], 0.0))) if eig[-1] > 0 else 0
        if full_rank[b]:
            cov = np.linalg.inv(scaled) * scale[b][:, None] * scale[b][None, :]
            sd[b, model.free] = noise_sd * np.sqrt(np.maximum(np.diag(cov), 0.0))
        else:
            sd[b, model.free] = np.inf
    return Bounds(
        crlb_I=relative[:, 0],
        crlb_R=relative[:, 1] if model.estimate_com else None,
        sd=sd,
        rank=rank,
        singular=~full_rank,
    )


def cramer_rao(model: OutputErrorModel, data: GyroData, theta) -> Bounds:
    """The Cramér–Rao bounds of ``data`` at the true parameters ``theta`` (B, n_params)."""
    return bounds(model, information(model, data, theta), theta, data.noise_sd)


@dataclass(frozen=True, eq=False)
class PosteriorBounds:
    """Posterior (Van Trees) bounds of B data sets under Gaussian priors (module docstring).

    Attributes:
        posterior_I: RMS relative bound of the inertia entries, percent (B,) (inf if
            singular).
        posterior_shape: the same for I / trace(I), percent (B,).
        posterior_R: the same for the c.m., percent (B,), None without it.
        posterior_Iinv_m: RMS relative bound of the fired commands' I^-1 m, percent (B,)
            (0 where nothing fired).
        sd: sqrt(diag J_B^-1) of every parameter (B, n_params), SI units: 0 for the known
            ones, inf if singular.
        rank: numerical rank of J_B (`RANK_TOL`) (B,).
        singular: J_B has a null direction (B,).
        free: which parameters are estimated (B, n_params) (`free_parameters`).
        covariance: J_B^-1 (B, n_params, n_params), zero rows and columns for the known
            parameters (inf on the free ones' diagonal if singular).
    """

    posterior_I: np.ndarray
    posterior_shape: np.ndarray
    posterior_R: np.ndarray | None
    posterior_Iinv_m: np.ndarray
    sd: np.ndarray
    rank: np.ndarray
    singular: np.ndarray
    free: np.ndarray
    covariance: np.ndarray


def free_parameters(model: OutputErrorModel, data: GyroData, priors: Priors | None) -> np.ndarray:
    """Which parameters are estimated per body (B, n_params) bool: the model's free ones,
    except those with a zero prior SD (known exactly) and the calibration of jets the body
    never fired (the data say nothing of them: they keep their prior)."""
    mask = np.zeros((data.batch, model.n_params), dtype=bool)
    mask[:, model.free] = True
    mask &= (model.prior_sd(priors) != 0.0)[None, :]
    if model.jet_names:
        jets = model.index("jets")
        mask[:, jets] &= np.repeat(data.jets.fired, 3, axis=1)
    return mask


def prior_precision(model: OutputErrorModel, priors: Priors | None) -> np.ndarray:
    """1 / prior SD^2 of every parameter (n_params,): 0 without a prior, and 0 for the
    known ones (they are not free)."""
    sd = model.prior_sd(priors)
    precision = np.zeros(model.n_params)
    has = np.isfinite(sd) & (sd > 0)
    precision[has] = 1.0 / sd[has] ** 2
    return precision


def bound_targets(model: OutputErrorModel, data: GyroData, theta: np.ndarray) -> list:
    """Every body's `BoundTargets` at ``theta`` (B, n_params): its fired command groups with
    their moments about its c.m. (calibrated if the model calibrates the jets, else the
    nominal ones) and net forces."""
    from massprops_env.core.world.calibration import jet_forcing

    out = []
    for b in range(data.batch):
        com = theta[b, 6:9] if model.estimate_com else data.com[b]
        if data.jets is not None:
            jets = data.jets
            used = np.zeros(jets.group_jets.shape[1])
            used[np.unique(jets.labels[b][jets.labels[b] >= 0])] = 1.0
            forcing = jet_forcing(jets.geometry, com)
            group_jets = np.ascontiguousarray(jets.group_jets[b], dtype=float)
            moment, force = np.zeros((used.size, 3)), np.zeros((used.size, 3))
            group_commands(
                theta[b],
                model.index("jets").start if model.jet_names else -1,
                jets.geometry,
                group_jets,
                forcing,
                moment,
                force,
            )
            if not model.jet_names:
                group_jets = np.zeros((used.size, jets.n_jets))
        else:
            pairs = np.concatenate([data.moment_origin[b], data.force[b]], axis=1)
            unique = np.unique(pairs[np.any(pairs != 0.0, axis=1)], axis=0)
            used = np.ones(unique.shape[0])
            force = np.ascontiguousarray(unique[:, 3:])
            moment = unique[:, :3] - np.cross(com, force)
            group_jets, forcing = np.zeros((used.size, 0)), np.zeros((0, 3, 3))
        out.append(BoundTargets(used, group_jets, np.ascontiguousarray(moment), force, forcing))
    return out


def posterior(
    model: OutputErrorModel, data: GyroData, theta, priors: Priors | None, info=None
) -> PosteriorBounds:
    """The posterior bounds of ``data`` at the parameters ``theta`` (B, n_params) (the true
    ones, for the bound on any estimator) with ``priors`` on the calibration; ``info``: the
    models' full J^T J (B, n_params, n_params) if already known (`full_information`)."""
    theta = _theta(model, data, theta)
    data.check_fit(model)
    if not data.noise_sd > 0:
        raise ValueError("the posterior bound needs the gyro noise SD (data.noise_sd > 0)")
    if info is None:
        info = full_information(model, data, theta)
    free = free_parameters(model, data, priors)
    precision = prior_precision(model, priors)
    layout = model.layout(data.dt, data.n_substeps)
    figures = np.empty((data.batch, 4))
    cov = np.empty((data.batch, model.n_params, model.n_params))
    rank = np.empty(data.batch, dtype=np.int64)
    for b, targets in enumerate(bound_targets(model, data, theta)):
        fisher = np.ascontiguousarray(info[b]) / data.noise_sd**2
        rank[b] = posterior_bounds(
            fisher, theta[b], layout, precision, free[b], targets, figures[b], cov[b]
        )
    sd = np.sqrt(np.maximum(np.diagonal(cov, axis1=1, axis2=2), 0.0))
    singular = rank < free.sum(axis=1)
    return PosteriorBounds(
        posterior_I=figures[:, 0],
        posterior_shape=figures[:, 1],
        posterior_R=figures[:, 2] if model.estimate_com else None,
        posterior_Iinv_m=figures[:, 3],
        sd=sd,
        rank=rank,
        singular=singular,
        free=free,
        covariance=cov,
    )


@njit(cache=True, parallel=True)
def sensitivity_rollout(
    w, momentum, inertia, inertia_inv, moment, force, dt, n_substeps, n_com, weight, info
):
    """Advance B bodies over K intervals with their sensitivities, adding up the information.

    ``w`` (B, 3) and ``momentum`` (B, 3, p) = I S are advanced in place under ``moment``
    (about the c.m.) and ``force`` (B, K, 3) held over each interval; weight x S^T S of every
    sample is added to ``info`` (B, p, p) (a weight above 1 stands for samples left out of a
    sparse sampling). Returns the peak |w| of each body (B,), rad/s.
    """
    batch, p = w.shape[0], momentum.shape[2]
    peak = np.zeros(batch)
    for b in prange(batch):
        sens = np.empty((3, p))
        work = np.empty((4, 3, p + 3))
        out = np.empty(3)
        no_forcing = np.zeros((3, 0))
        integration = Integration(dt, n_substeps)
        for k in range(moment.shape[1]):
            rk4_sensitivity_sample(
                w[b],
                momentum[b],
                inertia[b],
                inertia_inv[b],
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
                    info[b, i, j] += acc
                    if j != i:
                        info[b, j, i] += acc
    return peak
