import math

import numpy as np
import pytest

from massprops_env.core.engine.shield import (
    COAST_ROW,
    PlantEnvelope,
    RateShield,
    _fired_set_bound,
    as_envelope,
    axis_moment_bounds,
    command_moment_bounds,
    disturbance_torque_bound,
    guaranteed_rate,
    jet_force_error,
    momentum_certificate,
    multidiscrete_shield_mask,
    shield_mask,
)
from massprops_env.core.physics.dynamics import angular_momentum, kinetic_energy, propagate
from massprops_env.core.physics.jet_select import build_action_table
from massprops_env.core.physics.params import MassProperties
from massprops_env.core.physics.safer import COMMAND_NAMES, TABLE1_CM_MOMENTS, SaferModel
from massprops_env.core.world.errors import ErrorSources, draw_errors, true_jet_vectors
from massprops_env.core.world.plants import PlantDistribution
from massprops_env.core.world.population import CrewPopulation

MODEL = SaferModel()
TABLE = build_action_table("discrete", MODEL)
POPULATION = CrewPopulation()
ENVELOPE = PlantEnvelope.from_population(POPULATION)
EXTREMES = [plant for _, plant in POPULATION.extreme_plants()]
RATE_LIMIT = math.radians(60.0)
JET_ERRORS = ErrorSources(thrust_error=0.1, jet_misalignment=math.radians(5.0))
SAMPLES = 50  # per 1 s interval: the gyro's 50 Hz


def _true_moments(plants, errors, rng):
    """Each plant's moment about its c.m. of every discrete command, with its own drawn jet
    errors, all jets allowed (B, 13, 3) N m."""
    positions = np.array([jet.position for jet in MODEL.jets])
    directions = np.array([jet.direction for jet in MODEL.jets])
    moments = np.empty((len(plants), TABLE.n_actions, 3))
    for b, plant in enumerate(plants):
        if errors.jets:
            jet_m, jet_f = true_jet_vectors(
                positions, MODEL.thrust, draw_errors(errors, rng, directions)
            )
        else:
            jet_f = directions * MODEL.thrust
            jet_m = np.cross(positions, jet_f)
        m_origin, force = TABLE.true_vectors(jet_m, jet_f)
        moments[b] = m_origin[:, 4] - np.cross(plant.com, force[:, 4])
    return moments


IDEAL_JETS = ErrorSources()


def _fly(
    plants,
    policy,
    rng,
    *,
    errors=IDEAL_JETS,
    envelope=ENVELOPE,
    shielded=True,
    firing=60,
    coast=0,
    torque=None,
    horizon=None,
):
    """Fly B bodies from rest for ``firing`` 1 s intervals chosen by ``policy`` among the
    shield's allowed commands, then ``coast`` s; RK4 at 50 Hz. Returns each body's peak |w|
    over every sample (B,), rad/s, and how many of its decisions the shield restricted."""
    inertia = np.array([p.inertia for p in plants])
    inverse = np.linalg.inv(inertia)
    moments = _true_moments(plants, errors, rng)
    bounds = command_moment_bounds(MODEL, TABLE, envelope, errors)[:, 4]
    tau = 0.0 if torque is None else float(np.max(np.linalg.norm(torque, axis=1)))
    rates = np.zeros((len(plants), 3))
    peak = np.zeros(len(plants))
    restricted = np.zeros(len(plants), dtype=int)
    for k in range(firing + coast):
        h = angular_momentum(rates, inertia)
        if k < firing:
            if shielded:
                time_left = 0.0 if horizon is None else horizon - k
                mask = shield_mask(
                    np.linalg.norm(h, axis=1),
                    bounds,
                    envelope.lambda_min,
                    RATE_LIMIT,
                    1.0,
                    rate_norm=np.linalg.norm(rates, axis=1),
                    disturbance_torque=tau,
                    time_left=time_left,
                )
            else:
                mask = np.ones((len(plants), TABLE.n_actions), dtype=bool)
            action = policy(mask, h, inertia, inverse, moments, rng)
            assert np.all(mask[np.arange(len(plants)), action])
            restricted += ~np.all(mask, axis=1)
        else:
            action = np.zeros(len(plants), dtype=int)
        moment = moments[np.arange(len(plants)), action]
        if torque is not None:
            moment = moment + torque
        samples = propagate(
            rates,
            inertia,
            np.repeat(moment[:, None], SAMPLES, axis=1),
            1.0 / SAMPLES,
            inertia_inv=inverse,
        )
        peak = np.maximum(peak, np.linalg.norm(samples, axis=2).max(axis=1))
        rates = samples[:, -1]
    return peak, restricted


