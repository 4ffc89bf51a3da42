"""The certified bounds over the crew population hold for every draw and are tight."""

import numpy as np

from massprops_env.core.world.crew_bounds import certified_com_box, certify_smallest_eigenvalue
from massprops_env.core.world.population import CrewPopulation

POPULATION = CrewPopulation()


def test_lambda_min_is_a_certified_lower_bound_and_tight(draws):
    _, inertia, _ = draws
    result = POPULATION._lambda_min_result
    assert result.converged
    smallest = np.linalg.eigvalsh(inertia)[:, 0]
    assert smallest.min() >= POPULATION.lambda_min
    # The extreme plants (the minimiser among them) never go below it either...
    extremes = [p.principal_moments[0] for _, p in POPULATION.extreme_plants()]
    assert min(extremes) >= POPULATION.lambda_min
    # ... and the bound is within 0.1 % of a member's smallest moment: tight.
    assert min(extremes) <= POPULATION.lambda_min * 1.001


def test_the_triangle_margin_certifies_every_member(draws):
    _, inertia, _ = draws
    moments = np.linalg.eigvalsh(inertia)
    margin = 0.5 * (moments[:, 0] + moments[:, 1] - moments[:, 2])
    assert POPULATION.triangle_margin > 0
    assert margin.min() >= POPULATION.triangle_margin


def test_the_com_box_holds_every_draw_and_is_tight(draws):
    _, _, com = draws
    lo, hi = POPULATION.com_bounds()
    assert np.all(com >= lo) and np.all(com <= hi)
    # Each face is within 3 cm of the draws' extremes (the box's corners combine extremes
    # that no single draw reaches, so it is not the draws' hull).
    assert np.all(com.min(axis=0) - lo < 0.03) and np.all(hi - com.max(axis=0) < 0.03)


def test_the_functions_are_what_the_population_reports():
    result = certify_smallest_eigenvalue(POPULATION, "inertia")
    assert result.lower_bound == POPULATION.lambda_min
    lo, hi = certified_com_box(POPULATION)
    np.testing.assert_array_equal(lo, POPULATION.com_bounds()[0])
    np.testing.assert_array_equal(hi, POPULATION.com_bounds()[1])
