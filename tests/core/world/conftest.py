"""Shared fixtures of the world room's tests."""

import numpy as np
import pytest

from massprops_env.core.world.population import CrewPopulation


@pytest.fixture(scope="session")
def draws():
    """100,000 members of the default population and their plants."""
    population = CrewPopulation()
    members = population.sample_members(np.random.default_rng(0), 100_000)
    inertia, com = population.mass_properties(members)
    return members, inertia, com
