"""The flight world's calibration parameters: what the jets and the gyro may be beside their
nominal model, which jets fired when, and the Gaussian priors the error model implies.

Parameters (SI units, all zero on the nominal plant)
----------------------------------------------------
- per jet j: a thrust scale s_j and two misalignment components a_j1, a_j2 (rad), the direction
  error's components along two unit vectors u_j1, u_j2 perpendicular to the nominal direction
  (`perpendicular_basis`). Jet j's force and moment about the c.m. R are

      F_j' = (1 + s_j) F_j + T (u_j1 a_j1 + u_j2 a_j2),      m_j = (r_j - R) x F_j'

  (T the thrust, r_j the application point; the line of action keeps its point, as in
  `errors.draw_errors`). This parametrizes the force vector exactly: a jet drawn with thrust
  factor f and its direction tilted by theta towards n has s_j = f cos(theta) - 1 and
  a_jk = f sin(theta) n.u_jk, its drawn errors to first order. One combination of each jet's
  three parameters has no moment: dF_j along the lever arm r_j - R. Commands that share a jet
  share its parameters.
- the gyro matrix G = I_3 + D (9 entries D_rc, row r the sensing axis, column c the body axis):
  a sample is y = G w + b + v.
- the gyro bias b (3, rad/s) and a constant disturbance torque d (3, N m, about the c.m.).

Priors (`Priors`)
-----------------
Each error `errors.draw_errors` draws is uniform; its prior is a zero-mean Gaussian with the same
standard deviation:
- U(-e, e) (thrust, gyro scale, gyro bias): e / sqrt(3);
- a direction turned by theta ~ U(0, a) about an axis perpendicular to it, uniform in angle
  phi: its error is sin(theta) (cos(phi) u_1 + sin(phi) u_2), so each perpendicular component
  has E[theta^2] / 2 = a^2 / 6 to first order: SD a / sqrt(6), the two uncorrelated;
- the environment's torques, each of fixed magnitude tau_i along its own uniform direction:
  per axis E[d_c^2] = sum_i tau_i^2 / 3, SD sqrt(sum_i tau_i^2 / 3) (one torque of magnitude
  tau: tau / sqrt(3)).
- the gyro matrix G = diag(1 + s) M, s_c ~ U(-e, e), M's row c the axis e_c turned by
  theta_c ~ U(0, g) as above. Then D = G - I has
      D_cc = (1 + s_c) cos(theta_c) - 1 = s_c + O(theta^2),
      D_cr = (1 + s_c) sin(theta_c) n_cr = theta_c n_cr + O(s theta, theta^3)   (r != c),
  n_c the unit tilt direction perpendicular to e_c: the diagonal has SD e / sqrt(3), the six
  off-diagonal entries g / sqrt(6) (row c's two entries are its tilt's two perpendicular
  components). All nine are uncorrelated (E[s theta cos phi] = E[theta^2 cos phi sin phi] = 0).
  The second-order terms change the SDs by less than 1e-3 of themselves at the flight bounds
  (the diagonal's mean is -g^2/6, 1.3e-5 at g = 0.5 deg, against its SD 5.8e-3).
A zero bound means the parameter is known exactly: it is held at zero, not estimated.
Quantization is not a parameter (at 0.025 deg/s it adds q^2/12, 0.5 % of the noise variance).

Which jets fired (`JetFiring`)
------------------------------
The recorded data hold each sample interval's *nominal* (moment about the origin, force). Every
jet set SAFER's jet selection can fire has a distinct pair (93 sets for the Table 1 geometry,
at least 2.2 N m apart), so `JetFiring.from_commands` looks each pair up among the jet sets of
both action tables; `JetFiring.from_jet_sets` takes them explicitly. The intervals are grouped
by distinct jet set (the command groups, in order of first firing; coast is -1).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import NamedTuple

import numpy as np

from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.world.errors import TORQUE_FIELDS, ErrorSources

GYRO_MATRIX_NAMES = tuple(f"D_{r}{c}" for r in "xyz" for c in "xyz")
"""D's entries row by row: D_rc is sensing axis r's response to body rate c."""
JET_PARAMETER_KINDS = ("s", "a1", "a2")
"""Per jet: thrust scale, misalignment along u_1, misalignment along u_2."""
MATCH_TOL = 1e-6
"""A recorded (moment, force) pair matches a jet set within this (N m and N)."""


def perpendicular_basis(direction: np.ndarray) -> np.ndarray:
    """Two unit vectors perpendicular to the unit ``direction`` (3,) and to each other (2, 3):
    u_1 = unit(direction x e_k), e_k the axis least aligned with it, u_2 = direction x u_1
    (the construction `errors.draw_errors` tilts jets about)."""
    direction = np.asarray(direction, dtype=float)
    helper = np.eye(3)[np.argmin(np.abs(direction))]
    u = np.cross(direction, helper)
    u /= np.linalg.norm(u)
    return np.stack([u, np.cross(direction, u)])


class JetGeometry(NamedTuple):
    """The nominal jets, as the compiled passes take them.

    Attributes:
        positions: application points from the body origin, m (n_jets, 3).
        forces: nominal forces T d_j, N (n_jets, 3).
        perpendicular_forces: T u_j1 and T u_j2, N (n_jets, 2, 3): dF_j/da_j1, dF_j/da_j2.
    """

    positions: np.ndarray
    forces: np.ndarray
    perpendicular_forces: np.ndarray


def jet_geometry(model: SaferModel) -> JetGeometry:
    """The `JetGeometry` of ``model``'s jets."""
    directions = np.array([jet.direction for jet in model.jets])
    return JetGeometry(
        positions=np.ascontiguousarray([jet.position for jet in model.jets], dtype=float),
        forces=np.ascontiguousarray(model.thrust * directions),
        perpendicular_forces=np.ascontiguousarray(
            model.thrust * np.array([perpendicular_basis(d) for d in directions])
        ),
    )


