"""The crew population: SAFER on a suited astronaut of any size, posture and load.

The paper's mass properties "vary depending on the crew member's size and leg configuration",
"various equipment may be carried", and Table 2 is "somewhat generic". This module models
those changes physically, with a segment model of the crew member in the EMU, and keeps
Table 2 inside: the nominal member (de Leva's reference male in a posture close to the
microgravity neutral body posture, carrying nothing) equals Table 2 exactly.

Model
-----
Body axes are SAFER's, the paper's roll, pitch and yaw axes: x out of the chest, y to the
crew member's right, z toward the feet (right-handed; Table 2's smallest moment is about z,
the long axis). The segment model is built in a frame with these axes and its origin at the
crew member's 7th cervical vertebra (C7), held at the suit's neck ring for every crew size.

A member is the sum of rigid parts, each with its mass m, centre r and own inertia J:

- 14 crew segments (de Leva 1996, Table 4, male: head (vertex-C7), trunk (C7-mid-hip), and
  per side upper arm, forearm, hand, thigh, shank, foot), mass = fraction x crew mass, length
  = de Leva's x stature / 1.741 m, own inertia m (r L)^2 about the segment's axes with de
  Leva's radii of gyration r (fractions of its length L);
- the suit's soft parts ride on the limb they cover (arm, glove, leg, boot masses below, with
  the radii of gyration of that limb);
- rigid hardware fixed to the suit: helmet with visor, hard upper torso (HUT) with the display
  and control module, life-support backpack (PLSS) with its secondary oxygen pack, the lower
  torso's waist and brief (at the crew member's hips), and SAFER;
- optionally one carried item, a uniform cube at a point in front of the crew member.

Posture is set by two joint-angle fractions per limb group: legs (both alike) flex at the hip
by t * hip_flexion_max and at the knee by t * knee_flexion_max, the thigh swinging forward
and the shank back; each arm flexes at the shoulder by t * shoulder_flexion_max (raised
forward) and at the elbow by t * elbow_flexion_max. A segment's axis at angle theta from +z
toward +x points along (sin theta, 0, cos theta), and its own inertia in body axes is

    J_xx = m L^2 [(r_x^2 + r_l^2) + (r_x^2 - r_l^2) cos 2 theta] / 2,   J_yy = m L^2 r_y^2,
    J_zz = m L^2 [(r_x^2 + r_l^2) - (r_x^2 - r_l^2) cos 2 theta] / 2,
    J_xz = m L^2 (r_l^2 - r_x^2) sin 2 theta / 2.

The member's mass M = sum m, c.m. c = sum m r / M, and inertia about its c.m.

    I = sum_i [J_i + m_i S(r_i - c)],   S(v) = |v|^2 1 - v v^T.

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

Assumptions and sources (the numbers marked "assumed" are this model's choices)
---------------------------------------------------------------------------------
- Segment mass fractions, lengths, c.m. locations and radii of gyration: de Leva P. (1996),
  "Adjustments to Zatsiorsky-Seluyanov's segment inertia parameters", J. Biomechanics 29(9),
  Table 4, male (reference stature 1.741 m, mass 73.0 kg). The male table is used for every
  crew member (the female table differs by a few percent per segment). The "sagittal" radius
  is taken about the antero-posterior axis (x) and the "transverse" one about the
  medio-lateral axis (y), as in Gurchiek's reading of the table; they differ little.
- Segments scale geometrically with stature (lengths and radii of gyration in proportion);
  segment masses in proportion to the crew mass, whatever the build (an assumption).
- Crew size: stature uniform in 1.575-1.905 m, NASA's published astronaut candidate
  requirement of 62-75 in (close to NASA-STD-3000/MSIS's design range from the 5th-percentile
  Japanese female to the 95th-percentile American male, about 149-190 cm as commonly quoted;
  not re-checked against the standard's tables here); body mass from a body-mass index
  uniform in 18.5-29 kg/m^2 (assumed: WHO normal to overweight, for a medically selected
  crew), so 46-105 kg and a total of 198-287 kg with suit, SAFER and item. Uniform, not a
  census distribution: the population is a design envelope.
- Nominal crew: de Leva's reference male (1.741 m, 73.0 kg, BMI 24.1).
- Posture: nominal legs at 0.45 of the range (hip 49.5 deg, knee 54 deg), close to the MSIS
  neutral body posture (NASA-STD-3000 Fig. 3.3.4.3-1: trunk-thigh angle about 128 deg, knee
  angle about 133 deg, i.e. flexions of about 52 and 47 deg, as commonly quoted; Mount et al.
  2003, NASA TM-2003-104805, found wide individual variation around it). Range: legs straight
  to hip 110 deg and knee 120 deg (assumed, a tuck in the pressurised suit); arms from
  straight down to shoulder 130 deg and elbow 50 deg (assumed), nominal 0.3 of that. Legs
  move together, arms each on their own (one arm at the hand controller, say), all in
  sagittal planes.
- Masses: SAFER 38.6 kg ("vehicle weight is 85 pounds", NASA JSC SAFER description). EMU
  113.4-124.7 kg ("a flight configuration EMU weighs about 250-275 lbs., depending upon the
  size and configuration of hardware components selected", Hamilton Sundstrand, the EMU's
  maker); assumed to grow linearly with the crew member's stature over the crew range, the
  size-dependent part carried by the HUT, arms, gloves, waist, legs and boots. Their split
  (HUT with DCM 20 kg, each arm 2 + 1.5 kg and glove 1.5 kg, waist and brief 8 kg, each leg
  3.5 + 3 kg and boot 2.5 kg, helmet with visor 6 kg, the PLSS the rest, about 57 kg) and
  the hardware's placement and size (`HARDWARE`) are assumed.
- Carried item: with probability 0.5, a uniform cube of 0.3 m and 1-20 kg (assumed: hand
  tools to a tool bag or a small orbital replacement unit), its centre uniform in a box in
  front of the chest within reach (assumed, `item_box_lo`/`item_box_hi`, model frame).
- Joint centres: shoulders 0.1034 x stature either side of the mid-line and 0.023 x stature
  below C7; hips 0.0488 x stature either side at the trunk's lower end; the foot's c.m.
  0.035 x stature along the shank past the ankle and 0.035 x stature forward (assumed, near
  0.18 m, 0.085 m and 6 cm for the reference male).
- The paper's body axes are read as x forward, y right, z to the feet. With other signs the
  population's tilts and c.m. offsets change direction, not size.

The bounds the rate shield needs (`CrewPopulation.lambda_min`, `CrewPopulation.com_bounds`)
are certified over the whole population, not sampled: see their docstrings.

Measured spans of the default population (100,000 draws, seed 0) against Table 2's sorted
principal moments (18.1, 49.4, 55.3 kg m^2): 0.70-2.04x, 0.64-1.60x and 0.69-1.64x; axes
matched by moment tilted up to 89 deg (median 12 deg, 99th percentile 45 deg: the two larger
moments are close, so their axes swing easily), the minor (long) axis alone up to 37 deg;
c.m. offsets up to 14 cm (median 4 cm). The certified smallest principal moment is 12.06
kg m^2 (0.666x Table 2's), reached by the smallest crew member with legs straight and arms
down; the certified c.m. box is Table 2's c.m. + [-7.9, 10.2] x [-4.2, 4.2] x [-14.9, 8.8] cm.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from types import MappingProxyType

import numpy as np

from massprops_env.core.physics.params import MassProperties, check_physical_inertia
from massprops_env.core.physics.safer import TABLE2_COM, TABLE2_INERTIA
from massprops_env.core.world import intervals as iv
from massprops_env.core.world.intervals import (
    Interval,
    minimize_over_box,
    symmetric_lower_eigenvalue,
)

REFERENCE_STATURE = 1.741
"""de Leva's male reference stature, m (his segment lengths are for it)."""
REFERENCE_MASS = 73.0
"""de Leva's male reference body mass, kg."""

