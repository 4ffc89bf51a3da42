"""Errors of the real jetpack that the flight computer does not know: per-episode draws.

The true plant of an episode can differ from the nominal model the estimators are given in
its jets (thrust magnitude and direction), its gyro (bias, scale factor, axis misalignment,
quantization) and its environment (Table 6's gravity-gradient, aerodynamic and
solar-pressure torques). `ErrorSources` says how large each error may be; `draw_errors`
turns it into one episode's `EpisodeErrors` with the episode's generator, so a seed
reproduces them. Everything is off by default, and with every source off nothing is drawn
and the simulation is bit for bit the idealised one.

Models (each draw independent, uniform within its bound):

- thrust: jet i's thrust is the nominal times 1 + U(-thrust_error, thrust_error);
- jet misalignment: jet i's direction is turned by U(0, jet_misalignment) about an axis
  perpendicular to it, uniform in angle (its line of action still passes through the
  nominal application point, so the error changes both its force and its moment);
- gyro: sample = Q(G w + b + noise), with G = diag(1 + s) M, s_c ~ U(-scale, scale) per axis,
  M's row c the c-th sensing axis turned by U(0, gyro_misalignment) about an axis
  perpendicular to it (a non-orthogonal triad), b_c ~ U(-gyro_bias, gyro_bias) per axis
  (on top of the gyro's constant bias), and Q rounding to the nearest multiple of
  ``gyro_quantization`` (none at 0);
- environment: a constant torque of each magnitude, each along its own direction uniform on
  the sphere (constant in body axes over the minute of a maneuver: Table 6 gives magnitudes
  only, and the paper's argument is that they are small over about 60 s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from massprops_env.core.world.plants import axis_angle_rotation

FRACTION_FIELDS = ("thrust_error", "gyro_scale_error")
ANGLE_FIELDS = ("jet_misalignment", "gyro_misalignment")
MAGNITUDE_FIELDS = (
    "gyro_bias",
    "gyro_quantization",
    "gravity_gradient_torque",
    "aero_torque",
    "solar_torque",
)
TORQUE_FIELDS = ("gravity_gradient_torque", "aero_torque", "solar_torque")


@dataclass(frozen=True)
class ErrorSources:
    """Bounds of the errors drawn per episode (SI units; all off by default).

    Attributes:
        thrust_error: per-jet thrust magnitude error, fraction in [0, 1).
        jet_misalignment: per-jet direction error, rad in [0, pi/2].
        gyro_bias: per-axis gyro bias, rad/s (>= 0).
        gyro_scale_error: per-axis gyro scale-factor error, fraction in [0, 1).
        gyro_misalignment: per-axis sensing-direction error, rad in [0, pi/2].
        gyro_quantization: gyro resolution, rad/s per count (>= 0; 0 = none).
        gravity_gradient_torque: constant torque magnitude, N m (>= 0).
        aero_torque: constant torque magnitude, N m (>= 0).
        solar_torque: constant torque magnitude, N m (>= 0).
    """

    thrust_error: float = 0.0
    jet_misalignment: float = 0.0
    gyro_bias: float = 0.0
    gyro_scale_error: float = 0.0
    gyro_misalignment: float = 0.0
    gyro_quantization: float = 0.0
    gravity_gradient_torque: float = 0.0
    aero_torque: float = 0.0
    solar_torque: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{f.name}={value!r}: must be a non-negative finite number")
            object.__setattr__(self, f.name, float(value))
        for name in FRACTION_FIELDS:
            if getattr(self, name) >= 1.0:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be a fraction below 1")
        for name in ANGLE_FIELDS:
            if getattr(self, name) > math.pi / 2:
                raise ValueError(f"{name}={getattr(self, name)!r}: must be at most pi/2 rad")

    @property
    def jets(self) -> bool:
        """The jets differ from the nominal ones."""
        return self.thrust_error > 0 or self.jet_misalignment > 0

    @property
    def gyro_axes(self) -> bool:
        """The gyro senses G w with G not the identity."""
        return self.gyro_scale_error > 0 or self.gyro_misalignment > 0

    @property
    def torque(self) -> bool:
        """A disturbance torque acts."""
        return any(getattr(self, name) > 0 for name in TORQUE_FIELDS)

    @property
    def any(self) -> bool:
        """Any error is on (else nothing is drawn)."""
        return any(getattr(self, f.name) > 0 for f in fields(self))


@dataclass(frozen=True, eq=False)
class EpisodeErrors:
    """One episode's errors (what the true plant is; the estimators do not know them).

    Attributes:
        thrust_factor: each jet's thrust over the nominal (n_jets,).
        direction: each jet's true unit direction, body axes (n_jets, 3).
        gyro_matrix: G, the sample is G w + bias + noise (3, 3).
        gyro_bias: per-axis bias added to the gyro's constant bias, rad/s (3,).
        quantization: gyro resolution, rad/s per count (0 = none).
        torque: the constant disturbance torque about the c.m., body axes, N m (3,).
    """

    thrust_factor: np.ndarray
    direction: np.ndarray
    gyro_matrix: np.ndarray
    gyro_bias: np.ndarray
    quantization: float
    torque: np.ndarray


def _perpendicular_tilt(rng: np.random.Generator, direction: np.ndarray, angle: float):
    """``direction`` turned by ``angle`` about a random axis perpendicular to it."""
    helper = np.eye(3)[np.argmin(np.abs(direction))]
    u = np.cross(direction, helper)
    u /= np.linalg.norm(u)
    v = np.cross(direction, u)
    phi = rng.uniform(0.0, 2.0 * np.pi)
    axis = np.cos(phi) * u + np.sin(phi) * v
    return axis_angle_rotation(axis, angle) @ direction


def _random_unit(rng: np.random.Generator) -> np.ndarray:
    v = rng.standard_normal(3)
    return v / np.linalg.norm(v)


def draw_errors(
    sources: ErrorSources, rng: np.random.Generator, directions: np.ndarray
) -> EpisodeErrors:
    """One episode's errors for jets with nominal unit ``directions`` (n_jets, 3).

    Draws from ``rng`` in a fixed order (jets, gyro, torques), each source only when it is
    on, so turning one source on does not change another's draws.
    """
    directions = np.asarray(directions, dtype=float)
    n_jets = directions.shape[0]
    factor = np.ones(n_jets)
    if sources.thrust_error > 0:
        factor = 1.0 + rng.uniform(-sources.thrust_error, sources.thrust_error, n_jets)
    true_directions = directions.copy()
    if sources.jet_misalignment > 0:
        for i in range(n_jets):
            angle = rng.uniform(0.0, sources.jet_misalignment)
            true_directions[i] = _perpendicular_tilt(rng, directions[i], angle)
    matrix = np.eye(3)
    if sources.gyro_misalignment > 0:
        for c in range(3):
            angle = rng.uniform(0.0, sources.gyro_misalignment)
            matrix[c] = _perpendicular_tilt(rng, np.eye(3)[c], angle)
    if sources.gyro_scale_error > 0:
        matrix = (1.0 + rng.uniform(-sources.gyro_scale_error, sources.gyro_scale_error, 3))[
            :, None
        ] * matrix
    bias = np.zeros(3)
    if sources.gyro_bias > 0:
        bias = rng.uniform(-sources.gyro_bias, sources.gyro_bias, 3)
    torque = np.zeros(3)
    for name in TORQUE_FIELDS:
        magnitude = getattr(sources, name)
        if magnitude > 0:
            torque = torque + magnitude * _random_unit(rng)
    return EpisodeErrors(factor, true_directions, matrix, bias, sources.gyro_quantization, torque)


def quantize(samples: np.ndarray, quantization: float) -> np.ndarray:
    """Samples rounded to the nearest multiple of ``quantization`` (rad/s; 0 = unchanged)."""
    if quantization <= 0:
        return samples
    return quantization * np.floor(samples / quantization + 0.5)


def true_jet_vectors(
    positions: np.ndarray, thrust: float, errors: EpisodeErrors
) -> tuple[np.ndarray, np.ndarray]:
    """(moment about the origin (n_jets, 3) N m, force (n_jets, 3) N) of each true jet."""
    forces = errors.direction * (thrust * errors.thrust_factor)[:, None]
    return np.cross(positions, forces), forces