def jet_parameter_names(jet_names: Sequence[str]) -> tuple[str, ...]:
    """``s_<jet>, a1_<jet>, a2_<jet>`` for every jet, jet by jet."""
    return tuple(f"{kind}_{name}" for name in jet_names for kind in JET_PARAMETER_KINDS)


def jet_forcing(geometry: JetGeometry, com: np.ndarray) -> np.ndarray:
    """dm_j/dp of every jet's parameters about the c.m. ``com`` (3,): (n_jets, 3, 3),
    [j, k] = (r_j - R) x dF_j/dp_k for p = (s_j, a_j1, a_j2), N m per unit."""
    arm = geometry.positions - np.asarray(com, dtype=float)
    out = np.empty((arm.shape[0], 3, 3))
    out[:, 0] = np.cross(arm, geometry.forces)
    out[:, 1] = np.cross(arm, geometry.perpendicular_forces[:, 0])
    out[:, 2] = np.cross(arm, geometry.perpendicular_forces[:, 1])
    return out


def _all_jet_sets(model: SaferModel) -> dict[tuple[int, ...], None]:
    """Every jet set either action table of ``model`` can fire (coast included)."""
    from massprops_env.core.physics.jet_select import ACTION_MODES, build_action_table

    sets: dict[tuple[int, ...], None] = {}
    for mode in ACTION_MODES:
        mask = build_action_table(mode, model).jet_mask.reshape(-1, len(model.jets))
        for row in mask:
            sets[tuple(int(j) for j in np.flatnonzero(row))] = None
    return sets


