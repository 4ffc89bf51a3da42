"""The SAFER model of Tanygin & Williams (1997): Table 1 (jets, gyro) and Table 2 (mass properties).

One consistent jet geometry
---------------------------
Table 1 gives every jet command's moment about the centre of mass (c.m.) and, for the single
jets, about the body-frame origin. With Table 2's c.m. the two halves disagree (see
``../shared/notes/safer-model.md``), so this model matches the moments about the c.m. *exactly*
(they drive the dynamics) and derives the origin moments from the geometry; `table1_comparison`
prints both beside the paper's.

- Rotation couples: two jets of 3.6 N firing in opposite directions, placed symmetrically about
  Table 2's c.m. (roll: jets along +-z offset along y; pitch: +-x offset along z; yaw: +-y offset
  along x) with the lever arm that gives Table 1's couple moment. A couple has zero net force,
  so its moment is the same about any point.
- Single jets (+x, +y, +z): the line of action is fixed by Table 1's c.m. moments (two
  coordinates perpendicular to the thrust); the application point is placed level with the
  c.m. along the thrust axis (moments do not depend on it).
- Negative commands (-roll, -x, ...), which the paper fires but does not describe: mirrored
  jets acting along the same lines in the opposite direction, so each moment is the negative
  of the positive command's.

Jet-seconds count one jet firing for one second (a couple is two jets): the single spin-up
uses 10, the triple spin-up 30 and the thrusting maneuver 68.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from massprops_env.core.physics.params import GyroParams, Jet, MassProperties

THRUST_N = 3.6
"""Thrust of one jet, N (Table 1)."""

TABLE2_INERTIA = np.array([[50.07, 3.5, -7.4], [3.5, 52.66, 2.1], [-7.4, 2.1, 20.07]])
"""Table 2 inertia matrix about the c.m., kg m^2 (the matrix holds -Ixy etc.)."""

TABLE2_COM = np.array([4.86, 30.34, 43.46]) * 1e-2
"""Table 2 c.m. from the body origin, m (the garbled cell read as [4.86 30.34 43.46] cm)."""

TABLE1_CM_MOMENTS = MappingProxyType(
    {
        "+roll": (2.9254, 0.0, 0.0),
        "+pitch": (0.0, 3.0448, 0.0),
        "+yaw": (0.0, 0.0, 2.2458),
        "+x": (0.0, -1.5795, 1.1122),
        "+y": (1.5198, 0.0, -0.1731),
        "+z": (-1.0525, 0.1731, 0.0),
    }
)
"""Table 1 moments about the c.m., N m."""

TABLE1_ORIGIN_MOMENTS = MappingProxyType(
    {"+x": (0.0, -0.0299, 0.0299), "+y": (-0.0299, 0.0, 0.0), "+z": None}
)
"""Table 1 moments of the single jets about the body origin, N m (+z's cell is garbled)."""

ROTATION_AXES = ("roll", "pitch", "yaw")
TRANSLATION_AXES = ("x", "y", "z")
COMMAND_NAMES = (
    "coast",
    "+roll",
    "-roll",
    "+pitch",
    "-pitch",
    "+yaw",
    "-yaw",
    "+x",
    "-x",
    "+y",
    "-y",
    "+z",
    "-z",
)
"""The 13 elementary jet commands, in the order of the env's Discrete(13) actions."""

# The translation axis each couple's jets fire along: firing that couple with a translation
# on the same axis would put one couple jet against the translation jet (an opposing pair).
COUPLE_THRUST_AXIS = MappingProxyType({"roll": "z", "pitch": "x", "yaw": "y"})
MAX_JETS_PER_CYCLE = 4


def _unit(axis: int, sign: float) -> np.ndarray:
    e = np.zeros(3)
    e[axis] = sign
    return e


def _build_jets(
    thrust: float, com: np.ndarray
) -> tuple[tuple[Jet, ...], dict[str, tuple[int, ...]]]:
    jets: list[Jet] = []
    commands: dict[str, tuple[int, ...]] = {"coast": ()}
    # Couples: (moment axis, thrust axis, lever axis). r = com +- lever * e_lever,
    # F = +-thrust * e_thrust, and e_lever x e_thrust = +e_moment for each line below.
    couples = {"roll": (0, 2, 1), "pitch": (1, 0, 2), "yaw": (2, 1, 0)}
    for name, (m_axis, f_axis, l_axis) in couples.items():
        moment = TABLE1_CM_MOMENTS[f"+{name}"][m_axis]
        lever = moment / (2.0 * thrust)
        for sign, label in ((1.0, "+"), (-1.0, "-")):
            first = len(jets)
            for side in (1.0, -1.0):
                position = com + side * lever * _unit(l_axis, 1.0)
                jets.append(
                    Jet(f"{label}{name}{'ab'[side < 0]}", position, _unit(f_axis, sign * side))
                )
            commands[f"{label}{name}"] = (first, first + 1)
    # Single jets: moment about c.m. = rho x F with F = thrust e_a fixes rho's components
    # perpendicular to e_a: rho = (e_a x M) / thrust.
    for axis, name in enumerate(TRANSLATION_AXES):
        moment = np.array(TABLE1_CM_MOMENTS[f"+{name}"])
        rho = np.cross(_unit(axis, 1.0), moment) / thrust
        for sign, label in ((1.0, "+"), (-1.0, "-")):
            commands[f"{label}{name}"] = (len(jets),)
            jets.append(Jet(f"{label}{name}", com + rho, _unit(axis, sign)))
    return tuple(jets), commands


@dataclass(frozen=True, eq=False)
class SaferModel:
    """SAFER's jets, gyro and nominal mass properties.

    Attributes:
        thrust: thrust of one jet, N.
        nominal: Table 2 mass properties (the plant the geometry was built around).
        gyro: rate-gyro parameters (50 Hz, 0.1 deg/s white noise).
        jets: every jet (derived from ``thrust`` and ``nominal``).
        commands: elementary command name -> indices of the jets it fires (read it, do not
            change it: it is derived from the jets).
    """

    thrust: float = THRUST_N
    nominal: MassProperties = field(
        default_factory=lambda: MassProperties(TABLE2_INERTIA, TABLE2_COM)
    )
    gyro: GyroParams = field(default_factory=GyroParams)
    jets: tuple[Jet, ...] = field(init=False)
    commands: dict[str, tuple[int, ...]] = field(init=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.thrust) and self.thrust > 0):
            raise ValueError(f"thrust must be positive and finite, got {self.thrust!r}")
        jets, commands = _build_jets(float(self.thrust), self.nominal.com)
        object.__setattr__(self, "jets", jets)
        object.__setattr__(self, "commands", commands)  # a dict, so that models pickle

    def jets_of(self, command: str) -> tuple[int, ...]:
        """Jet indices of an elementary command, ValueError for an unknown name."""
        try:
            return self.commands[command]
        except KeyError:
            raise ValueError(
                f"unknown jet command {command!r}; known: {', '.join(COMMAND_NAMES)}"
            ) from None

    def jet_set_vectors(self, jet_sets) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Moment about the origin, net force and jet count of each set of jets.

        Args:
            jet_sets: sequence of K iterables of jet indices fired together.

        Returns:
            (moment_origin (K, 3) N m, force (K, 3) N, n_jets (K,)).
        """
        positions = np.array([jet.position for jet in self.jets])
        forces = np.array([jet.direction for jet in self.jets]) * self.thrust
        moments = np.cross(positions, forces)
        k = len(jet_sets)
        moment_origin, force, n_jets = np.zeros((k, 3)), np.zeros((k, 3)), np.zeros(k, dtype=int)
        for row, jet_set in enumerate(jet_sets):
            index = np.asarray(sorted(set(jet_set)), dtype=int)
            moment_origin[row] = moments[index].sum(axis=0)
            force[row] = forces[index].sum(axis=0)
            n_jets[row] = index.size
        return moment_origin, force, n_jets

    def command_vectors(self, commands=COMMAND_NAMES):
        """`jet_set_vectors` of elementary commands given by name."""
        return self.jet_set_vectors([self.jets_of(name) for name in commands])


def moment_about_com(moment_origin: np.ndarray, force: np.ndarray, com: np.ndarray) -> np.ndarray:
    """Moment about the c.m. of jets with the given moment about the origin and net force.

    sum (r_i - R) x F_i = sum r_i x F_i - R x F_bar  (N m; broadcasts over leading axes).
    """
    return moment_origin - np.cross(com, force)


def table1_comparison(model: SaferModel | None = None) -> list[dict]:
    """Rows comparing the model's moments with Table 1, for printing.

    Each row: command, the model's moment about the c.m. and about the origin (N m), and the
    paper's values (None where Table 1 has none or the cell is garbled).
    """
    model = model or SaferModel()
    names = list(TABLE1_CM_MOMENTS)
    moment_origin, force, _ = model.command_vectors(names)
    moment_cm = moment_about_com(moment_origin, force, model.nominal.com)
    return [
        {
            "command": name,
            "cm_model": moment_cm[i].tolist(),
            "cm_paper": list(TABLE1_CM_MOMENTS[name]),
            "origin_model": moment_origin[i].tolist(),
            "origin_paper": (
                list(TABLE1_ORIGIN_MOMENTS[name]) if TABLE1_ORIGIN_MOMENTS.get(name) else None
            ),
        }
        for i, name in enumerate(names)
    ]