def _random(mask, h, inertia, inverse, moments, rng):
    return np.argmax(rng.random(mask.shape) * mask, axis=1)


def _largest_rate(mask, h, inertia, inverse, moments, rng):
    """The allowed command whose impulse would leave the body spinning fastest."""
    after = np.einsum("bij,baj->bai", inverse, h[:, None] + moments)
    return np.argmax(np.where(mask, np.linalg.norm(after, axis=2), -1.0), axis=1)


def _largest_momentum(mask, h, inertia, inverse, moments, rng):
    """The allowed command that increases |H| the most."""
    return np.argmax(np.where(mask, np.linalg.norm(h[:, None] + moments, axis=2), -1.0), axis=1)


def _minor_axis(mask, h, inertia, inverse, moments, rng):
    """The allowed command that puts the most momentum on the minor axis (where a given |H|
    spins a body fastest)."""
    minor = np.linalg.eigh(inertia)[1][:, :, 0]
    along = np.abs(np.einsum("bai,bi->ba", h[:, None] + moments, minor))
    return np.argmax(np.where(mask, along, -1.0), axis=1)


ADVERSARIES = (_largest_rate, _largest_momentum, _minor_axis)


def test_couples_bound_at_table1_and_single_jets_over_the_com_box():
    bounds = command_moment_bounds(MODEL, TABLE, ENVELOPE)
    assert np.all(bounds[0] == 0.0)  # coast
    for name in ("+roll", "-roll", "+pitch", "-pitch", "+yaw", "-yaw"):
        couple = np.linalg.norm(TABLE1_CM_MOMENTS["+" + name[1:]])
        assert bounds[COMMAND_NAMES.index(name), 2:] == pytest.approx(couple, abs=1e-12)
        assert np.all(bounds[COMMAND_NAMES.index(name), :2] == 0.0)  # a couple needs 2 jets
    # A single jet's moment about any c.m. in the box is within its bound, which is reached
    # at a vertex of the box.
    rng = np.random.default_rng(0)
    coms = ENVELOPE.com_lo + rng.random((2000, 3)) * (ENVELOPE.com_hi - ENVELOPE.com_lo)
    for name in ("+x", "-x", "+y", "-y", "+z", "-z"):
        row = COMMAND_NAMES.index(name)
        moment = TABLE.moment_origin[row, 4] - np.cross(coms, TABLE.force[row, 4])
        assert np.all(np.linalg.norm(moment, axis=1) <= bounds[row, 4] + 1e-12)
        at_vertices = TABLE.moment_origin[row, 4] - np.cross(
            ENVELOPE.com_vertices, TABLE.force[row, 4]
        )
        assert np.max(np.linalg.norm(at_vertices, axis=1)) == pytest.approx(bounds[row, 4])
        nominal = np.linalg.norm(TABLE1_CM_MOMENTS["+" + name[1:]])
        assert bounds[row, 4] > nominal  # the c.m. box costs something


def test_the_bounds_hold_for_every_drawn_jet_error_and_c_m():
    rng = np.random.default_rng(1)
    bounds = command_moment_bounds(MODEL, TABLE, ENVELOPE, JET_ERRORS)[:, 4]
    coms = ENVELOPE.com_lo + rng.random((300, 3)) * (ENVELOPE.com_hi - ENVELOPE.com_lo)
    plants = [MassProperties(MODEL.nominal.inertia, com) for com in coms]
    moments = _true_moments(plants, JET_ERRORS, rng)
    assert np.all(np.linalg.norm(moments, axis=2) <= bounds + 1e-12)
    # Jet errors can turn the couples' moments: their bound exceeds Table 1's.
    assert bounds[COMMAND_NAMES.index("+roll")] > 2.9254 * 1.1


