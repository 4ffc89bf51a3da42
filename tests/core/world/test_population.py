import math

import numpy as np
import pytest

from massprops_env.core.physics.params import MassProperties, check_physical_inertia
from massprops_env.core.physics.safer import TABLE2_COM, TABLE2_INERTIA
from massprops_env.core.world.population import CrewPopulation, principal_axis_tilt

POPULATION = CrewPopulation()
TABLE2_MOMENTS = np.linalg.eigvalsh(TABLE2_INERTIA)


def test_the_nominal_member_is_table2():
    inertia, com = POPULATION.mass_properties(POPULATION.nominal_member())
    np.testing.assert_allclose(inertia[0], TABLE2_INERTIA, rtol=0, atol=1e-12)
    np.testing.assert_allclose(com[0], TABLE2_COM, rtol=0, atol=1e-12)


def test_the_nominal_member_weighs_crew_emu_and_safer():
    # de Leva's reference male, the EMU at his stature (linear in 113.4-124.7 kg over
    # 1.575-1.905 m) and the 38.6 kg SAFER: the model loses or invents no mass.
    emu = 113.4 + (124.7 - 113.4) * (1.741 - 1.575) / (1.905 - 1.575)
    mass = POPULATION.total_mass(POPULATION.nominal_member())[0]
    assert mass == pytest.approx(73.0 + emu + 38.6, abs=1e-9)


def test_the_population_spans_the_required_ranges_with_table2_inside(draws):
    _, inertia, com = draws
    ratios = np.linalg.eigvalsh(inertia) / TABLE2_MOMENTS
    # +-30 % on each sorted principal moment, Table 2 (ratio 1) strictly inside.
    assert np.all(ratios.min(axis=0) <= 0.70), ratios.min(axis=0)
    assert np.all(ratios.max(axis=0) >= 1.30), ratios.max(axis=0)
    tilt = np.rad2deg(principal_axis_tilt(inertia, TABLE2_INERTIA))
    assert tilt.max() >= 20.0
    offset = np.linalg.norm(com - TABLE2_COM, axis=1)
    assert offset.max() >= 0.05
    # And not absurd: the mass properties of a suited crew member, not of a spacecraft.
    assert ratios.min() > 0.5 and ratios.max() < 3.0 and offset.max() < 0.25


def test_every_draw_is_physical(draws):
    _, inertia, _ = draws
    moments = np.linalg.eigvalsh(inertia)
    assert np.all(moments[:, 0] > 0)
    assert np.all(moments[:, 2] <= moments[:, 0] + moments[:, 1])
    for matrix in inertia[:3000]:
        check_physical_inertia(matrix)


def test_same_seed_same_plant_different_seed_different_plant():
    a = POPULATION.sample_arrays(np.random.default_rng(5))
    b = POPULATION.sample_arrays(np.random.default_rng(5))
    c = POPULATION.sample_arrays(np.random.default_rng(6))
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.allclose(a[0], c[0])
    # One draw is the first row of a batch from the same seed.
    batch = POPULATION.mass_properties(POPULATION.sample_members(np.random.default_rng(5), 4))
    np.testing.assert_allclose(batch[0][0], a[0], rtol=0, atol=1e-12)
    assert isinstance(POPULATION.sample(np.random.default_rng(5)), MassProperties)


def test_the_extreme_plants_are_physical_named_and_distinct():
    plants = POPULATION.extreme_plants()
    names = [name for name, _ in plants]
    assert len(names) == len(set(names)) == 17
    assert "small/legs-straight/arms-down/no-item" in names and "smallest-moment" in names
    inertias = np.array([p.inertia for _, p in plants[:-1]])
    for matrix in inertias:
        check_physical_inertia(matrix)
    distances = np.linalg.norm(inertias[:, None] - inertias[None], axis=(2, 3))
    assert np.all(distances[~np.eye(len(inertias), dtype=bool)] > 0.1)


def test_the_out_of_range_population_is_wider_physical_and_certified(draws):
    _, inertia, com = draws
    wide = POPULATION.widened(1.5)
    members = wide.sample_members(np.random.default_rng(1), 50_000)
    wide_inertia, wide_com = wide.mass_properties(members)
    np.testing.assert_allclose(
        wide.mass_properties(wide.nominal_member())[0][0], TABLE2_INERTIA, atol=1e-12
    )
    narrow = np.linalg.eigvalsh(inertia) / TABLE2_MOMENTS
    wider = np.linalg.eigvalsh(wide_inertia) / TABLE2_MOMENTS
    # 1.5x in the parameters: the moments' spread below Table 2 grows by less (the masses
    # stay positive, the residual is fixed: 1.2-1.3x), above it by more (1.7-1.8x), and the
    # c.m. offsets by about the factor.
    below = (1 - wider.min(axis=0)) / (1 - narrow.min(axis=0))
    above = (wider.max(axis=0) - 1) / (narrow.max(axis=0) - 1)
    assert np.all(below > 1.2) and np.all(above > 1.5), (below, above)
    growth = (
        np.linalg.norm(wide_com - TABLE2_COM, axis=1).max()
        / np.linalg.norm(com - TABLE2_COM, axis=1).max()
    )
    assert 1.4 < growth < 1.7
    assert wide.lambda_min < POPULATION.lambda_min
    assert wide.triangle_margin > 0
    assert np.linalg.eigvalsh(wide_inertia)[:, 0].min() >= wide.lambda_min
    lo, hi = wide.com_bounds()
    assert np.all(wide_com >= lo) and np.all(wide_com <= hi)


def test_principal_axis_tilt_measures_a_known_rotation():
    angle = math.radians(17.0)
    axis = np.array([1.0, 2.0, -0.5]) / np.linalg.norm([1.0, 2.0, -0.5])
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    rotation = np.eye(3) + math.sin(angle) * k + (1 - math.cos(angle)) * k @ k
    turned = rotation @ TABLE2_INERTIA @ rotation.T
    assert principal_axis_tilt(turned, TABLE2_INERTIA) == pytest.approx(angle, abs=1e-9)
    assert principal_axis_tilt(TABLE2_INERTIA, TABLE2_INERTIA) == pytest.approx(0, abs=1e-7)
    batch = principal_axis_tilt(np.stack([turned, TABLE2_INERTIA]), TABLE2_INERTIA)
    np.testing.assert_allclose(batch, [angle, 0.0], atol=1e-7)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"stature_range": (1.9, 1.6)}, "stature_range"),
        ({"bmi_range": (-1.0, 20.0)}, "bmi_range"),
        ({"bmi_range": (18.5, "heavy")}, "bmi_range"),
        ({"nominal_stature": 2.5}, "nominal_stature"),
        ({"item_probability": 1.5}, "item_probability"),
        ({"item_mass_range": (-1.0, 5.0)}, "item_mass_range"),
        ({"item_box_lo": (1.0, 0.0, 0.0)}, "item_box_lo"),
        ({"hip_flexion_max": 4.0}, "hip_flexion_max"),
        ({"emu_mass_range": (30.0, 40.0)}, "PLSS"),
        ({"nominal": "table2"}, "nominal"),
    ],
)
def test_bad_population_is_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        CrewPopulation(**kwargs)


def test_widening_needs_a_factor_of_at_least_one():
    with pytest.raises(ValueError, match="factor"):
        POPULATION.widened(0.5)
