"""Certified bounds over a crew population (`population.CrewPopulation`), not sampled: the
smallest principal moment, the smallest eigenvalue of the second moment of mass (the triangle
inequality) and a box holding every member's c.m., by branch and bound over the crew's ranges
(`intervals.minimize_over_box`) with the segment model run on intervals
(`crew_model.segment_model`: the same code encloses I + R entry by entry over each box).

The smallest principal moment (`certify_smallest_eigenvalue`, quantity "inertia")
--------------------------------------------------------------------------------
1. An item never lowers a principal moment. Adding a body of mass m (own inertia J_item about
   its c.m., PSD) at offset d from the member's c.m. gives I' = I + J_item + mu S(d),
   mu = m M / (m + M), and S(d) is PSD, so I' >= I in the Loewner order and by Weyl every
   eigenvalue of I' is at least that of I.
2. At a fixed stature and posture, a larger BMI never lowers a principal moment. Only the crew
   segments' masses change, all by the same factor a, with the geometry fixed; write the
   member as hardware H (everything whose mass does not depend on the BMI) plus crew C:
   I = R + I_H + a I_C + mu(a) S(d), mu(a) = a m_C m_H / (a m_C + m_H), with I_H, I_C, S(d)
   PSD and fixed, and mu increasing in a. Each term is non-decreasing in a, so the minimum is
   at the lowest BMI.
3. Over stature, legs and both arms (a 4-D box at the lowest BMI), `minimize_over_box` bounds
   the model by interval arithmetic and lambda_min(A) >= lambda_min(C) - rho(Delta) for every
   symmetric A in [C - Delta, C + Delta] (`intervals.symmetric_lower_eigenvalue`), bisecting
   until the bound is within the relative tolerance of the smallest moment found (or the box
   budget is spent: the bound holds either way, with the gap the result reports; or a member
   with a moment <= 0 is found: the population is not positive definite). A margin of 1e-9
   relative covers the round-to-nearest arithmetic.

The triangle inequality (quantity "second_moment")
--------------------------------------------------
(lambda_1 + lambda_2 - lambda_3) / 2 is the smallest eigenvalue of K = tr(I)/2 1 - I, the
second moment of the mass distribution. The same argument holds: an item adds the PSD term
J_item' + mu d d^T, a larger BMI adds a PSD term at fixed geometry (tr(X)/2 1 - X maps the
inertia of a real mass distribution to its PSD second moment, and is linear), then a branch
and bound.

The c.m. box (`certified_com_box`)
----------------------------------
With an item of mass m at p, the c.m. is c' = c + m (p - c) / (M + m), increasing in each
coordinate of p and monotone in m (it moves from c toward p), so a coordinate's largest value
is max(c_j, c_j + m_hi (p_hi_j - c_j) / (M + m_hi)) and its smallest the same with p_lo_j (the
item's range lower end gives a value between the two). Over the crew (stature, BMI, legs,
arms: a 5-D box) `minimize_over_box` bounds that expression by interval arithmetic, to the
tolerance.
"""

from __future__ import annotations

import numpy as np

from massprops_env.core.world.crew_model import CrewMembers, IntervalMembers, segment_model
from massprops_env.core.world.intervals import (
    BoxMinimum,
    Interval,
    minimize_over_box,
    symmetric_lower_eigenvalue,
)


def _posture_box(population) -> tuple[np.ndarray, np.ndarray]:
    """The 4-D box (stature, legs, left arm, right arm) of the smallest eigenvalues."""
    ranges = (
        population.stature_range,
        population.leg_flexion_range,
        population.arm_range,
        population.arm_range,
    )
    return np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])


