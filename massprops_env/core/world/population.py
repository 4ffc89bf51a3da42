"""The crew population: SAFER on a suited astronaut of any size, posture and load.

The paper's mass properties "vary depending on the crew member's size and leg configuration",
"various equipment may be carried", and Table 2 is "somewhat generic". This module models
those changes physically, with a segment model of the crew member in the EMU, and keeps
Table 2 inside: the nominal member (de Leva's reference male in a posture close to the
microgravity neutral body posture, carrying nothing) equals Table 2 exactly.

The crew member is `crew_model`'s segment model (its axes, parts, posture and the sources
and assumptions of its numbers); a population is the ranges its members are drawn from
(`CrewPopulation`).

Calibration to Table 2: the nominal member's model has inertia I_0 about its c.m. c_0. The
residual R = I_Table2 - I_0 is a fixed correction for what the model lacks (the real
hardware's detail); it is treated as a distribution of zero mass and zero first moment, whose
second moment is the same about every point, so a member's plant is

    inertia = I + R,    c.m. = R_Table2 + (c - c_0)   (body frame),

and the nominal member gives Table 2 exactly. For the defaults the nominal segment model's
principal moments are 15.0, 36.3 and 40.6 kg m^2 against Table 2's 18.1, 49.4 and 55.3, and R
is positive definite (eigenvalues 1.2, 10.6 and 19.1 kg m^2): Table 2's generic body carries
more mass far from its c.m. than the model, and the residual keeps that excess fixed while
the modelled parts move.

The bounds the rate shield needs (`CrewPopulation.lambda_min`, `CrewPopulation.com_bounds`)
are certified over the whole population, not sampled (`crew_bounds`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from massprops_env.core.physics.params import MassProperties, check_physical_inertia
from massprops_env.core.physics.safer import TABLE2_COM, TABLE2_INERTIA
from massprops_env.core.world.crew_bounds import certified_com_box, certify_smallest_eigenvalue
from massprops_env.core.world.crew_model import (
    HARDWARE,
    REFERENCE_MASS,
    REFERENCE_STATURE,
    SUIT_LIMB_MASS,
    CrewMembers,
    segment_model,
)
from massprops_env.core.world.intervals import BoxMinimum

OUT_OF_RANGE_FACTOR = 1.5
"""`CrewPopulation.widened` by this factor gives the out-of-range plants."""

_DRAWS_PER_MEMBER = 10
"""Uniform draws per member, always all of them (so a seed's stream does not depend on
whether an item is carried): stature, BMI, legs, left arm, right arm, item or not, item
mass, item position x, y, z."""


def _range(value, name: str) -> tuple[float, float]:
    try:
        lo, hi = (float(v) for v in value)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (low, high), got {value!r}") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(f"{name} must be finite with low <= high, got {value!r}")
    return lo, hi


@dataclass(frozen=True, eq=False)
class CrewPopulation:
    """The crew population that each episode's plant is drawn from (see the module docstring).

    Ranges are (low, high); a member draws each uniformly and independently. Every nominal
    value must lie in its range; the nominal member (nominal values, no item) is Table 2.

    Attributes:
        stature_range: m.
        bmi_range: kg/m^2.
        leg_flexion_range: fractions of the leg joint ranges (0 straight, 1 the maximum).
        arm_range: fractions of the arm joint ranges, drawn per arm (0 down).
        hip_flexion_max, knee_flexion_max: leg joint angles at fraction 1, rad.
        shoulder_flexion_max, elbow_flexion_max: arm joint angles at fraction 1, rad.
        emu_mass_range: EMU mass at the smallest and at the largest stature of
            ``stature_range`` (linear in between and beyond), kg.
        item_probability: chance that a member carries an item.
        item_mass_range: kg (>= 0).
        item_box_lo, item_box_hi: corners of the box the item's centre is drawn in, model
            frame (origin at C7; x forward, y right, z to the feet), m.
        item_size: side of the item's cube, m.
        nominal_stature, nominal_bmi, nominal_leg_flexion, nominal_arm: the nominal member.
        nominal: the plant of the nominal member (Table 2).
        residual: nominal.inertia minus the nominal member's segment model about its c.m.,
            kg m^2 (derived: the calibration, added to every member).
        model_com: the nominal member's c.m. in the model frame, m (derived).
    """

    stature_range: tuple[float, float] = (1.575, 1.905)
    bmi_range: tuple[float, float] = (18.5, 29.0)
    leg_flexion_range: tuple[float, float] = (0.0, 1.0)
    arm_range: tuple[float, float] = (0.0, 1.0)
    hip_flexion_max: float = math.radians(110.0)
    knee_flexion_max: float = math.radians(120.0)
    shoulder_flexion_max: float = math.radians(130.0)
    elbow_flexion_max: float = math.radians(50.0)
    emu_mass_range: tuple[float, float] = (113.4, 124.7)
    item_probability: float = 0.5
    item_mass_range: tuple[float, float] = (1.0, 20.0)
    item_box_lo: tuple[float, float, float] = (0.25, -0.45, -0.10)
    item_box_hi: tuple[float, float, float] = (0.70, 0.45, 0.70)
    item_size: float = 0.3
    nominal_stature: float = REFERENCE_STATURE
    nominal_bmi: float = REFERENCE_MASS / REFERENCE_STATURE**2
    nominal_leg_flexion: float = 0.45
    nominal_arm: float = 0.3
    nominal: MassProperties = field(
        default_factory=lambda: MassProperties(TABLE2_INERTIA, TABLE2_COM)
    )
    residual: np.ndarray = field(init=False, repr=False)
    model_com: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for name in (
            "stature_range",
            "bmi_range",
            "leg_flexion_range",
            "arm_range",
            "emu_mass_range",
            "item_mass_range",
        ):
            object.__setattr__(self, name, _range(getattr(self, name), name))
        for name in ("stature_range", "bmi_range", "emu_mass_range"):
            if getattr(self, name)[0] <= 0:
                raise ValueError(f"{name} must be positive, got {getattr(self, name)!r}")
        if self.item_mass_range[0] < 0:
            raise ValueError(f"item_mass_range must be non-negative, got {self.item_mass_range!r}")
        for name in (
            "hip_flexion_max",
            "knee_flexion_max",
            "shoulder_flexion_max",
            "elbow_flexion_max",
        ):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and 0.0 <= value <= math.pi):
                raise ValueError(f"{name} must lie in [0, pi] rad, got {value!r}")
        value = self.item_probability
        if not (isinstance(value, (int, float)) and 0.0 <= value <= 1.0):
            raise ValueError(f"item_probability must lie in [0, 1], got {value!r}")
        if not (isinstance(self.item_size, (int, float)) and 0.0 <= self.item_size < 2.0):
            raise ValueError(f"item_size must lie in [0, 2) m, got {self.item_size!r}")
        for name in ("item_box_lo", "item_box_hi"):
            value = np.asarray(getattr(self, name), dtype=float)
            if value.shape != (3,) or not np.all(np.isfinite(value)):
                raise ValueError(f"{name} must be three finite numbers (m), got {value!r}")
            object.__setattr__(self, name, tuple(float(v) for v in value))
        if np.any(np.array(self.item_box_lo) > np.array(self.item_box_hi)):
            raise ValueError(
                f"item_box_lo must not exceed item_box_hi, got {self.item_box_lo} and "
                f"{self.item_box_hi}"
            )
        for name, range_name in (
            ("nominal_stature", "stature_range"),
            ("nominal_bmi", "bmi_range"),
            ("nominal_leg_flexion", "leg_flexion_range"),
            ("nominal_arm", "arm_range"),
        ):
            value, (lo, hi) = getattr(self, name), getattr(self, range_name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise ValueError(f"{name}={value!r} must lie in {range_name} {(lo, hi)}")
        if not isinstance(self.nominal, MassProperties):
            raise ValueError(f"nominal must be a MassProperties, got {self.nominal!r}")
        if self.plss_mass <= 0:
            raise ValueError(
                f"emu_mass_range {self.emu_mass_range} leaves no mass for the PLSS at the "
                "nominal stature (the other EMU parts weigh "
                f"{self.emu_mass(self.nominal_stature) - self.plss_mass:.1f} kg)"
            )
        # The calibration: the nominal member's model (no item) about its c.m.
        _, com, inertia = segment_model(self, self.nominal_member(), np.zeros(3))
        residual, model_com = self.nominal.inertia - inertia[0], com[0].copy()
        residual.setflags(write=False)
        model_com.setflags(write=False)
        object.__setattr__(self, "residual", residual)
        object.__setattr__(self, "model_com", model_com)

    # -- members ------------------------------------------------------------------------------

    def emu_mass(self, stature):
        """EMU mass for a crew member of this stature, kg (linear in stature)."""
        (h_lo, h_hi), (e_lo, e_hi) = self.stature_range, self.emu_mass_range
        slope = (e_hi - e_lo) / (h_hi - h_lo) if h_hi > h_lo else 0.0
        return e_lo + slope * (stature - h_lo)

    @property
    def _sized_mass(self) -> float:
        """The size-dependent suit mass at the nominal stature, kg."""
        limbs = 2.0 * sum(SUIT_LIMB_MASS.values())
        return limbs + sum(m for m, _, _, sized in HARDWARE.values() if sized)

    @property
    def plss_mass(self) -> float:
        """The rest of the EMU at the nominal stature (the helmet's mass is fixed), kg."""
        helmet = HARDWARE["helmet"][0]
        return self.emu_mass(self.nominal_stature) - self._sized_mass - helmet

    def suit_size_factor(self, stature):
        """The sized suit parts' mass over their nominal mass (1 at the nominal stature)."""
        return 1.0 + (self.emu_mass(stature) - self.emu_mass(self.nominal_stature)) / (
            self._sized_mass
        )

    def nominal_member(self) -> CrewMembers:
        """The nominal member (Table 2): nominal size and posture, no item."""
        return CrewMembers(
            stature=[self.nominal_stature],
            bmi=[self.nominal_bmi],
            leg_flexion=[self.nominal_leg_flexion],
            left_arm=[self.nominal_arm],
            right_arm=[self.nominal_arm],
            item_mass=[0.0],
            item_position=np.zeros((1, 3)),
        )

    def sample_members(self, rng: np.random.Generator, n: int) -> CrewMembers:
        """n members, uniform in every range; from ``rng`` only (10 uniforms per member)."""
        u = rng.random((int(n), _DRAWS_PER_MEMBER))

        def scale(column, bounds):
            lo, hi = bounds
            return lo + (hi - lo) * u[:, column]

        carries = u[:, 5] < self.item_probability
        box_lo, box_hi = np.array(self.item_box_lo), np.array(self.item_box_hi)
        return CrewMembers(
            stature=scale(0, self.stature_range),
            bmi=scale(1, self.bmi_range),
            leg_flexion=scale(2, self.leg_flexion_range),
            left_arm=scale(3, self.arm_range),
            right_arm=scale(4, self.arm_range),
            item_mass=np.where(carries, scale(6, self.item_mass_range), 0.0),
            item_position=box_lo + (box_hi - box_lo) * u[:, 7:10],
        )

    def mass_properties(self, members: CrewMembers) -> tuple[np.ndarray, np.ndarray]:
        """(inertia about the c.m. (N, 3, 3) kg m^2, c.m. (N, 3) m) of members, body frame.

        inertia = I(member) + residual, c.m. = Table 2's + (c(member) - c(nominal)).
        """
        _, com, inertia = segment_model(self, members, self.model_com)
        inertia = inertia + self.residual
        inertia = 0.5 * (inertia + np.swapaxes(inertia, -1, -2))
        return inertia, self.nominal.com + (com - self.model_com)

    def total_mass(self, members: CrewMembers) -> np.ndarray:
        """Crew, EMU, SAFER and item, kg (N,)."""
        return segment_model(self, members, self.model_com)[0]

    def sample_arrays(self, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """One plant as (inertia (3, 3) kg m^2, c.m. (3,) m), drawn from ``rng`` only (the
        interface of `plants.PlantDistribution.sample_arrays`)."""
        inertia, com = self.mass_properties(self.sample_members(rng, 1))
        return inertia[0], com[0]

    def sample(self, rng: np.random.Generator) -> MassProperties:
        """One validated plant (same draws as `sample_arrays`)."""
        inertia, com = self.sample_arrays(rng)
        check_physical_inertia(inertia, "population plant")
        return MassProperties(inertia, com)

    # -- named plants ---------------------------------------------------------------------------

    def extreme_members(self) -> tuple[tuple[str, CrewMembers], ...]:
        """The population's corners, named: smallest and largest crew (stature and BMI both at
        their low or high end) x legs straight or fully flexed x both arms down or fully raised
        x no item or the heaviest item at the corner of the item box farthest from the nominal
        c.m., and the member with the smallest principal moment (`lambda_min`'s minimiser)."""
        nominal_c = self.model_com
        corners = (
            np.array(np.meshgrid(*zip(self.item_box_lo, self.item_box_hi, strict=True)))
            .reshape(3, -1)
            .T
        )
        far = corners[np.argmax(np.linalg.norm(corners - nominal_c, axis=1))]
        out = []
        for size, (h, b) in (
            ("small", (self.stature_range[0], self.bmi_range[0])),
            ("large", (self.stature_range[1], self.bmi_range[1])),
        ):
            for legs, t_leg in (
                ("legs-straight", self.leg_flexion_range[0]),
                ("legs-flexed", self.leg_flexion_range[1]),
            ):
                for arms, t_arm in (
                    ("arms-down", self.arm_range[0]),
                    ("arms-raised", self.arm_range[1]),
                ):
                    for item, mass in (("no-item", 0.0), ("item", self.item_mass_range[1])):
                        if item == "item" and self.item_probability == 0:
                            continue
                        member = CrewMembers(
                            [h], [b], [t_leg], [t_arm], [t_arm], [mass], far[None, :]
                        )
                        out.append((f"{size}/{legs}/{arms}/{item}", member))
        out.append(("smallest-moment", self._lambda_min_member()))
        return tuple(out)

    def extreme_plants(self) -> tuple[tuple[str, MassProperties], ...]:
        """`extreme_members` as named, validated plants."""
        plants = []
        for name, member in self.extreme_members():
            inertia, com = self.mass_properties(member)
            check_physical_inertia(inertia[0], name)
            plants.append((name, MassProperties(inertia[0], com[0])))
        return tuple(plants)

    def widened(self, factor: float = OUT_OF_RANGE_FACTOR) -> CrewPopulation:
        """The population with every spread scaled by ``factor`` about the nominal member:
        each range (low, high) becomes (nom - f (nom - low), nom + f (high - nom)), the item
        mass range's high end and the item box's sides (about its centre) are scaled by f.

        ``widened(1.5)`` is the out-of-range population: rigid bodies of real masses (the
        BMI and stature stay positive up to f of about 4, else the validation says so) whose
        joint angles may pass the suit's range. Its own `lambda_min` and `triangle_margin`
        certify, as for any population, that every member is physical.
        """
        if not (isinstance(factor, (int, float)) and math.isfinite(factor) and factor >= 1.0):
            raise ValueError(f"factor must be a finite number >= 1, got {factor!r}")

        def about(bounds, nominal):
            lo, hi = bounds
            return (nominal - factor * (nominal - lo), nominal + factor * (hi - nominal))

        h_lo, h_hi = about(self.stature_range, self.nominal_stature)
        centre = 0.5 * (np.array(self.item_box_lo) + np.array(self.item_box_hi))
        half = 0.5 * factor * (np.array(self.item_box_hi) - np.array(self.item_box_lo))
        return replace(
            self,
            stature_range=(h_lo, h_hi),
            bmi_range=about(self.bmi_range, self.nominal_bmi),
            leg_flexion_range=about(self.leg_flexion_range, self.nominal_leg_flexion),
            arm_range=about(self.arm_range, self.nominal_arm),
            emu_mass_range=(float(self.emu_mass(h_lo)), float(self.emu_mass(h_hi))),
            item_mass_range=(self.item_mass_range[0], factor * self.item_mass_range[1]),
            item_box_lo=tuple(centre - half),
            item_box_hi=tuple(centre + half),
        )

    # -- certified bounds -----------------------------------------------------------------------

    @property
    def lambda_min(self) -> float:
        """A certified lower bound of the smallest principal moment over the whole
        population, kg m^2 (every stature, BMI, posture and item in the ranges), by branch and
        bound to 0.1 % of the smallest moment found (`crew_bounds` gives the argument).
        Cached after the first call.
        """
        return self._lambda_min_result.lower_bound

    @property
    def triangle_margin(self) -> float:
        """A certified lower bound over the population of (lambda_1 + lambda_2 - lambda_3) / 2,
        the smallest eigenvalue of tr(I)/2 1 - I (the second moment of the mass
        distribution), kg m^2. Positive: every member obeys the triangle inequality
        (`crew_bounds` gives the argument)."""
        cached = self.__dict__.get("_triangle_cache")
        if cached is None:
            # Only its sign matters (physical or not): a loose tolerance is enough.
            cached = certify_smallest_eigenvalue(self, "second_moment", rel_tol=0.5).lower_bound
            object.__setattr__(self, "_triangle_cache", cached)
        return cached

    @property
    def _lambda_min_result(self) -> BoxMinimum:
        cached = self.__dict__.get("_lambda_min_cache")
        if cached is None:
            cached = certify_smallest_eigenvalue(self, "inertia")
            object.__setattr__(self, "_lambda_min_cache", cached)
        return cached

    def _lambda_min_member(self) -> CrewMembers:
        h, leg, left, right = self._lambda_min_result.best_point
        return CrewMembers(
            [h], [self.bmi_range[0]], [leg], [left], [right], [0.0], np.zeros((1, 3))
        )

    def com_bounds(self, tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
        """A certified box (lo, hi) (3,) m, body frame, holding the c.m. of every member, to
        ``tol`` m (`crew_bounds` gives the argument). Cached per ``tol``."""
        cache = self.__dict__.setdefault("_com_cache", {})
        if tol not in cache:
            cache[tol] = certified_com_box(self, tol)
        return cache[tol]


def principal_axis_tilt(inertia: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The angle between the principal axes of ``inertia`` (..., 3, 3) and those of
    ``reference`` (3, 3), matched by moment (ascending), rad (...,).

    With V and V_ref the eigenvector matrices, the rotation taking the reference axes to the
    plant's is V S V_ref^T for a choice of signs S = diag(+-1) (an eigenvector's sign is
    arbitrary) with det = +1; its angle is arccos((tr - 1)/2), and the smallest over the
    four proper sign choices is the tilt.
    """
    _, axes = np.linalg.eigh(np.asarray(inertia, dtype=float))
    _, ref = np.linalg.eigh(np.asarray(reference, dtype=float))
    cosines = np.einsum("ji,...ji->...i", ref, axes)  # (V_ref^T V)_ii
    parity = np.sign(np.linalg.det(axes) * np.linalg.det(ref))
    best = np.full(cosines.shape[:-1], -np.inf)
    for signs in np.array(np.meshgrid([1, -1], [1, -1], [1, -1])).reshape(3, -1).T:
        trace = cosines @ signs
        proper = parity * np.prod(signs) > 0
        best = np.where(proper, np.maximum(best, trace), best)
    return np.arccos(np.clip((best - 1.0) / 2.0, -1.0, 1.0))