@dataclass(frozen=True, eq=False)
class JetFiring:
    """Which jets B maneuvers fired over every sample interval, grouped by distinct jet set.

    Attributes:
        labels: command group of every interval, -1 for coast (B, K) int64.
        group_jets: the jets of each group (B, C, n_jets) bool; padding groups fire none.
        geometry: the nominal jets (`JetGeometry`).
        jet_names: the jets' names (n_jets,), for the parameters' names.
    """

    labels: np.ndarray
    group_jets: np.ndarray
    geometry: JetGeometry
    jet_names: tuple[str, ...]

    def __post_init__(self) -> None:
        labels = np.ascontiguousarray(self.labels, dtype=np.int64)
        group_jets = np.ascontiguousarray(self.group_jets, dtype=bool)
        n_jets = len(self.jet_names)
        if labels.ndim != 2:
            raise ValueError(f"labels must have shape (B, K), got {labels.shape}")
        if group_jets.ndim != 3 or group_jets.shape[0] != labels.shape[0]:
            raise ValueError(
                f"group_jets must have shape ({labels.shape[0]}, C, {n_jets}), got "
                f"{group_jets.shape}"
            )
        if group_jets.shape[2] != n_jets or self.geometry.positions.shape != (n_jets, 3):
            raise ValueError(
                f"group_jets and geometry must describe the {n_jets} jets of jet_names, got "
                f"{group_jets.shape[2]} and {self.geometry.positions.shape[0]}"
            )
        if labels.size and (labels.min() < -1 or labels.max() >= group_jets.shape[1]):
            raise ValueError(
                f"labels must lie in -1..{group_jets.shape[1] - 1} (C = {group_jets.shape[1]} "
                f"groups), got {labels.min()}..{labels.max()}"
            )
        object.__setattr__(self, "labels", labels)
        object.__setattr__(self, "group_jets", group_jets)
        object.__setattr__(self, "jet_names", tuple(self.jet_names))

    @property
    def batch(self) -> int:
        return self.labels.shape[0]

    @property
    def n_jets(self) -> int:
        return len(self.jet_names)

    @property
    def fired(self) -> np.ndarray:
        """Which jets each maneuver fired at all (B, n_jets) bool."""
        used = np.zeros(self.group_jets.shape[:2], dtype=bool)
        for b in range(self.batch):
            fired_groups = np.unique(self.labels[b][self.labels[b] >= 0])
            used[b, fired_groups] = True
        return np.any(self.group_jets & used[:, :, None], axis=1)

    def subset(self, index) -> JetFiring:
        """The firing of the bodies ``index`` only."""
        index = np.atleast_1d(np.arange(self.batch)[index])
        return JetFiring(self.labels[index], self.group_jets[index], self.geometry, self.jet_names)

    def commands(self) -> tuple[np.ndarray, np.ndarray]:
        """Each group's nominal (moment about the origin, force) (B, C, 3) each, N m and N."""
        moments = np.cross(self.geometry.positions, self.geometry.forces)
        mask = self.group_jets.astype(float)
        return mask @ moments, mask @ self.geometry.forces

    def check_commands(self, moment_origin: np.ndarray, force: np.ndarray) -> None:
        """ValueError unless every interval's nominal ``moment_origin`` and ``force``
        (B, K, 3) are those of its jets (`MATCH_TOL`)."""
        moment_origin = np.asarray(moment_origin, dtype=float)
        force = np.asarray(force, dtype=float)
        if moment_origin.shape != (*self.labels.shape, 3) or force.shape != moment_origin.shape:
            raise ValueError(
                f"jets: the firing covers {self.labels.shape} intervals, the commands "
                f"{moment_origin.shape[:2]}"
            )
        group_m, group_f = self.commands()
        coast = np.zeros((1, 3))
        for b in range(self.batch):
            labels = self.labels[b]  # -1 (coast) picks the appended zero row
            expected_m = np.concatenate([group_m[b], coast])[labels]
            expected_f = np.concatenate([group_f[b], coast])[labels]
            bad = np.flatnonzero(
                (np.abs(expected_m - moment_origin[b]).max(axis=1) > MATCH_TOL)
                | (np.abs(expected_f - force[b]).max(axis=1) > MATCH_TOL)
            )
            if bad.size:
                k = int(bad[0])
                raise ValueError(
                    f"jets: body {b} interval {k}: the jets it says fired give moment "
                    f"{expected_m[k].tolist()} N m and force {expected_f[k].tolist()} N, the "
                    f"data hold {moment_origin[b, k].tolist()} and {force[b, k].tolist()}"
                )

    @classmethod
    def from_jet_sets(cls, model: SaferModel, jet_sets: Sequence[Sequence[Sequence[int]]]):
        """The firing of B maneuvers given the jet indices each interval fired
        (B sequences of K jet-index collections; an empty one is coast)."""
        labels, groups = [], []
        for body in jet_sets:
            index: dict[tuple[int, ...], int] = {}
            row = np.full(len(body), -1, dtype=np.int64)
            for k, jets in enumerate(body):
                key = tuple(sorted({int(j) for j in jets}))
                if any(not 0 <= j < len(model.jets) for j in key):
                    raise ValueError(
                        f"jet_sets: interval {k} names jets {key}; the model has "
                        f"{len(model.jets)} (0..{len(model.jets) - 1})"
                    )
                if key:
                    row[k] = index.setdefault(key, len(index))
            labels.append(row)
            groups.append(list(index))
        if len({len(r) for r in labels}) > 1:
            raise ValueError("jet_sets: every maneuver must have the same number of intervals")
        n = max((len(g) for g in groups), default=0)
        group_jets = np.zeros((len(labels), n, len(model.jets)), dtype=bool)
        for b, body_groups in enumerate(groups):
            for c, key in enumerate(body_groups):
                group_jets[b, c, list(key)] = True
        labels_array = np.stack(labels) if labels else np.zeros((0, 0), dtype=np.int64)
        return cls(labels_array, group_jets, jet_geometry(model), _jet_names(model))

    @classmethod
    def from_commands(cls, model: SaferModel, moment_origin, force) -> JetFiring:
        """The firing of B maneuvers recovered from each interval's nominal (moment about the
        origin, force) (B, K, 3) each: the jet set of ``model``'s action tables with that
        pair. ValueError naming an interval whose pair is no such jet set."""
        moment_origin = np.asarray(moment_origin, dtype=float)
        force = np.asarray(force, dtype=float)
        if (
            moment_origin.ndim != 3
            or moment_origin.shape[2] != 3
            or force.shape != (moment_origin.shape)
        ):
            raise ValueError(
                f"moment_origin and force must have one shape (B, K, 3), got "
                f"{moment_origin.shape} and {force.shape}"
            )
        sets = [s for s in _all_jet_sets(model) if s]
        table_m, table_f, _ = model.jet_set_vectors(sets)
        table = np.concatenate([table_m, table_f], axis=1)  # (S, 6)
        jet_sets = []
        for b in range(moment_origin.shape[0]):
            pairs = np.concatenate([moment_origin[b], force[b]], axis=1)
            unique, inverse = np.unique(pairs, axis=0, return_inverse=True)
            found: list[tuple[int, ...]] = []
            for u, pair in enumerate(unique):
                if not np.any(pair):
                    found.append(())
                    continue
                distance = np.abs(table - pair).max(axis=1)
                best = int(np.argmin(distance))
                if distance[best] > MATCH_TOL:
                    k = int(np.flatnonzero(inverse.ravel() == u)[0])
                    raise ValueError(
                        f"body {b} interval {k}: nominal moment {pair[:3].tolist()} N m and "
                        f"force {pair[3:].tolist()} N are no jet set of the SAFER model; give "
                        "the jets explicitly (JetFiring.from_jet_sets)"
                    )
                found.append(sets[best])
            jet_sets.append([found[i] for i in inverse.ravel()])
        return cls.from_jet_sets(model, jet_sets)