def test_the_jet_force_error_bound_is_reached_but_never_passed():
    directions = np.array([jet.direction for jet in MODEL.jets])
    bound = jet_force_error(MODEL.thrust, JET_ERRORS)
    rng = np.random.default_rng(2)
    worst = 0.0
    for _ in range(400):
        errors = draw_errors(JET_ERRORS, rng, directions)
        true = errors.direction * (MODEL.thrust * errors.thrust_factor)[:, None]
        worst = max(worst, np.max(np.linalg.norm(true - directions * MODEL.thrust, axis=1)))
    assert worst <= bound and worst > 0.97 * bound
    assert jet_force_error(MODEL.thrust, ErrorSources()) == 0.0


def test_the_energy_certificate_lies_between_the_energy_and_the_momentum():
    rng = np.random.default_rng(3)
    inertia = np.array([POPULATION.sample_arrays(rng)[0] for _ in range(500)])
    rates = rng.standard_normal((500, 3)) * 0.3
    h = np.linalg.norm(angular_momentum(rates, inertia), axis=1)
    certificate = momentum_certificate(h, ENVELOPE.lambda_min, np.linalg.norm(rates, axis=1))
    energy = np.sqrt(ENVELOPE.lambda_min * 2 * kinetic_energy(rates, inertia))
    assert np.all(energy <= certificate * (1 + 1e-12)) and np.all(certificate <= h)
    assert np.mean(certificate / h) < 0.8  # much tighter than |H| on these bodies
    # And the rate bound holds now: |w| <= C / lambda.
    assert np.all(np.linalg.norm(rates, axis=1) <= certificate / ENVELOPE.lambda_min + 1e-12)


def test_coast_is_always_allowed_and_everything_is_at_rest():
    bounds = command_moment_bounds(MODEL, TABLE, ENVELOPE)[:, 4]
    at_rest = shield_mask(
        np.zeros(1), bounds, ENVELOPE.lambda_min, RATE_LIMIT, 1.0, rate_norm=np.zeros(1)
    )
    assert np.all(at_rest)
    spinning = shield_mask(np.array([100.0]), bounds, ENVELOPE.lambda_min, RATE_LIMIT, 1.0)
    assert spinning[0, 0] and not np.any(spinning[0, 1:])
    # More momentum never allows more.
    h = np.linspace(0.0, 15.0, 60)
    masks = shield_mask(h, bounds, ENVELOPE.lambda_min, RATE_LIMIT, 1.0)
    assert np.all(masks[1:] <= masks[:-1])
    # The budget column: with one jet allowed the couples fire nothing (allowed).
    column = shield_mask(
        np.array([100.0]),
        command_moment_bounds(MODEL, TABLE, ENVELOPE),
        ENVELOPE.lambda_min,
        RATE_LIMIT,
        1.0,
        jets_allowed=[1],
    )
    assert column[0, COMMAND_NAMES.index("+roll")] and not column[0, COMMAND_NAMES.index("+x")]


@pytest.mark.parametrize("errors", [ErrorSources(), JET_ERRORS], ids=["ideal jets", "jet errors"])
@pytest.mark.parametrize("adversary", ADVERSARIES, ids=lambda f: f.__name__.strip("_"))
def test_adversaries_never_pass_the_limit_on_the_extreme_plants(adversary, errors):
    rng = np.random.default_rng(4)
    peak, restricted = _fly(EXTREMES, adversary, rng, errors=errors, firing=60, coast=240)
    assert np.all(peak <= RATE_LIMIT), np.rad2deg(peak.max())
    assert np.all(restricted > 0)  # every body reached the shield: the test could fail


def test_unshielded_the_adversary_passes_the_limit():
    peak, _ = _fly(EXTREMES, _largest_rate, np.random.default_rng(5), shielded=False, firing=30)
    assert np.all(peak > RATE_LIMIT)


def test_a_shield_sized_for_table2_lets_the_smallest_crew_member_pass_the_limit():
    # The population's lambda_min matters: with Table 2's smallest moment (18.1 kg m^2) in
    # its place, the minor-axis adversary spins the smallest member past 60 deg/s.
    table2 = PlantEnvelope(
        "table2", float(MODEL.nominal.principal_moments[0]), ENVELOPE.com_lo, ENVELOPE.com_hi
    )
    smallest = [dict(POPULATION.extreme_plants())["smallest-moment"]]
    peak, _ = _fly(
        smallest, _minor_axis, np.random.default_rng(6), envelope=table2, firing=60, coast=120
    )
    assert peak[0] > RATE_LIMIT


