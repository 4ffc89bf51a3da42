"""The calibration parameters' priors (against the errors the env draws) and the jets that
fired (recovered from the nominal commands)."""

import math

import numpy as np
import pytest

from massprops_env.core.physics.jet_select import build_action_table
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.safer import COMMAND_NAMES, SaferModel
from massprops_env.core.world.calibration import (
    JetFiring,
    Priors,
    jet_forcing,
    jet_geometry,
    perpendicular_basis,
)
from massprops_env.core.world.errors import ErrorSources, draw_errors
from tests.core.flight_data import FLIGHT

MODEL = SaferModel()
DIRECTIONS = np.array([jet.direction for jet in MODEL.jets])


def test_the_perpendicular_basis_is_orthonormal_and_perpendicular():
    for direction in DIRECTIONS:
        basis = perpendicular_basis(direction)
        np.testing.assert_allclose(basis @ basis.T, np.eye(2), atol=1e-15)
        np.testing.assert_allclose(basis @ direction, 0.0, atol=1e-15)


def _drawn_parameters(sources: ErrorSources, count: int, seed: int = 0) -> dict[str, np.ndarray]:
    """The calibration parameters of ``count`` episodes' drawn errors, as the model defines
    them: s_j, a_jk (the direction error along u_jk), D = G - I, b, d."""
    rng = np.random.default_rng(seed)
    basis = np.array([perpendicular_basis(d) for d in DIRECTIONS])
    out = {name: [] for name in ("s", "a", "D_diag", "D_off", "b", "d", "D")}
    off = ~np.eye(3, dtype=bool)
    for _ in range(count):
        errors = draw_errors(sources, rng, DIRECTIONS)
        out["s"].append(errors.thrust_factor - 1.0)
        out["a"].append(np.einsum("jkc,jc->jk", basis, errors.direction - DIRECTIONS).ravel())
        d = errors.gyro_matrix - np.eye(3)
        out["D_diag"].append(np.diag(d))
        out["D_off"].append(d[off])
        out["D"].append(d.ravel()[None])
        out["b"].append(errors.gyro_bias)
        out["d"].append(errors.torque)
    return {name: np.concatenate(values) for name, values in out.items()}


def test_the_priors_sds_are_those_of_the_drawn_errors():
    """Monte Carlo over 3000 episodes of the flight preset's draws: each parameter's RMS (about
    zero, what a zero-mean prior's SD stands for) is its prior SD within 4 % (sampling SD of an
    RMS over >= 9000 values: under 1 %; the first-order rules' own error: under 0.1 %)."""
    priors = Priors.from_sources(FLIGHT)
    drawn = _drawn_parameters(FLIGHT, 3000)
    expected = {
        "s": priors.thrust_error,
        "a": priors.jet_misalignment,
        "D_diag": priors.gyro_scale_error,
        "D_off": priors.gyro_misalignment,
        "b": priors.gyro_bias,
        "d": priors.torque,
    }
    for name, sd in expected.items():
        rms = math.sqrt(np.mean(drawn[name] ** 2))
        assert abs(rms / sd - 1.0) < 0.04, (name, rms, sd)
    # And D's nine entries are uncorrelated, as the diagonal prior assumes (the sampling SD
    # of a correlation over 3000 episodes is 0.018).
    correlation = np.corrcoef(drawn["D"].T)
    assert np.abs(correlation - np.eye(9)).max() < 0.075


def test_the_priors_follow_the_notes_rules():
    priors = Priors.from_sources(FLIGHT)
    assert priors.thrust_error == pytest.approx(0.05 / math.sqrt(3))
    assert priors.jet_misalignment == pytest.approx(math.radians(1.0) / math.sqrt(6))
    assert priors.gyro_scale_error == pytest.approx(0.01 / math.sqrt(3))
    assert priors.gyro_misalignment == pytest.approx(math.radians(0.5) / math.sqrt(6))
    assert priors.gyro_bias == pytest.approx(math.radians(0.05) / math.sqrt(3))
    assert priors.torque == pytest.approx(math.sqrt((7.6e-5**2 + 7e-4**2 + 5e-6**2) / 3))
    assert priors.jets and priors.gyro_matrix and priors.any
    assert not Priors.from_sources(ErrorSources()).any
    assert Priors.from_bounds(thrust_error=0.05) == Priors(thrust_error=0.05 / math.sqrt(3))