def _jet_names(model: SaferModel) -> tuple[str, ...]:
    return tuple(jet.name for jet in model.jets)


@dataclass(frozen=True)
class Priors:
    """Zero-mean Gaussian priors of the calibration parameters, as SDs (SI units). A zero SD
    holds the parameter at zero (known exactly).

    Attributes:
        thrust_error: SD of each jet's thrust scale s_j (fraction).
        jet_misalignment: SD of each jet's misalignment components a_j1, a_j2, rad.
        gyro_scale_error: SD of the gyro matrix's diagonal entries D_cc (fraction).
        gyro_misalignment: SD of its off-diagonal entries D_rc, rad.
        gyro_bias: SD of each axis's gyro bias b_c, rad/s.
        torque: SD of each axis's constant disturbance torque d_c, N m.
    """

    thrust_error: float = 0.0
    jet_misalignment: float = 0.0
    gyro_scale_error: float = 0.0
    gyro_misalignment: float = 0.0
    gyro_bias: float = 0.0
    torque: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ValueError(f"priors {f.name}={value!r}: must be a number")
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"priors {f.name}={value!r}: must be a non-negative finite SD")
            object.__setattr__(self, f.name, float(value))

    @classmethod
    def from_sources(cls, sources: ErrorSources) -> Priors:
        """The priors of the errors ``sources`` draws (their bounds; see the module
        docstring for the rules)."""
        if not isinstance(sources, ErrorSources):
            raise ValueError(f"sources must be an ErrorSources, got {type(sources).__name__}")
        torque_var = sum(getattr(sources, name) ** 2 for name in TORQUE_FIELDS) / 3.0
        return cls(
            thrust_error=sources.thrust_error / math.sqrt(3.0),
            jet_misalignment=sources.jet_misalignment / math.sqrt(6.0),
            gyro_scale_error=sources.gyro_scale_error / math.sqrt(3.0),
            gyro_misalignment=sources.gyro_misalignment / math.sqrt(6.0),
            gyro_bias=sources.gyro_bias / math.sqrt(3.0),
            torque=math.sqrt(torque_var),
        )

    @classmethod
    def from_bounds(cls, **bounds: float) -> Priors:
        """The priors of explicit error bounds, named as `ErrorSources`' fields (SI units;
        ValueError naming a negative, non-finite or unknown one)."""
        known = {f.name for f in fields(ErrorSources)}
        unknown = sorted(set(bounds) - known)
        if unknown:
            raise ValueError(
                f"unknown error bound {unknown[0]!r}; known: {', '.join(sorted(known))}"
            )
        return cls.from_sources(ErrorSources(**bounds))

    @property
    def jets(self) -> bool:
        """The jets are calibrated (some jet parameter has a prior)."""
        return self.thrust_error > 0 or self.jet_misalignment > 0

    @property
    def jet_free(self) -> int:
        """Free calibration parameters per fired jet (0-3): its thrust scale and two
        misalignment components, those with a prior."""
        return int(self.thrust_error > 0) + 2 * int(self.jet_misalignment > 0)

    @property
    def gyro_matrix(self) -> bool:
        """The gyro matrix is calibrated."""
        return self.gyro_scale_error > 0 or self.gyro_misalignment > 0

    @property
    def any(self) -> bool:
        """Some parameter has a prior (else the model is the nominal one)."""
        return any(getattr(self, f.name) > 0 for f in fields(self))

    def gyro_matrix_sd(self) -> np.ndarray:
        """SDs of D's nine entries, row by row (9,)."""
        return np.where(np.eye(3).ravel() > 0, self.gyro_scale_error, self.gyro_misalignment)

    def jet_sd(self, n_jets: int) -> np.ndarray:
        """SDs of the jets' parameters, jet by jet [s, a1, a2] (3 n_jets,)."""
        per_jet = [self.thrust_error, self.jet_misalignment, self.jet_misalignment]
        return np.tile(per_jet, n_jets)