def test_two_thousand_random_action_episodes_on_the_extreme_plants_stay_within_the_limit():
    plants = [EXTREMES[i % len(EXTREMES)] for i in range(2000)]
    peak, _ = _fly(plants, _random, np.random.default_rng(7), errors=JET_ERRORS, firing=60)
    assert np.sum(peak > RATE_LIMIT) == 0
    assert peak.max() > 0.8 * RATE_LIMIT


def test_a_disturbance_torque_is_budgeted_until_the_horizon():
    # A torque a hundred times Table 6's (0.1 N m against 7e-4) along each body's minor axis.
    minor = np.linalg.eigh(np.array([p.inertia for p in EXTREMES]))[1][:, :, 0]
    torque = 0.1 * minor
    errors = ErrorSources(aero_torque=0.1)
    assert disturbance_torque_bound(errors) == pytest.approx(0.1)
    peak, _ = _fly(
        EXTREMES, _minor_axis, np.random.default_rng(8), firing=60, torque=torque, horizon=60
    )
    assert np.all(peak <= RATE_LIMIT)
    # Without the allowance for it, the same flight passes the limit.
    peak, _ = _fly(EXTREMES, _minor_axis, np.random.default_rng(8), firing=60, torque=torque)
    assert np.any(peak > RATE_LIMIT)


def test_the_guaranteed_rate_bounds_a_simulated_firing():
    rng = np.random.default_rng(9)
    inertia = np.array([p.inertia for p in EXTREMES])
    rates = rng.standard_normal((len(EXTREMES), 3)) * 0.2
    h = np.linalg.norm(angular_momentum(rates, inertia), axis=1)
    moments = _true_moments(EXTREMES, ErrorSources(), rng)
    bounds = command_moment_bounds(MODEL, TABLE, ENVELOPE)[:, 4]
    for action in range(1, TABLE.n_actions):
        limit = guaranteed_rate(
            h, np.linalg.norm(rates, axis=1), ENVELOPE.lambda_min, bounds[action], 5.0
        )
        burn = np.repeat(moments[:, action][:, None], 250, axis=1)
        coast = np.zeros((len(EXTREMES), 1500, 3))
        samples = propagate(rates, inertia, np.concatenate([burn, coast], axis=1), 0.02)
        assert np.all(np.linalg.norm(samples, axis=2).max(axis=1) <= limit)


def test_the_multidiscrete_axis_mask_allows_only_safe_combinations():
    table = build_action_table("multidiscrete", MODEL)
    row_bounds = command_moment_bounds(MODEL, table, ENVELOPE, JET_ERRORS)[:, 4]
    axis_bounds = axis_moment_bounds(MODEL, ENVELOPE, JET_ERRORS)
    rng = np.random.default_rng(10)
    # At rest, near the limit (C = 12.3 of 12.6 N m s), then random states.
    h = np.concatenate([[0.0, 12.5], rng.uniform(0.0, 12.0, 298)])
    w = np.concatenate([[0.0, 1.0], rng.uniform(0.0, 0.6, 298)])
    mask = multidiscrete_shield_mask(
        h, axis_bounds, ENVELOPE.lambda_min, RATE_LIMIT, 1.0, rate_norm=w
    ).reshape(300, 6, 3)
    choices = np.array(np.unravel_index(np.arange(3**6), (3,) * 6)).T  # (729, 6)
    allowed_rows = np.all(mask[:, np.arange(6), choices], axis=2)  # (300, 729)
    allowance = ENVELOPE.lambda_min * RATE_LIMIT - momentum_certificate(h, ENVELOPE.lambda_min, w)
    assert np.all(row_bounds[None, :] * allowed_rows <= np.maximum(allowance, 0.0)[:, None] + 1e-12)
    assert np.all(mask[:, :, 0])  # "none" always allowed
    some = allowed_rows.sum(axis=1)
    # Neither vacuous nor all-or-nothing: from rest every action is safe (at most 4 jets
    # fire), near the limit only "none" on every axis, and in between some.
    assert some[0] == 3**6 and some[1] == 1 and np.any((some > 1) & (some < 3**6))