@pytest.mark.parametrize(
    ("bounds", "message"),
    [
        ({"thrust_error": -0.01}, "thrust_error=-0.01"),
        ({"gyro_bias": math.inf}, "gyro_bias=inf"),
        ({"jet_misalignment": math.nan}, "jet_misalignment=nan"),
        ({"thrust": 0.05}, "unknown error bound 'thrust'"),
    ],
)
def test_bad_prior_bounds_are_named(bounds, message):
    with pytest.raises(ValueError, match=message):
        Priors.from_bounds(**bounds)


@pytest.mark.parametrize(("field", "value"), [("torque", -1e-4), ("gyro_scale_error", math.inf)])
def test_bad_prior_sds_are_named(field, value):
    with pytest.raises(ValueError, match=f"priors {field}="):
        Priors(**{field: value})


def test_every_jet_set_of_the_action_tables_is_recovered_from_its_nominal_commands():
    table = build_action_table("multidiscrete", MODEL)
    mask = table.jet_mask.reshape(-1, len(MODEL.jets))
    jet_sets = [tuple(np.flatnonzero(row)) for row in mask]
    moment, force, _ = MODEL.jet_set_vectors(jet_sets)
    firing = JetFiring.from_commands(MODEL, moment[None], force[None])
    for k, jets in enumerate(jet_sets):
        label = firing.labels[0, k]
        if not jets:
            assert label == -1
            continue
        assert tuple(np.flatnonzero(firing.group_jets[0, label])) == jets
    firing.check_commands(moment[None], force[None])


def test_the_triple_spin_up_fires_three_groups_of_two_jets():
    dt = MODEL.gyro.dt
    commands = MANEUVERS["triple"].command_per_interval(dt)
    sets = [MODEL.jets_of(COMMAND_NAMES[c]) for c in commands]
    moment, force, _ = MODEL.jet_set_vectors(sets)
    firing = JetFiring.from_commands(MODEL, moment[None], force[None])
    assert firing.group_jets.shape[1] == 3
    assert firing.group_jets.sum(axis=2).tolist() == [[2, 2, 2]]
    assert firing.fired.sum() == 6


def test_a_command_that_is_no_jet_set_is_named():
    moment = np.zeros((1, 4, 3))
    force = np.zeros((1, 4, 3))
    moment[0, 2] = [1.0, 0.0, 0.0]
    with pytest.raises(ValueError, match="body 0 interval 2: nominal moment"):
        JetFiring.from_commands(MODEL, moment, force)


def test_commands_that_disagree_with_the_jets_are_named():
    firing = JetFiring.from_jet_sets(MODEL, [[(0, 1), ()]])
    moment, force = np.zeros((1, 2, 3)), np.zeros((1, 2, 3))
    with pytest.raises(ValueError, match="jets: body 0 interval 0"):
        firing.check_commands(moment, force)


def test_the_jets_forcing_is_the_moment_of_their_parameters():
    """dm_j/ds_j is the jet's own moment about the c.m.; the misalignments' moments are
    perpendicular to the lever arm (the line of action keeps its point)."""
    geometry = jet_geometry(MODEL)
    com = MODEL.nominal.com
    forcing = jet_forcing(geometry, com)
    arm = geometry.positions - com
    np.testing.assert_allclose(forcing[:, 0], np.cross(arm, geometry.forces))
    np.testing.assert_allclose(np.einsum("jkc,jc->jk", forcing, arm), 0.0, atol=1e-12)


def test_calibration_values_invert_the_errors_of_given_parameters():
    from massprops_env.core.information.data import OutputErrorModel
    from massprops_env.core.world.calibration import calibration_values
    from tests.core.flight_data import errors_from_parameters

    priors = Priors.from_sources(FLIGHT)
    model = OutputErrorModel.calibrated(priors, [jet.name for jet in MODEL.jets])
    sd = model.prior_sd(priors)
    theta = np.zeros(model.n_params)
    theta[:6] = MODEL.nominal.theta[:6]
    calibrated = np.isfinite(sd)
    theta[calibrated] = sd[calibrated] * np.random.default_rng(2).normal(size=calibrated.sum())
    values = calibration_values(errors_from_parameters(model, theta), MODEL)
    np.testing.assert_allclose(model.theta_of(theta[:6], values), theta, atol=1e-15)
    nominal = model.theta_of(theta[:6], calibration_values(None, MODEL))
    assert np.all(nominal[6:] == 0.0)