class CalibrationValues(NamedTuple):
    """The calibration parameters of one episode's drawn errors (`calibration_values`).

    Attributes:
        jets: each jet's [s, a1, a2] (n_jets, 3).
        gyro_matrix: D = G - I, row by row (9,).
        bias: the gyro bias, rad/s (3,).
        torque: the constant disturbance torque, N m (3,).
    """

    jets: np.ndarray
    gyro_matrix: np.ndarray
    bias: np.ndarray
    torque: np.ndarray


def calibration_values(errors, model: SaferModel) -> CalibrationValues:
    """The exact calibration parameters of drawn `errors.EpisodeErrors` (None: the nominal
    plant, all zero): jet j's true force over the thrust, f_j t_j, has s_j = f_j t_j.d_j - 1
    and a_jk = f_j t_j.u_jk; D = G - I; the bias and the torque as drawn (quantization is no
    parameter)."""
    n_jets = len(model.jets)
    if errors is None:
        return CalibrationValues(np.zeros((n_jets, 3)), np.zeros(9), np.zeros(3), np.zeros(3))
    directions = np.array([jet.direction for jet in model.jets])
    basis = np.array([perpendicular_basis(d) for d in directions])
    force = np.asarray(errors.thrust_factor)[:, None] * np.asarray(errors.direction)
    jets = np.column_stack(
        [np.sum(force * directions, axis=1) - 1.0, np.einsum("jkc,jc->jk", basis, force)]
    )
    return CalibrationValues(
        jets,
        (np.asarray(errors.gyro_matrix) - np.eye(3)).ravel(),
        np.array(errors.gyro_bias, dtype=float),
        np.array(errors.torque, dtype=float),
    )
