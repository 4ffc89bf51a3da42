"""The engine's posterior tables and sizes."""

import numpy as np

from massprops_env.core.engine.posterior import (
    CALIBRATION_UNKNOWNS,
    information_state,
    posterior_tables,
    posterior_units,
    posterior_unknowns,
    set_vectors,
)
from massprops_env.core.physics.jet_select import build_action_table
from massprops_env.core.world.calibration import jet_geometry
from tests.core.engine.test_params import _params
from tests.core.information.fixtures import engine_params as _flight_params


def test_the_unknowns_are_the_gyros_three_per_slot_and_the_mass_properties():
    assert posterior_unknowns.py_func(0, 6) == CALIBRATION_UNKNOWNS + 6
    assert posterior_unknowns.py_func(4, 9) == 12 + 12 + 9


def test_without_the_posterior_its_tables_and_state_are_empty():
    params = _params(track_information=True)
    table = build_action_table(params.action_mode, params.model)
    assert posterior_units(params, table) is None
    tables = posterior_tables(None, params)
    assert all(a.size == 0 for a in tables.values())
    information = information_state(params, 2, None)
    assert information.fisher.shape == (2, 6, 6) and information.posterior_gram.size == 0
    assert np.isinf(information.crlb).all()


def test_with_the_posterior_every_jet_set_has_its_moment_and_force():
    params = _flight_params(False)
    table = build_action_table(params.action_mode, params.model)
    units = posterior_units(params, table)
    tables = posterior_tables(units, params)
    assert tables["slot_set"].shape == table.n_jets.shape
    geometry = jet_geometry(params.model)
    moments = np.cross(geometry.positions, geometry.forces)
    com = np.array([0.01, -0.02, 0.03])
    moment, force = set_vectors(units, moments, geometry.forces, com)
    np.testing.assert_allclose(force, units.set_jets @ geometry.forces)
    np.testing.assert_allclose(moment, units.set_jets @ (moments - np.cross(com, geometry.forces)))
    information = information_state(params, 2, units)
    assert information.sens_momentum.shape[2] == params.estimator.n_params + 6
