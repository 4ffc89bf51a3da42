"""The model's jet geometry against Table 1."""

import numpy as np
import pytest

from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.safer import (
    COMMAND_NAMES,
    TABLE1_CM_MOMENTS,
    SaferModel,
    moment_about_com,
    table1_comparison,
)

MODEL = SaferModel()


def test_moments_about_the_com_match_table1_exactly():
    for row in table1_comparison(MODEL):
        np.testing.assert_allclose(row["cm_model"], row["cm_paper"], rtol=0, atol=1e-12)


def test_couples_have_no_net_force_and_single_jets_the_thrust():
    _, force, n_jets = MODEL.command_vectors()
    for name, f, n in zip(COMMAND_NAMES, force, n_jets, strict=True):
        if name == "coast":
            assert n == 0 and np.all(f == 0)
        elif name[1:] in ("roll", "pitch", "yaw"):
            assert n == 2
            np.testing.assert_allclose(f, 0.0, atol=1e-15)
        else:
            assert n == 1
            assert np.linalg.norm(f) == pytest.approx(3.6)


def test_negative_commands_mirror_the_positive_ones():
    m_origin, force, _ = MODEL.command_vectors()
    com = MODEL.nominal.com
    cm = moment_about_com(m_origin, force, com)
    for name in TABLE1_CM_MOMENTS:
        plus, minus = COMMAND_NAMES.index(name), COMMAND_NAMES.index("-" + name[1:])
        np.testing.assert_allclose(cm[minus], -cm[plus], atol=1e-15)
        np.testing.assert_allclose(force[minus], -force[plus], atol=1e-15)


def test_origin_moments_follow_from_the_geometry():
    # r x F summed over the jets equals the c.m. moment plus R x F_bar (moment transfer).
    m_origin, force, _ = MODEL.command_vectors()
    cm = moment_about_com(m_origin, force, MODEL.nominal.com)
    np.testing.assert_allclose(m_origin, cm + np.cross(MODEL.nominal.com, force), atol=1e-15)
    # ... and the single jets' origin moments are of Table 1's small size, not zero.
    rows = {r["command"]: r for r in table1_comparison(MODEL)}
    for name in ("+x", "+y", "+z"):
        assert 0.005 < np.linalg.norm(rows[name]["origin_model"]) < 0.06


def test_paper_maneuvers_use_the_papers_propellant():
    assert MANEUVERS["single"].jet_seconds(MODEL) == 10
    assert MANEUVERS["triple"].jet_seconds(MODEL) == 30
    assert MANEUVERS["thrusting"].jet_seconds(MODEL) == 68


def test_unknown_jet_and_bad_thrust_are_named():
    with pytest.raises(ValueError, match="unknown jet command '\\+w'"):
        MODEL.jets_of("+w")
    with pytest.raises(ValueError, match="thrust"):
        SaferModel(thrust=0.0)