DE_LEVA_MALE = MappingProxyType(
    {  # mass fraction, length (m, at 1.741 m), c.m. from the proximal end (fraction of the
        # length), radii of gyration (fractions of the length) about x (sagittal column),
        # y (transverse column) and the segment's long axis.
        "head": (0.0694, 0.2429, 0.5002, 0.303, 0.315, 0.261),  # vertex to C7
        "trunk": (0.4346, 0.6033, 0.5138, 0.328, 0.306, 0.169),  # C7 to mid-hip
        "upper_arm": (0.0271, 0.2817, 0.5772, 0.285, 0.269, 0.158),
        "forearm": (0.0162, 0.2689, 0.4574, 0.276, 0.265, 0.121),
        "hand": (0.0061, 0.0862, 0.7900, 0.628, 0.513, 0.401),
        "thigh": (0.1416, 0.4222, 0.4095, 0.329, 0.329, 0.149),
        "shank": (0.0433, 0.4403, 0.4395, 0.251, 0.246, 0.102),  # knee to ankle centre
        "foot": (0.0137, 0.2581, 0.4415, 0.257, 0.245, 0.124),  # heel to toe tip
    }
)
"""de Leva (1996) Table 4, male: the crew segments' inertial parameters."""

SUIT_LIMB_MASS = MappingProxyType(
    {"upper_arm": 2.0, "forearm": 1.5, "hand": 1.5, "thigh": 3.5, "shank": 3.0, "foot": 2.5}
)
"""Suit mass riding on each limb segment at the nominal suit size, kg (assumed; glove on the
hand, boot on the foot)."""