def certify_smallest_eigenvalue(
    population, quantity: str, rel_tol: float = 1e-3, max_boxes: int = 200_000
) -> BoxMinimum:
    """Branch and bound of the smallest eigenvalue of the plant's inertia
    (``quantity="inertia"``) or second moment of mass (``"second_moment"``) over the 4-D
    box (stature, legs, left arm, right arm) at the lowest BMI (the module docstring says why
    that suffices), to ``rel_tol`` or ``max_boxes`` boxes (the bound holds either way)."""
    bmi = population.bmi_range[0]
    residual = population.residual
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
        _, reference, _ = segment_model(
            population, points_members(0.5 * (lo + hi)), population.model_com, "com"
        )
        box = IntervalMembers(
            Interval(lo[:, 0], hi[:, 0]), Interval(np.full(lo.shape[0], bmi)),
            Interval(lo[:, 1], hi[:, 1]), Interval(lo[:, 2], hi[:, 2]),
            Interval(lo[:, 3], hi[:, 3]),
        )  # fmt: skip
        _, _, matrix = segment_model(population, box, reference, quantity)
        centre = matrix.mid + residual
        margin = 1e-9 * np.max(np.abs(centre), axis=(1, 2))  # round-to-nearest
        return symmetric_lower_eigenvalue(centre, matrix.rad) - margin

    def value(points):
        _, _, matrix = segment_model(
            population, points_members(points), population.model_com, quantity
        )
        return np.linalg.eigvalsh(matrix + residual)[:, 0]

    lo, hi = _posture_box(population)
    # A member found with a non-positive eigenvalue settles it: not physical.
    return minimize_over_box(bound, value, lo, hi, rel_tol=rel_tol, max_boxes=max_boxes,
                             stop_below=0.0)  # fmt: skip


def certified_com_box(population, tol: float = 1e-3) -> tuple[np.ndarray, np.ndarray]:
    """A box (lo, hi) (3,) m, body frame, holding the c.m. of every member of ``population``,
    certified to ``tol`` m (the module docstring gives the argument)."""
    ranges = (
        population.stature_range,
        population.bmi_range,
        population.leg_flexion_range,
        population.arm_range,
        population.arm_range,
    )
    box_lo, box_hi = np.array([r[0] for r in ranges]), np.array([r[1] for r in ranges])
    m_hi = population.item_mass_range[1] if population.item_probability > 0 else 0.0
    offset = population.nominal.com - population.model_com

    def extreme(mass, com, axis: int, highest: bool):
        """(the coordinate without the item, with the heaviest item at the box face)."""
        c = com[..., axis]
        face = (population.item_box_hi if highest else population.item_box_lo)[axis]
        return c, c + m_hi * (face - c) / (mass + m_hi)

    def crew_box(lo, hi):
        return IntervalMembers(*(Interval(lo[:, j], hi[:, j]) for j in range(5)))

    def crew_points(points):
        n = points.shape[0]
        return CrewMembers(*(points[:, j] for j in range(5)), np.zeros(n), np.zeros((n, 3)))

    bounds = np.empty((2, 3))
    for axis in range(3):
        for highest in (False, True):
            # Minimise the lowest coordinate, or minus the highest.
            def bound(lo, hi, axis=axis, highest=highest):
                mass, com, _ = segment_model(
                    population, crew_box(lo, hi), population.model_com, "com"
                )
                c, item = extreme(mass, com, axis, highest)
                if highest:
                    return -np.maximum(c.hi, item.hi)
                return np.minimum(c.lo, item.lo)

            def value(points, axis=axis, highest=highest):
                mass, com, _ = segment_model(
                    population, crew_points(points), population.model_com, "com"
                )
                c, item = extreme(mass, com, axis, highest)
                return -np.maximum(c, item) if highest else np.minimum(c, item)

            result = minimize_over_box(bound, value, box_lo, box_hi, rel_tol=0.0, abs_tol=tol)
            sign = -1.0 if highest else 1.0
            bounds[int(highest), axis] = sign * result.lower_bound + offset[axis]
    # The round-to-nearest margin (far below a micrometre).
    return bounds[0] - 1e-9, bounds[1] + 1e-9