def test_the_randomized_envelope_holds_for_its_draws():
    distribution = PlantDistribution(MODEL.nominal, moment_spread=0.3)
    envelope = PlantEnvelope.from_distribution(distribution)
    assert envelope.lambda_min == pytest.approx(0.7 * MODEL.nominal.principal_moments[0])
    rng = np.random.default_rng(11)
    for _ in range(300):
        inertia, com = distribution.sample_arrays(rng)
        assert np.linalg.eigvalsh(inertia)[0] >= envelope.lambda_min - 1e-12
        assert np.all(com >= envelope.com_lo) and np.all(com <= envelope.com_hi)


def test_a_plant_set_envelope_takes_the_smallest_moment_and_the_com_hull():
    named = POPULATION.extreme_plants()
    envelope = PlantEnvelope.from_plants([p for _, p in named], [n for n, _ in named])
    assert envelope.lambda_min == min(p.principal_moments[0] for _, p in named)
    coms = np.array([p.com for _, p in named])
    np.testing.assert_array_equal(envelope.com_lo, coms.min(axis=0))
    assert envelope.lambda_min >= ENVELOPE.lambda_min  # the population's bound is below


@pytest.mark.parametrize(
    ("inertia", "message"),
    [
        (np.diag([1.0, 2.0, -3.0]), "positive definite"),
        (np.array([[1.0, 0.5, 0], [0, 2.0, 0], [0, 0, 2.5]]), "symmetric"),
        (np.diag([1.0, 1.0, 5.0]), "triangle"),
    ],
)
def test_a_shield_over_a_bad_plant_names_it(inertia, message):
    plants = [MODEL.nominal, (inertia, np.zeros(3))]
    with pytest.raises(ValueError, match=rf"plant 1 \('crew b'\).*{message}"):
        PlantEnvelope.from_plants(plants, ["table2", "crew b"])


def test_a_shield_over_a_population_that_is_not_positive_definite_names_it():
    # A "Table 2" far lighter than the segment model leaves a negative residual: members
    # whose inertia is not positive definite, and a negative certified bound.
    light = CrewPopulation(nominal=MassProperties(np.diag([3.0, 3.0, 2.0]), np.zeros(3)))
    with pytest.raises(ValueError, match=r"'light crew'.*not all positive definite"):
        PlantEnvelope.from_population(light, name="light crew")


def test_the_shield_takes_a_population_a_distribution_or_plants_for_an_envelope():
    assert as_envelope(ENVELOPE) is ENVELOPE
    from_population = as_envelope(POPULATION)
    assert from_population.lambda_min == ENVELOPE.lambda_min
    direct = command_moment_bounds(MODEL, TABLE, POPULATION)
    np.testing.assert_array_equal(direct, command_moment_bounds(MODEL, TABLE, ENVELOPE))
    nominal = as_envelope(MODEL.nominal)
    assert nominal.lambda_min == pytest.approx(MODEL.nominal.principal_moments[0])
    np.testing.assert_array_equal(nominal.com_lo, nominal.com_hi)
    randomized = as_envelope(PlantDistribution(MODEL.nominal))
    assert randomized.lambda_min == pytest.approx(0.9 * MODEL.nominal.principal_moments[0])
    with pytest.raises(ValueError, match="CrewPopulation"):
        as_envelope("population")


def test_bad_shield_arguments_are_named():
    bounds = command_moment_bounds(MODEL, TABLE, ENVELOPE)
    with pytest.raises(ValueError, match="jets_allowed"):
        shield_mask(np.zeros(2), bounds, 12.0, RATE_LIMIT, 1.0)
    with pytest.raises(ValueError, match="lambda_min"):
        shield_mask(np.zeros(2), bounds[:, 4], 0.0, RATE_LIMIT, 1.0)
    with pytest.raises(ValueError, match="time_left"):
        shield_mask(np.zeros(2), bounds[:, 4], 12.0, RATE_LIMIT, 1.0, time_left=-1.0)
    with pytest.raises(ValueError, match="no plants"):
        PlantEnvelope.from_plants([])
    with pytest.raises(ValueError, match="com_lo"):
        PlantEnvelope("box", 10.0, np.ones(3), np.zeros(3))