HARDWARE = MappingProxyType(
    {  # mass kg (None: the PLSS takes the rest of the EMU), centre (model frame, m),
        # box sides along x, y, z (m; a sphere of that radius of gyration if one number),
        # and whether its mass grows with the suit size.
        "helmet": (6.0, (0.02, 0.0, -0.13), 0.15, False),
        "hut": (20.0, (0.03, 0.0, 0.15), (0.35, 0.50, 0.50), True),
        "plss": (None, (-0.27, 0.0, 0.20), (0.18, 0.55, 0.70), False),
        "waist": (8.0, (0.0, 0.0, None), (0.30, 0.40, 0.20), True),  # at the hips
        "safer": (38.6, (-0.36, 0.0, 0.48), (0.25, 0.80, 0.30), False),
    }
)
"""The rigid hardware (assumed layout). The waist rides at the crew member's hip level."""

SHOULDER_HALF_WIDTH = 0.1034
"""Shoulder joint centre from the mid-line, fraction of stature (assumed)."""
SHOULDER_DROP = 0.023
"""Shoulder joint centre below C7, fraction of stature (assumed)."""
HIP_HALF_WIDTH = 0.0488
"""Hip joint centre from the mid-line, fraction of stature (assumed)."""
FOOT_OFFSET = 0.035
"""Foot c.m. past the ankle along the shank, and forward along the foot, fraction of
stature (assumed)."""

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
class CrewMembers:
    """N crew members (each field (N,), item_position (N, 3)); SI units, angles as fractions.

    Attributes:
        stature: m.
        bmi: body-mass index, kg/m^2 (crew mass = bmi * stature^2).
        leg_flexion: fraction of the hip and knee flexion ranges (0 straight).
        left_arm, right_arm: fraction of the shoulder and elbow flexion ranges (0 down).
        item_mass: carried item's mass, kg (0: none).
        item_position: the item's centre, model frame (origin at C7), m.
    """

    stature: np.ndarray
    bmi: np.ndarray
    leg_flexion: np.ndarray
    left_arm: np.ndarray
    right_arm: np.ndarray
    item_mass: np.ndarray
    item_position: np.ndarray

    def __post_init__(self) -> None:
        n = np.atleast_1d(np.asarray(self.stature, dtype=float)).shape[0]
        for f in fields(self):
            value = np.array(getattr(self, f.name), dtype=float)
            shape = (n, 3) if f.name == "item_position" else (n,)
            value = np.broadcast_to(value, shape).copy()
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{f.name} must be finite, got {value.tolist()}")
            value.setflags(write=False)
            object.__setattr__(self, f.name, value)
        if np.any(self.stature <= 0) or np.any(self.bmi <= 0) or np.any(self.item_mass < 0):
            raise ValueError("stature and bmi must be positive and item_mass non-negative")

    def __len__(self) -> int:
        return self.stature.shape[0]

    @property
    def crew_mass(self) -> np.ndarray:
        """kg."""
        return self.bmi * self.stature**2

    def __getitem__(self, index) -> CrewMembers:
        index = np.atleast_1d(np.arange(len(self))[index])
        return CrewMembers(**{f.name: getattr(self, f.name)[index] for f in fields(self)})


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
        if self._plss_mass <= 0:
            raise ValueError(
                f"emu_mass_range {self.emu_mass_range} leaves no mass for the PLSS at the "
                "nominal stature (the other EMU parts weigh "
                f"{self.emu_mass(self.nominal_stature) - self._plss_mass:.1f} kg)"
            )
        # The calibration: the nominal member's model (no item) about its c.m.
        _, com, inertia = _model(self, self.nominal_member(), np.zeros(3))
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
    def _plss_mass(self) -> float:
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
        _, com, inertia = _model(self, members, self.model_com)
        inertia = inertia + self.residual
        inertia = 0.5 * (inertia + np.swapaxes(inertia, -1, -2))
        return inertia, self.nominal.com + (com - self.model_com)

    def total_mass(self, members: CrewMembers) -> np.ndarray:
        """Crew, EMU, SAFER and item, kg (N,)."""
        return _model(self, members, self.model_com)[0]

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
        population, kg m^2 (every stature, BMI, posture and item in the ranges).

        Argument:
        1. An item never lowers a principal moment. Adding a body of mass m (own inertia
           J_item about its c.m., PSD) at offset d from the member's c.m. gives
           I' = I + J_item + mu S(d), mu = m M / (m + M), and S(d) is PSD, so I' >= I in the
           Loewner order and by Weyl every eigenvalue of I' is at least that of I.
        2. At a fixed stature and posture, a larger BMI never lowers a principal moment. Only
           the crew segments' masses change, all by the same factor a, with the geometry
           fixed; write the member as hardware H (everything whose mass does not depend on
           the BMI) plus crew C: I = R + I_H + a I_C + mu(a) S(d), mu(a) = a m_C m_H /
           (a m_C + m_H), with I_H, I_C, S(d) PSD and fixed, and mu increasing in a. Each
           term is non-decreasing in a, so the minimum is at the lowest BMI.
        3. Over stature, legs and both arms (a 4-D box at the lowest BMI), `minimize_over_box`
           bounds the model by interval arithmetic (`core.intervals`: the same model code
           run on intervals encloses I + R entry by entry over each box) and
           lambda_min(A) >= lambda_min(C) - rho(Delta) for every symmetric A in [C - Delta,
           C + Delta] (`symmetric_lower_eigenvalue`), bisecting until the bound is within
           0.1 % of the smallest moment found (or 200,000 boxes: the bound holds either way,
           with the gap `_lambda_min_result` reports; or a member with a moment <= 0 is
           found: the population is not positive definite). A margin of 1e-9 relative covers
           the round-to-nearest arithmetic.
        For the default population: 12.056 kg m^2, within 0.1 % of its smallest member
        (12.068, the smallest crew, legs straight, arms down), in about 25,000 boxes (1 s).
        Cached after the first call.
        """
        return self._lambda_min_result.lower_bound

    @property
    def triangle_margin(self) -> float:
        """A certified lower bound over the population of (lambda_1 + lambda_2 - lambda_3) / 2,
        the smallest eigenvalue of tr(I)/2 1 - I (the second moment of the mass
        distribution), kg m^2. Positive: every member obeys the triangle inequality.

        Same argument as `lambda_min`: an item adds the PSD term J_item' + mu d d^T, a larger
        BMI adds a PSD term at fixed geometry (tr(X)/2 1 - X maps the inertia of a real mass
        distribution to its PSD second moment, and is linear), then a branch and bound."""
        cached = self.__dict__.get("_triangle_cache")
        if cached is None:
            # Only its sign matters (physical or not): a loose tolerance is enough.
            cached = self._certify("second_moment", rel_tol=0.5).lower_bound
            object.__setattr__(self, "_triangle_cache", cached)
        return cached

    @property
    def _lambda_min_result(self):
        cached = self.__dict__.get("_lambda_min_cache")
        if cached is None:
            cached = self._certify("inertia")
            object.__setattr__(self, "_lambda_min_cache", cached)
        return cached

    def _lambda_min_member(self) -> CrewMembers:
        h, leg, left, right = self._lambda_min_result.best_point
        return CrewMembers(
            [h], [self.bmi_range[0]], [leg], [left], [right], [0.0], np.zeros((1, 3))
        )

    def _box(self) -> tuple[np.ndarray, np.ndarray]:
        """The 4-D box (stature, legs, left arm, right arm) of the certified bounds."""
        ranges = (self.stature_range, self.leg_flexion_range, self.arm_range, self.arm_range)
        return np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])

    def _certify(self, quantity: str, rel_tol: float = 1e-3, max_boxes: int = 200_000):
        """Branch and bound of the smallest eigenvalue of the plant's inertia
        (``quantity="inertia"``) or second moment of mass (``"second_moment"``) over the 4-D
        box at the lowest BMI (see `lambda_min` for why that suffices)."""
        bmi = self.bmi_range[0]
        residual = self.residual
        if quantity == "second_moment":  # K = tr(I)/2 1 - I is linear in I
            residual = 0.5 * np.trace(residual) * np.eye(3) - residual

        def points_members(points):
            n = points.shape[0]
            return CrewMembers(
                points[:, 0],
                np.full(n, bmi),
                points[:, 1],
                points[:, 2],
                points[:, 3],
                np.zeros(n),
                np.zeros((n, 3)),
            )

        def bound(lo, hi):
            # Accumulate about each box centre's own c.m.: narrow enclosures.
            _, reference, _ = _model(self, points_members(0.5 * (lo + hi)), self.model_com, "com")
            box = _IntervalMembers(
                Interval(lo[:, 0], hi[:, 0]), Interval(np.full(lo.shape[0], bmi)),
                Interval(lo[:, 1], hi[:, 1]), Interval(lo[:, 2], hi[:, 2]),
                Interval(lo[:, 3], hi[:, 3]),
            )  # fmt: skip
            _, _, matrix = _model(self, box, reference, quantity)
            centre = matrix.mid + residual
            margin = 1e-9 * np.max(np.abs(centre), axis=(1, 2))  # round-to-nearest
            return symmetric_lower_eigenvalue(centre, matrix.rad) - margin

        def value(points):
            _, _, matrix = _model(self, points_members(points), self.model_com, quantity)
            return np.linalg.eigvalsh(matrix + residual)[:, 0]

        lo, hi = self._box()
        # A member found with a non-positive eigenvalue settles it: not physical.
        return minimize_over_box(bound, value, lo, hi, rel_tol=rel_tol, max_boxes=max_boxes,
                                 stop_below=0.0)  # fmt: skip

    def com_bounds(self, tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
        """A certified box (lo, hi) (3,) m, body frame, holding the c.m. of every member.

        Argument: with an item of mass m at p, the c.m. is c' = c + m (p - c) / (M + m),
        increasing in each coordinate of p and monotone in m (it moves from c toward p), so a
        coordinate's largest value is max(c_j, c_j + m_hi (p_hi_j - c_j) / (M + m_hi)) and
        its smallest the same with p_lo_j (the item's range lower end gives a value between
        the two). Over the crew (stature, BMI, legs, arms: a 5-D box) `minimize_over_box`
        bounds that expression by interval arithmetic, to ``tol`` m. Cached per ``tol``.
        """
        cache = self.__dict__.setdefault("_com_cache", {})
        if tol not in cache:
            cache[tol] = self._com_bounds(tol)
        return cache[tol]

    def _com_bounds(self, tol: float) -> tuple[np.ndarray, np.ndarray]:
        ranges = (
            self.stature_range,
            self.bmi_range,
            self.leg_flexion_range,
            self.arm_range,
            self.arm_range,
        )
        box_lo, box_hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
        m_hi = self.item_mass_range[1] if self.item_probability > 0 else 0.0
        offset = self.nominal.com - self.model_com

        def extreme(mass, com, axis: int, highest: bool):
            """(the coordinate without the item, with the heaviest item at the box face)."""
            c = com[..., axis]
            face = (self.item_box_hi if highest else self.item_box_lo)[axis]
            return c, c + m_hi * (face - c) / (mass + m_hi)

        def crew_box(lo, hi):
            return _IntervalMembers(*(Interval(lo[:, j], hi[:, j]) for j in range(5)))

        def crew_points(points):
            n = points.shape[0]
            return CrewMembers(*(points[:, j] for j in range(5)), np.zeros(n), np.zeros((n, 3)))

        bounds = np.empty((2, 3))
        for axis in range(3):
            for highest in (False, True):
                # Minimise the lowest coordinate, or minus the highest.
                def bound(lo, hi, axis=axis, highest=highest):
                    mass, com, _ = _model(self, crew_box(lo, hi), self.model_com, "com")
                    c, item = extreme(mass, com, axis, highest)
                    if highest:
                        return -np.maximum(c.hi, item.hi)
                    return np.minimum(c.lo, item.lo)

                def value(points, axis=axis, highest=highest):
                    mass, com, _ = _model(self, crew_points(points), self.model_com, "com")
                    c, item = extreme(mass, com, axis, highest)
                    return -np.maximum(c, item) if highest else np.minimum(c, item)

                result = minimize_over_box(bound, value, box_lo, box_hi, rel_tol=0.0, abs_tol=tol)
                sign = -1.0 if highest else 1.0
                bounds[int(highest), axis] = sign * result.lower_bound + offset[axis]
        # The round-to-nearest margin (far below a micrometre).
        return bounds[0] - 1e-9, bounds[1] + 1e-9


@dataclass(frozen=True)
class _IntervalMembers:
    """Members as intervals (no item), for the certified bounds."""

    stature: Interval
    bmi: Interval
    leg_flexion: Interval
    left_arm: Interval
    right_arm: Interval


def _direction(angle):
    return iv.sin(angle), iv.cos(angle)


def _model(population: CrewPopulation, members, com_ref: np.ndarray, quantity: str = "inertia"):
    """(mass (N,), c.m. (N, 3), matrix (N, 3, 3)) of the segment model, model frame, without
    the residual; the matrix is the inertia about the c.m. (``quantity="inertia"``), the
    second moment of mass about it, K = sum m (r - c)(r - c)^T + own (``"second_moment"``,
    K = tr(I)/2 1 - I), or None (``"com"``). ``members`` is a `CrewMembers` (arrays; its item is
    included) or an `_IntervalMembers` (intervals; no item), and so are the results.

    ``com_ref`` (3,) or (N, 3) is a fixed point p near each c.m.: the inertia is accumulated
    about it and shifted to the c.m., I_c = sum [J + m S(r - p)] - S(N) / M with
    N = sum m (r - p), which keeps the interval enclosures narrow (N is small).
    """
    pop = population
    h = members.stature
    k = h * (1.0 / REFERENCE_STATURE)
    crew = members.bmi * iv.square(h)
    size = pop.suit_size_factor(h)
    parts: list[tuple] = []  # (mass, x, y, z, m L^2, radii or sizes, angle, kind) per part

    def segment(name, x0, y0, z0, angle, suit=0.0):
        """Add a crew segment from its proximal point; return its distal point (x, z)."""
        fraction, length, com, rx, ry, rl = DE_LEVA_MALE[name]
        mass = crew * fraction + size * suit if suit else crew * fraction
        s, c = _direction(angle) if angle is not None else (0.0, 1.0)
        arm = k * (length * com)
        parts.append(
            (
                mass,
                x0 + s * arm,
                y0,
                z0 + c * arm,
                mass * iv.square(k * length),
                (rx, ry, rl),
                angle,
                "segment",
            )
        )
        return x0 + s * (k * length), z0 + c * (k * length)

    segment("head", 0.0, 0.0, k * -DE_LEVA_MALE["head"][1], None)
    segment("trunk", 0.0, 0.0, 0.0, None)
    thigh = members.leg_flexion * pop.hip_flexion_max
    shank = members.leg_flexion * (pop.hip_flexion_max - pop.knee_flexion_max)
    for side, arm_fraction in ((-1.0, members.left_arm), (1.0, members.right_arm)):
        y_shoulder = k * (side * SHOULDER_HALF_WIDTH * REFERENCE_STATURE)
        upper = arm_fraction * pop.shoulder_flexion_max
        lower = upper + arm_fraction * pop.elbow_flexion_max
        x, z = segment(
            "upper_arm",
            0.0,
            y_shoulder,
            k * (SHOULDER_DROP * REFERENCE_STATURE),
            upper,
            SUIT_LIMB_MASS["upper_arm"],
        )
        x, z = segment("forearm", x, y_shoulder, z, lower, SUIT_LIMB_MASS["forearm"])
        segment("hand", x, y_shoulder, z, lower, SUIT_LIMB_MASS["hand"])
        y_hip = k * (side * HIP_HALF_WIDTH * REFERENCE_STATURE)
        x, z = segment(
            "thigh", 0.0, y_hip, k * DE_LEVA_MALE["trunk"][1], thigh, SUIT_LIMB_MASS["thigh"]
        )
        x, z = segment("shank", x, y_hip, z, shank, SUIT_LIMB_MASS["shank"])
        # The foot: its c.m. past the ankle along the shank and forward along the foot, its
        # long axis perpendicular to the shank.
        foot_angle = shank + 0.5 * np.pi
        fraction, length, _, rx, ry, rl = DE_LEVA_MALE["foot"]
        mass = crew * fraction + size * SUIT_LIMB_MASS["foot"]
        s_shank, c_shank = _direction(shank)
        s_foot, c_foot = _direction(foot_angle)
        reach = k * (FOOT_OFFSET * REFERENCE_STATURE)
        parts.append(
            (
                mass,
                x + reach * (s_shank + s_foot),
                y_hip,
                z + reach * (c_shank + c_foot),
                mass * iv.square(k * length),
                (rx, ry, rl),
                foot_angle,
                "segment",
            )
        )
    for mass, centre, extent, sized in HARDWARE.values():
        mass = pop._plss_mass if mass is None else mass
        mass = size * mass if sized else mass
        x, y, z = centre
        z = k * DE_LEVA_MALE["trunk"][1] if z is None else z
        parts.append(
            (mass, x, y, z, None, extent, None, "sphere" if np.ndim(extent) == 0 else "box")
        )
    item = getattr(members, "item_mass", None)
    if item is not None:
        p = members.item_position
        parts.append((item, p[:, 0], p[:, 1], p[:, 2], None, pop.item_size, None, "cube"))

    mass = iv.stack([p[0] for p in parts])
    com_ref = np.asarray(com_ref, dtype=float)
    x = iv.stack([p[1] for p in parts]) - com_ref[..., 0, None]
    y = iv.stack([p[2] for p in parts]) - com_ref[..., 1, None]
    z = iv.stack([p[3] for p in parts]) - com_ref[..., 2, None]
    total = iv.sum_(mass)
    first = [iv.sum_(mass * x), iv.sum_(mass * y), iv.sum_(mass * z)]
    com = iv.stack([first[j] / total + com_ref[..., j] for j in range(3)])
    if quantity == "com":
        return total, com, None
    if quantity not in ("inertia", "second_moment"):
        raise ValueError(f"quantity must be 'com', 'inertia' or 'second_moment', got {quantity!r}")
    second = quantity == "second_moment"
    own = [_own_matrix(p, second) for p in parts]
    oxx, oyy, ozz, oxz = (iv.stack([o[j] for o in own]) for j in range(4))
    xx, yy, zz = iv.square(x), iv.square(y), iv.square(z)
    n_x2, n_y2, n_z2 = (iv.square(f) for f in first)
    if second:  # K_ab = sum (own_ab + m a b) - N_a N_b / M
        d_xx = iv.sum_(oxx + mass * xx) - n_x2 / total
        d_yy = iv.sum_(oyy + mass * yy) - n_y2 / total
        d_zz = iv.sum_(ozz + mass * zz) - n_z2 / total
        sign = 1.0
    else:  # I_aa = sum (own_aa + m (b^2 + c^2)) - (N_b^2 + N_c^2) / M, I_ab = -(K_ab)
        d_xx = iv.sum_(oxx + mass * (yy + zz)) - (n_y2 + n_z2) / total
        d_yy = iv.sum_(oyy + mass * (xx + zz)) - (n_x2 + n_z2) / total
        d_zz = iv.sum_(ozz + mass * (xx + yy)) - (n_x2 + n_y2) / total
        sign = -1.0
    o_xy = sign * (iv.sum_(mass * x * y) - first[0] * first[1] / total)
    o_xz = iv.sum_(oxz + sign * (mass * x * z)) - sign * (first[0] * first[2] / total)
    o_yz = sign * (iv.sum_(mass * y * z) - first[1] * first[2] / total)
    rows = [
        iv.stack([d_xx, o_xy, o_xz]),
        iv.stack([o_xy, d_yy, o_yz]),
        iv.stack([o_xz, o_yz, d_zz]),
    ]
    return total, com, iv.stack(rows, axis=-2)


def _own_matrix(part, second_moment: bool = False):
    """(xx, yy, zz, xz) entries of one part's own inertia about its c.m. in body axes, or of
    its own second moment of mass (K = tr(J)/2 1 - J)."""
    mass, _, _, _, ml2, extent, angle, kind = part
    if kind in ("cube", "sphere"):  # cube of side a: J = m a^2 / 6; sphere: J = m k^2
        j = mass * (extent**2 / (6.0 if kind == "cube" else 1.0))
        j = 0.5 * j if second_moment else j
        return j, j, j, 0.0 * mass
    if kind == "box":  # an axis-aligned uniform box of sides a, b, c along x, y, z
        a2, b2, c2 = (e * e / 12.0 for e in extent)  # its second moments K = m diag(a^2) / 12
        if second_moment:
            return mass * a2, mass * b2, mass * c2, 0.0 * mass
        return mass * (b2 + c2), mass * (a2 + c2), mass * (a2 + b2), 0.0 * mass
    # A segment: radii of gyration (r_x, r_y, r_l) about its local axes x', y, z' (z' along
    # the segment); its local second moments are k_x' = (r_y^2 + r_l^2 - r_x^2) / 2 etc.
    rx2, ry2, rl2 = (r * r for r in extent)
    if second_moment:
        rx2, ry2, rl2 = 0.5 * (ry2 + rl2 - rx2), 0.5 * (rx2 + rl2 - ry2), 0.5 * (rx2 + ry2 - rl2)
    if angle is None:  # along +z (head, trunk)
        return ml2 * rx2, ml2 * ry2, ml2 * rl2, 0.0 * ml2
    cos2, sin2 = iv.cos(2.0 * angle), iv.sin(2.0 * angle)
    mean, half = 0.5 * (rx2 + rl2), 0.5 * (rx2 - rl2)
    return (ml2 * (mean + half * cos2), ml2 * ry2, ml2 * (mean - half * cos2),
            ml2 * (-half * sin2))  # fmt: skip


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
