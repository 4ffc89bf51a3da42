import numpy as np
import pytest

from massprops_env.core.physics.jet_select import (
    build_action_table,
    command_to_multidiscrete,
    multidiscrete_to_index,
    select_multidiscrete,
)
from massprops_env.core.physics.safer import COMMAND_NAMES, SaferModel

MODEL = SaferModel()


@pytest.mark.parametrize(
    ("choice", "admitted", "dropped"),
    [
        ([0, 0, 0, 0, 0, 0], (), ()),
        ([1, 0, 0, 0, 0, 0], ("+roll",), ()),
        ([1, 2, 1, 0, 0, 0], ("+roll", "-pitch"), ("+yaw",)),  # 3 couples = 6 jets > 4
        ([1, 0, 0, 1, 2, 1], ("+roll", "+x", "-y"), ("+z",)),  # roll's jets fire along z
        ([0, 1, 0, 1, 0, 0], ("+pitch",), ("+x",)),  # pitch's jets fire along x
        ([0, 0, 0, 1, 1, 1], ("+x", "+y", "+z"), ()),
        ([0, 0, 2, 1, 1, 1], ("-yaw", "+x", "+z"), ("+y",)),
    ],
)
def test_jet_select_rules(choice, admitted, dropped):
    assert select_multidiscrete(choice) == (admitted, dropped)


def test_no_selection_exceeds_four_jets_or_fires_an_opposing_pair():
    table = build_action_table("multidiscrete", MODEL)
    assert table.n_jets.max() == 4
    directions = np.array([jet.direction for jet in MODEL.jets])
    for row in range(table.n_actions):
        parts = table.fired_parts[row, 4]
        jets = [j for p in parts for j in MODEL.jets_of(p)]
        assert len(jets) == len(set(jets)) <= 4
        # Opposing pair: two jets of different commands with opposite thrust directions.
        for a in parts:
            for b in parts:
                if a < b:
                    da, db = directions[list(MODEL.jets_of(a))], directions[list(MODEL.jets_of(b))]
                    assert not np.any(np.isclose(da @ db.T, -1.0))


def test_budget_admits_parts_in_priority_order():
    table = build_action_table("multidiscrete", MODEL)
    row = multidiscrete_to_index([1, 0, 0, 1, 1, 0])  # +roll (2), +x (1), +y (1)
    assert table.fired_parts[row, 4] == ("+roll", "+x", "+y")
    assert table.fired_parts[row, 3] == ("+roll", "+x")
    assert table.fired_parts[row, 1] == ("+x",)  # the couple does not fit, a single jet does
    assert table.fired_parts[row, 0] == ()
    np.testing.assert_array_equal(table.n_jets[row], [0, 1, 2, 3, 4])
    assert table.requested_jets[row] == 4


def test_discrete_table_matches_the_model_and_multidiscrete_equivalents():
    discrete = build_action_table("discrete", MODEL)
    multi = build_action_table("multidiscrete", MODEL)
    m_origin, force, n_jets = MODEL.command_vectors()
    np.testing.assert_allclose(discrete.moment_origin[:, 4], m_origin)
    np.testing.assert_array_equal(discrete.requested_jets, n_jets)
    for i, name in enumerate(COMMAND_NAMES):
        row = multi.flat_index(command_to_multidiscrete(name)[None])[0]
        np.testing.assert_allclose(multi.moment_origin[row, 4], m_origin[i])
        np.testing.assert_allclose(multi.force[row, 4], force[i])


def test_bad_choices_are_named():
    with pytest.raises(ValueError, match="six choices"):
        select_multidiscrete([0, 3, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="action_mode"):
        build_action_table("continuous", MODEL)
