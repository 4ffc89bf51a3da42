"""The gyro data model: which parameters an output-error model has, the gyro data it fits,
and the data as the compiled passes take them.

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

The jets' sensitivities are integrated per *response unit* (`response_units`, `passes`
module docstring): a command group (the intervals with one jet set) when a body has no more
groups than fired jets, else a single jet. Used by `fisher` and `posterior` here, by the
estimators (`estimation.ml`, `estimation.map`, `estimation.augmented`), by the engine
(`engine.recording`: `GyroData` of an episode's recording), agents/estimators.py,
massprops/reproduce.py, massprops/bench/estimator.py and scripts/priors_price.py.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import njit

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


BatchData = NamedTuple("BatchData", list(BodyData.__annotations__.items()))
BatchData.__doc__ = """`BodyData` of B bodies, each array with a leading axis B (units padded to
the most)."""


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


NO_JETS = JetGeometry(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2, 3)))
"""The geometry of no jets, for data without jet calibration."""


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
        geometry = NO_JETS
    return (
        BatchData(data.measured, data.moment_origin, data.force, data.com, *arrays),
        geometry,
    )


def checked_theta(model: OutputErrorModel, data: GyroData, theta) -> np.ndarray:
    theta = np.ascontiguousarray(theta, dtype=float)
    if theta.shape != (data.batch, model.n_params):
        raise ValueError(f"theta must have shape {(data.batch, model.n_params)}, got {theta.shape}")
    if not np.all(np.isfinite(theta)):
        raise ValueError("theta contains NaN or inf")
    return theta
