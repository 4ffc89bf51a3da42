"""Typed, frozen, validated parameters of the plant, the jets and the gyro.

SI units throughout: kg m^2, m, N, s, rad/s. Degrees appear only in the named constructors.
Arrays stored here are copies made read-only, so a parameter object cannot change after it
has been validated.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

# theta = [I11, I22, I33, I12, I13, I23]: the inertia matrix's own entries (the paper's
# I_hat = [Ix, Iy, Iz, -Ixy, -Ixz, -Iyz]), then the centre of mass [Rx, Ry, Rz] in the full model.
INERTIA_PARAMETER_NAMES = ("I11", "I22", "I33", "I12", "I13", "I23")
COM_PARAMETER_NAMES = ("Rx", "Ry", "Rz")
PARAMETER_NAMES = INERTIA_PARAMETER_NAMES + COM_PARAMETER_NAMES
_UPPER = ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))


def _frozen_array(value, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be numeric with shape {shape}, got {value!r}") from error
    if array.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {array.shape}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be finite, got {array.tolist()}")
    array.setflags(write=False)
    return array


def inertia_to_theta(inertia: np.ndarray) -> np.ndarray:
    """[I11, I22, I33, I12, I13, I23] of a (..., 3, 3) inertia matrix, kg m^2."""
    inertia = np.asarray(inertia, dtype=float)
    return np.stack([inertia[..., i, j] for i, j in _UPPER], axis=-1)


def theta_to_inertia(theta: np.ndarray) -> np.ndarray:
    """The symmetric (..., 3, 3) inertia matrix of theta[..., :6], kg m^2."""
    theta = np.asarray(theta, dtype=float)
    inertia = np.empty((*theta.shape[:-1], 3, 3))
    for k, (i, j) in enumerate(_UPPER):
        inertia[..., i, j] = theta[..., k]
        inertia[..., j, i] = theta[..., k]
    return inertia


def check_physical_inertia(inertia: np.ndarray, name: str = "inertia") -> np.ndarray:
    """Principal moments (ascending) of a physical inertia matrix, or ValueError naming why not.

    Physical: finite, symmetric, positive definite, and its principal moments obey the
    triangle inequality (each at most the sum of the other two), as for any real mass
    distribution.
    """
    inertia = np.asarray(inertia, dtype=float)
    if inertia.shape != (3, 3):
        raise ValueError(f"{name} must be a 3x3 matrix, got shape {inertia.shape}")
    if not np.all(np.isfinite(inertia)):
        raise ValueError(f"{name} must be finite, got {inertia.tolist()}")
    scale = np.max(np.abs(inertia))
    if not np.allclose(inertia, inertia.T, rtol=0.0, atol=1e-12 * max(scale, 1.0)):
        raise ValueError(f"{name} must be symmetric, got {inertia.tolist()}")
    moments = np.linalg.eigvalsh(inertia)
    if moments[0] <= 0.0:
        raise ValueError(
            f"{name} must be positive definite; its principal moments are {moments.tolist()} kg m^2"
        )
    # The largest moment is the only one that can break the inequality.
    if moments[2] > moments[0] + moments[1] + 1e-12 * moments[2]:
        raise ValueError(
            f"{name} is not physical: principal moments {moments.tolist()} kg m^2 break the "
            "triangle inequality (largest > sum of the other two)"
        )
    return moments


@dataclass(frozen=True, eq=False)
class MassProperties:
    """A rigid body's mass properties.

    Attributes:
        inertia: inertia matrix about the centre of mass in body axes, kg m^2 (3x3, the matrix
            holds -Ixy etc. off the diagonal).
        com: centre of mass from the body-frame origin, body axes, m (3,).
    """

    inertia: np.ndarray
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        inertia = _frozen_array(self.inertia, (3, 3), "inertia")
        check_physical_inertia(inertia)
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "com", _frozen_array(self.com, (3,), "com"))

    @property
    def theta(self) -> np.ndarray:
        """[I11, I22, I33, I12, I13, I23, Rx, Ry, Rz] (kg m^2, m)."""
        return np.concatenate([inertia_to_theta(self.inertia), self.com])

    @property
    def principal_moments(self) -> np.ndarray:
        """Principal moments of inertia, ascending, kg m^2."""
        return np.linalg.eigvalsh(self.inertia)

    @classmethod
    def from_theta(cls, theta) -> MassProperties:
        theta = np.asarray(theta, dtype=float)
        if theta.shape not in ((6,), (9,)):
            raise ValueError(f"theta must have 6 or 9 entries, got shape {theta.shape}")
        com = theta[6:] if theta.shape == (9,) else np.zeros(3)
        return cls(inertia=theta_to_inertia(theta[:6]), com=com)


@dataclass(frozen=True, eq=False)
class Jet:
    """One body-fixed jet.

    Attributes:
        name: label, e.g. "roll+a".
        position: point of application from the body-frame origin, body axes, m.
        direction: unit thrust direction, body axes.
    """

    name: str
    position: np.ndarray
    direction: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "position", _frozen_array(self.position, (3,), f"{self.name}.position")
        )
        direction = _frozen_array(self.direction, (3,), f"{self.name}.direction")
        norm = float(np.linalg.norm(direction))
        if abs(norm - 1.0) > 1e-12:
            raise ValueError(f"{self.name}.direction must be a unit vector, got norm {norm}")
        object.__setattr__(self, "direction", direction)


@dataclass(frozen=True, eq=False)
class GyroParams:
    """A three-axis rate gyro.

    Attributes:
        rate_hz: sample rate, Hz (the paper's on-orbit data: 50 Hz).
        noise_sd: white Gaussian noise, standard deviation per axis, rad/s.
        bias: constant bias per axis, rad/s (off by default).
    """

    rate_hz: float = 50.0
    noise_sd: float = float(np.deg2rad(0.1))
    bias: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if not (np.isfinite(self.rate_hz) and self.rate_hz > 0):
            raise ValueError(f"rate_hz must be positive and finite, got {self.rate_hz!r}")
        if not (np.isfinite(self.noise_sd) and self.noise_sd >= 0):
            raise ValueError(f"noise_sd must be non-negative and finite, got {self.noise_sd!r}")
        object.__setattr__(self, "rate_hz", float(self.rate_hz))
        object.__setattr__(self, "noise_sd", float(self.noise_sd))
        object.__setattr__(self, "bias", _frozen_array(self.bias, (3,), "bias"))

    @property
    def dt(self) -> float:
        """Sample interval, s."""
        return 1.0 / self.rate_hz

    @classmethod
    def from_degrees(cls, rate_hz: float = 50.0, noise_sd_deg_s: float = 0.1, bias_deg_s=(0, 0, 0)):
        """Build from noise and bias in deg/s."""
        return cls(
            rate_hz, float(np.deg2rad(noise_sd_deg_s)), np.deg2rad(np.asarray(bias_deg_s, float))
        )