def test_the_fired_set_bound_is_the_largest_sum_over_the_sets_the_rules_fire():
    """Against a brute force over every part set of at most 4 jets (couples 2, translations
    1), with ties and zeros (not allowed) among the bounds."""
    import itertools

    rng = np.random.default_rng(12)
    couples = rng.choice([0.0, 1.5, 2.9, 3.0], size=(400, 3))
    translations = rng.choice([0.0, 0.7, 1.2, 1.2], size=(400, 3))
    parts = [(2, c) for c in range(3)] + [(1, 3 + t) for t in range(3)]
    values = np.concatenate([couples, translations], axis=1)
    brute = np.zeros(400)
    for size in range(1, 5):
        for chosen in itertools.combinations(parts, size):
            if sum(jets for jets, _ in chosen) <= 4:
                brute = np.maximum(brute, values[:, [i for _, i in chosen]].sum(axis=1))
    np.testing.assert_allclose(_fired_set_bound(couples, translations), brute, rtol=1e-15)


def test_the_engines_shield_is_the_functions_of_this_module():
    jets = ErrorSources(thrust_error=0.05, aero_torque=1e-3)
    shield = RateShield.build(MODEL, TABLE, POPULATION, jets, RATE_LIMIT, 1.0, 60.0)
    np.testing.assert_array_equal(
        shield.bounds, command_moment_bounds(MODEL, TABLE, ENVELOPE, jets)
    )
    rng = np.random.default_rng(13)
    h, w = rng.uniform(0, 12, 50), rng.uniform(0, 0.8, 50)
    allowed, left = rng.integers(0, 5, 50), rng.uniform(0, 60, 50)
    masks = shield.masks(h, w, allowed, left)
    np.testing.assert_array_equal(
        masks,
        shield_mask(
            h,
            shield.bounds,
            ENVELOPE.lambda_min,
            RATE_LIMIT,
            1.0,
            rate_norm=w,
            jets_allowed=allowed,
            disturbance_torque=1e-3,
            time_left=left,
        ),
    )
    actions = rng.integers(0, 13, 50)
    np.testing.assert_array_equal(shield.allows(masks, actions), masks[np.arange(50), actions])
    assert COAST_ROW == 0 and TABLE.n_jets[COAST_ROW].max() == 0


def test_a_multidiscrete_action_passes_the_shield_only_if_every_choice_does():
    table = build_action_table("multidiscrete", MODEL)
    shield = RateShield.build(MODEL, table, ENVELOPE, ErrorSources(), RATE_LIMIT, 1.0, 60.0)
    assert shield.bounds.shape == (6, 2)
    assert table.n_jets[COAST_ROW].max() == 0
    rng = np.random.default_rng(14)
    masks = shield.masks(
        rng.uniform(0, 12.5, 200), rng.uniform(0, 1.0, 200), np.full(200, 4), np.zeros(200)
    )
    actions = rng.integers(0, 3, (200, 6))
    per_axis = masks.reshape(200, 6, 3)[np.arange(200)[:, None], np.arange(6), actions]
    np.testing.assert_array_equal(shield.allows(masks, actions), per_axis.all(axis=1))
    assert 0 < shield.allows(masks, actions).sum() < 200


def test_an_envelope_covers_the_plants_inside_it_only():
    assert ENVELOPE.covers(ENVELOPE)
    assert ENVELOPE.covers(as_envelope(MODEL.nominal))  # Table 2 is in the population
    assert ENVELOPE.covers(as_envelope(PlantDistribution(MODEL.nominal)))
    smallest = dict(POPULATION.extreme_plants())["smallest-moment"]
    assert not as_envelope(PlantDistribution(MODEL.nominal)).covers(as_envelope(smallest))
    shifted = PlantEnvelope("shifted", 20.0, ENVELOPE.com_lo, ENVELOPE.com_hi + 0.01)
    assert not ENVELOPE.covers(shifted)


def test_a_disturbance_that_alone_passes_the_limit_is_refused():
    with pytest.raises(ValueError, match="disturbance torques"):
        RateShield.build(
            MODEL, TABLE, ENVELOPE, ErrorSources(aero_torque=0.25), RATE_LIMIT, 1.0, 60.0
        )
