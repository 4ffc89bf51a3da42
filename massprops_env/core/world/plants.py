"""The distributions that each episode's true plant is drawn from: around Table 2
(`PlantDistribution`), or the crew population (`population.CrewPopulation`)."""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from massprops_env.core.physics.params import MassProperties, check_physical_inertia
from massprops_env.core.world.population import CrewPopulation

PLANT_CHOICES = ("randomized", "nominal", "population")
"""An episode's plant by name: drawn from a `PlantDistribution`, the nominal one, or drawn
from the crew population (`crew_population`)."""


@functools.lru_cache(maxsize=8)
def crew_population(spread: float = 1.0) -> CrewPopulation:
    """The crew population ``plant="population"`` flies: `CrewPopulation()` itself at
    ``spread`` 1, else ``CrewPopulation().widened(spread)`` (every range scaled by ``spread``
    about the nominal member; 1.5 gives the out-of-range plants).

    One instance per spread and process: its certified bounds (`CrewPopulation.lambda_min`,
    `CrewPopulation.com_bounds`, which the rate shield needs) are a branch and bound each and
    are cached on the instance, so every env of a process computes them once. ValueError naming
    ``population_spread`` for a spread below 1 or one that leaves no valid population.
    """
    if not (isinstance(spread, (int, float)) and math.isfinite(spread) and spread >= 1.0):
        raise ValueError(f"population_spread={spread!r}: must be a finite number >= 1")
    if spread == 1.0:
        return CrewPopulation()
    try:
        return CrewPopulation().widened(float(spread))
    except ValueError as error:
        raise ValueError(
            f"population_spread={spread!r}: the widened crew population is not valid ({error})"
        ) from None


def axis_angle_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation matrix turning by ``angle`` (rad) about the unit ``axis`` (Rodrigues)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + np.sin(angle) * k + (1.0 - np.cos(angle)) * (k @ k)


@dataclass(frozen=True, eq=False)
class PlantDistribution:
    """Mass properties around a nominal body.

    A draw scales each nominal principal moment by an independent U(1 - moment_spread,
    1 + moment_spread) (redrawn until the moments obey the triangle inequality, so every
    plant is physical), turns the principal axes by an angle U(0, axis_tilt) about an axis
    uniform on the sphere, and offsets the c.m. by U(-com_offset, com_offset) m per axis.

    Attributes:
        nominal: the body drawn around (Table 2).
        moment_spread: relative half-width of the principal-moment factors (0 <= . < 0.5).
        axis_tilt: largest principal-axis rotation, rad.
        com_offset: largest c.m. offset per axis, m.
    """

    nominal: MassProperties
    moment_spread: float = 0.1
    axis_tilt: float = float(np.deg2rad(10.0))
    com_offset: float = 0.02

    def __post_init__(self) -> None:
        if not 0.0 <= self.moment_spread < 0.5:
            raise ValueError(f"moment_spread must lie in [0, 0.5), got {self.moment_spread!r}")
        if not 0.0 <= self.axis_tilt <= np.pi / 2:
            raise ValueError(f"axis_tilt must lie in [0, pi/2] rad, got {self.axis_tilt!r}")
        if not (np.isfinite(self.com_offset) and self.com_offset >= 0):
            raise ValueError(f"com_offset must be non-negative, got {self.com_offset!r}")

    def sample_arrays(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One plant as (inertia (3, 3) kg m^2, c.m. (3,) m); draws come from ``rng`` only.

        Physical by construction (positive moments obeying the triangle inequality, turned
        by a rotation); `sample` also validates it.
        """
        moments, axes = self._principal
        while True:
            scaled = moments * rng.uniform(1 - self.moment_spread, 1 + self.moment_spread, 3)
            if 2.0 * np.max(scaled) < np.sum(scaled):
                break
        direction = rng.standard_normal(3)
        direction /= np.linalg.norm(direction)
        frame = axis_angle_rotation(direction, rng.uniform(0.0, self.axis_tilt)) @ axes
        inertia = (frame * scaled) @ frame.T
        inertia = 0.5 * (inertia + inertia.T)
        com = self.nominal.com + rng.uniform(-self.com_offset, self.com_offset, 3)
        return inertia, com

    def sample(self, rng: np.random.Generator) -> MassProperties:
        """One validated plant (same draws as `sample_arrays`)."""
        inertia, com = self.sample_arrays(rng)
        check_physical_inertia(inertia)
        return MassProperties(inertia, com)

    @property
    def _principal(self) -> tuple[np.ndarray, np.ndarray]:
        cached = self.__dict__.get("_principal_cache")
        if cached is None:
            cached = np.linalg.eigh(self.nominal.inertia)
            object.__setattr__(self, "_principal_cache", cached)
        return cached
