"""The segment model of a crew member in the EMU with SAFER: the mass, c.m. and inertia of
any stature, build, posture and carried item, on arrays or on intervals.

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


The inertia about the c.m. is accumulated about a fixed point p near it and shifted,
I_c = sum [J + m S(r - p)] - S(N) / M with N = sum m (r - p), which keeps interval
enclosures narrow (N is small). The same code runs on `CrewMembers` (arrays) and on
`IntervalMembers` (`intervals.Interval` entries), so that its interval results enclose every
member of a box (`crew_bounds`). The population's Table 2 calibration adds a fixed residual
(`population.CrewPopulation.residual`).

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

"""

from __future__ import annotations

from dataclasses import dataclass, fields
from types import MappingProxyType

import numpy as np

from massprops_env.core.world import intervals as iv
from massprops_env.core.world.intervals import Interval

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


@dataclass(frozen=True)
class IntervalMembers:
    """Members as intervals (no item), for the certified bounds (`crew_bounds`)."""

    stature: Interval
    bmi: Interval
    leg_flexion: Interval
    left_arm: Interval
    right_arm: Interval


def _direction(angle):
    return iv.sin(angle), iv.cos(angle)


def segment_model(population, members, com_ref: np.ndarray, quantity: str = "inertia"):
    """(mass (N,), c.m. (N, 3), matrix (N, 3, 3)) of the segment model, model frame, without
    the residual; the matrix is the inertia about the c.m. (``quantity="inertia"``), the
    second moment of mass about it, K = sum m (r - c)(r - c)^T + own (``"second_moment"``,
    K = tr(I)/2 1 - I), or None (``"com"``). ``members`` is a `CrewMembers` (arrays; its item is
    included) or an `IntervalMembers` (intervals; no item), and so are the results;
    ``population`` (a `population.CrewPopulation`) gives the joint ranges, the suit's sizing
    and the item's size.

    ``com_ref`` (3,) or (N, 3) is a fixed point p near each c.m.: the inertia is accumulated
    about it and shifted to the c.m., I_c = sum [J + m S(r - p)] - S(N) / M with
    N = sum m (r - p), which keeps the interval enclosures narrow (N is small).
    """
    parts = _crew_parts(population, members)
    item = getattr(members, "item_mass", None)
    if item is not None:
        p = members.item_position
        parts.append((item, p[:, 0], p[:, 1], p[:, 2], None, population.item_size, None, "cube"))
    return _totals(parts, com_ref, quantity)


def _crew_parts(pop, members) -> list[tuple]:
    """The parts of ``members``, each (mass, x, y, z, m L^2, radii or sizes, angle, kind):
    the crew segments with the suit's soft parts riding on them, then the hardware."""
    h = members.stature
    k = h * (1.0 / REFERENCE_STATURE)
    crew = members.bmi * iv.square(h)
    size = pop.suit_size_factor(h)
    parts: list[tuple] = []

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
        parts.append(_foot((x, y_hip, z), shank, crew, size, k))
    for mass, centre, extent, sized in HARDWARE.values():
        parts.append(_hardware_part(pop, mass, centre, extent, sized, size, k))
    return parts


def _foot(ankle, shank, crew, size, k) -> tuple:
    """The foot's part from the ankle (x, y, z): its c.m. past the ankle along the shank and
    forward along the foot, its long axis perpendicular to the shank."""
    x, y_hip, z = ankle
    foot_angle = shank + 0.5 * np.pi
    fraction, length, _, rx, ry, rl = DE_LEVA_MALE["foot"]
    mass = crew * fraction + size * SUIT_LIMB_MASS["foot"]
    s_shank, c_shank = _direction(shank)
    s_foot, c_foot = _direction(foot_angle)
    reach = k * (FOOT_OFFSET * REFERENCE_STATURE)
    return (
        mass,
        x + reach * (s_shank + s_foot),
        y_hip,
        z + reach * (c_shank + c_foot),
        mass * iv.square(k * length),
        (rx, ry, rl),
        foot_angle,
        "segment",
    )


def _hardware_part(pop, mass, centre, extent, sized, size, k) -> tuple:
    """One `HARDWARE` entry's part (the PLSS takes the rest of the EMU's mass; the waist
    rides at the hips)."""
    mass = pop.plss_mass if mass is None else mass
    mass = size * mass if sized else mass
    x, y, z = centre
    z = k * DE_LEVA_MALE["trunk"][1] if z is None else z
    return (mass, x, y, z, None, extent, None, "sphere" if np.ndim(extent) == 0 else "box")


def _totals(parts: list[tuple], com_ref, quantity: str):
    """`segment_model`'s (mass, c.m., matrix) of the ``parts``."""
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
    return total, com, _matrix(parts, mass, (x, y, z), total, first, second)


def _matrix(parts, mass, offsets, total, first, second: bool):
    """The inertia (or, ``second``, the second moment of mass) about the c.m. of ``parts``
    of masses ``mass`` at ``offsets`` (x, y, z) from the reference point, ``first`` their
    first moments about it and ``total`` their mass."""
    x, y, z = offsets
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
    return iv.stack(rows, axis=-2)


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
