"""The segment model: its physics (an item or a heavier crew never lowers a principal
moment, postures move the c.m. and the moments as they should) and its interval form, which
encloses every member of a box."""

import numpy as np
import pytest

from massprops_env.core.physics.safer import TABLE2_COM, TABLE2_INERTIA
from massprops_env.core.world.crew_model import CrewMembers, IntervalMembers, segment_model
from massprops_env.core.world.intervals import Interval
from massprops_env.core.world.population import CrewPopulation

POPULATION = CrewPopulation()


def test_an_item_never_lowers_a_principal_moment():
    rng = np.random.default_rng(3)
    members = POPULATION.sample_members(rng, 2000)
    loaded = CrewMembers(
        members.stature,
        members.bmi,
        members.leg_flexion,
        members.left_arm,
        members.right_arm,
        rng.uniform(1.0, 20.0, 2000),
        members.item_position,
    )
    empty = CrewMembers(
        members.stature,
        members.bmi,
        members.leg_flexion,
        members.left_arm,
        members.right_arm,
        np.zeros(2000),
        members.item_position,
    )
    with_item = np.linalg.eigvalsh(POPULATION.mass_properties(loaded)[0])
    without = np.linalg.eigvalsh(POPULATION.mass_properties(empty)[0])
    assert np.all(with_item >= without - 1e-12)
    assert np.mean(with_item[:, 0] - without[:, 0]) > 1.0  # and it does add something


def test_a_heavier_crew_member_never_lowers_a_principal_moment():
    # The argument of lambda_min: at fixed stature and posture the moments grow with the BMI.
    rng = np.random.default_rng(4)
    base = POPULATION.sample_members(rng, 500)
    previous = None
    for bmi in np.linspace(18.5, 29.0, 8):
        members = CrewMembers(
            base.stature,
            np.full(500, bmi),
            base.leg_flexion,
            base.left_arm,
            base.right_arm,
            base.item_mass,
            base.item_position,
        )
        moments = np.linalg.eigvalsh(POPULATION.mass_properties(members)[0])
        if previous is not None:
            assert np.all(moments >= previous - 1e-12)
        previous = moments


def test_flexing_the_legs_moves_the_com_forward_and_up_and_lowers_the_pitch_moment():
    # Thighs swing forward and the feet come up toward the head (-z): the c.m. follows (the
    # shanks swing back past the vertical near full flexion, so forward of the straight legs'
    # c.m., not monotonically), and the body gets shorter along z: the moment about the
    # lateral axis drops (after a slight rise at small flexions, the thighs moving forward
    # before the feet come up).
    legs = np.linspace(0.0, 1.0, 6)
    members = CrewMembers(np.full(6, 1.741), np.full(6, 24.08), legs, np.zeros(6),
                          np.zeros(6), np.zeros(6), np.zeros((6, 3)))  # fmt: skip
    inertia, com = POPULATION.mass_properties(members)
    assert np.all(com[1:, 0] > com[0, 0] + 0.01) and np.all(np.diff(com[:, 2]) < 0)
    assert np.all(np.diff(inertia[2:, 1, 1]) < 0) and inertia[-1, 1, 1] < 0.8 * inertia[0, 1, 1]
    np.testing.assert_allclose(com[:, 1], TABLE2_COM[1], atol=1e-12)  # symmetric: no y shift


def test_raising_one_arm_breaks_the_lateral_symmetry():
    # The model is symmetric about the x-z plane but for its residual (Table 2's products):
    # symmetric postures keep Table 2's I_xy and I_yz, one raised arm (moving forward and up
    # at y > 0) changes both, and no sagittal-plane arm motion moves the c.m. sideways.
    def plant(left, right):
        member = CrewMembers([1.741], [24.08], [0.45], [left], [right], [0.0], np.zeros((1, 3)))
        inertia, com = POPULATION.mass_properties(member)
        return inertia[0], com[0]

    for left, right in ((0.0, 0.0), (1.0, 1.0)):
        inertia, com = plant(left, right)
        np.testing.assert_allclose(inertia[[0, 1], [1, 2]], TABLE2_INERTIA[[0, 1], [1, 2]],
                                   atol=1e-12)  # fmt: skip
    inertia, com = plant(0.0, 1.0)
    assert np.all(np.abs(inertia[[0, 1], [1, 2]] - TABLE2_INERTIA[[0, 1], [1, 2]]) > 0.1)
    assert com[1] == pytest.approx(TABLE2_COM[1], abs=1e-12)


@pytest.mark.parametrize("quantity", ["inertia", "second_moment"])
def test_the_interval_model_encloses_every_member_of_its_box(quantity):
    rng = np.random.default_rng(7)
    lo = np.array([1.70, 20.0, 0.3, 0.1, 0.6])
    hi = lo + np.array([0.02, 0.5, 0.05, 0.05, 0.05])
    box = IntervalMembers(*(Interval(lo[j : j + 1], hi[j : j + 1]) for j in range(5)))
    mass, com, matrix = segment_model(POPULATION, box, POPULATION.model_com, quantity)
    points = lo + (hi - lo) * rng.random((500, 5))
    members = CrewMembers(*(points[:, j] for j in range(5)), np.zeros(500), np.zeros((500, 3)))
    m, c, k = segment_model(POPULATION, members, POPULATION.model_com, quantity)
    assert np.all((mass.lo <= m) & (m <= mass.hi))
    assert np.all((com.lo <= c) & (c <= com.hi))
    assert np.all((matrix.lo <= k) & (k <= matrix.hi))


def test_the_com_alone_skips_the_matrix_and_a_bad_quantity_is_named():
    member = POPULATION.nominal_member()
    mass, com, matrix = segment_model(POPULATION, member, POPULATION.model_com, "com")
    assert matrix is None and mass.shape == (1,) and com.shape == (1, 3)
    with pytest.raises(ValueError, match="quantity must be"):
        segment_model(POPULATION, member, POPULATION.model_com, "mass")


def test_bad_members_are_refused():
    with pytest.raises(ValueError, match="stature and bmi must be positive"):
        CrewMembers([-1.0], [20.0], [0.0], [0.0], [0.0], [0.0], np.zeros((1, 3)))
    with pytest.raises(ValueError, match="bmi must be finite"):
        CrewMembers([1.7], [np.nan], [0.0], [0.0], [0.0], [0.0], np.zeros((1, 3)))
