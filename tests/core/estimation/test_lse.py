"""The Tanygin–Williams estimator: exact recovery, batch = incremental, bias compensation."""

import numpy as np
import pytest

from massprops_env.core.estimation.lse import (
    EstimatorBatch,
    EstimatorSpec,
    build_rows,
    estimate_batch,
)
from massprops_env.core.estimation.metrics import relative_error
from massprops_env.core.physics.maneuvers import MANEUVERS, Maneuver, Segment
from massprops_env.core.physics.params import MassProperties
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.physics.simulate import simulate_maneuver

MODEL = SaferModel()
NOMINAL = MODEL.nominal
SD = MODEL.gyro.noise_sd


def _record(name, plants=NOMINAL, seeds=None):
    rngs = None if seeds is None else [np.random.default_rng(s) for s in seeds]
    plants = plants if seeds is None else [NOMINAL] * len(seeds)
    return simulate_maneuver(MANEUVERS[name], plants, rngs)


def _batch(spec, record, window=None, known=None):
    moment = record.moment_origin if spec.estimate_com else record.moment_cm
    return estimate_batch(spec, record.dt, record.measured, moment, record.force, window, known)


def test_noise_free_triple_spin_up_recovers_the_inertia_exactly():
    estimate = _batch(EstimatorSpec(), _record("triple"))
    assert relative_error(estimate.theta[0], NOMINAL.theta[:6]) < 1e-3  # percent
    assert not estimate.rank_deficient[0]


def test_noise_free_thrusting_recovers_inertia_and_com_exactly():
    estimate = _batch(EstimatorSpec(estimate_com=True), _record("thrusting"))
    assert relative_error(estimate.theta[0, :6], NOMINAL.theta[:6]) < 1e-2
    assert relative_error(estimate.theta[0, 6:], NOMINAL.com) < 1e-2


def test_recovery_of_an_off_nominal_plant():
    # A different body, with the jets still where Table 2's c.m. put them.
    plant = MassProperties(
        [[40.0, -2.0, 3.0], [-2.0, 45.0, -1.0], [3.0, -1.0, 25.0]],
        NOMINAL.com + np.array([0.02, -0.03, 0.01]),
    )
    record = simulate_maneuver(MANEUVERS["thrusting"], plant)
    estimate = _batch(EstimatorSpec(estimate_com=True), record)
    assert relative_error(estimate.theta[0], plant.theta) < 1e-2


def test_coast_only_single_spin_up_is_rank_deficient():
    record = _record("single")
    window = (record.t[1:] >= 5.0)[None]
    estimate = _batch(EstimatorSpec(), record, window)
    assert estimate.rank_deficient[0]
    sv = estimate.singular_values[0]
    assert sv[-1] / sv[0] < 1e-9 and sv[-2] / sv[0] > 0.1  # rank deficiency exactly one


def test_known_parameter_moves_to_the_right_hand_side():
    record = _record("single")
    window = (record.t[1:] >= 5.0)[None]
    spec = EstimatorSpec(known=("I23",))
    estimate = _batch(spec, record, window, known=[[NOMINAL.theta[5]]])
    assert not estimate.rank_deficient[0]
    assert estimate.theta[0, 5] == NOMINAL.theta[5] and estimate.sd[0, 5] == 0.0
    assert relative_error(estimate.theta[0], NOMINAL.theta[:6]) < 1e-3
    assert estimate.singular_values.shape == (1, 5)


@pytest.mark.parametrize("name", ["single", "triple", "thrusting"])
@pytest.mark.parametrize("compensate", [False, True])
def test_incremental_equals_batch(name, compensate):
    spec = EstimatorSpec(estimate_com=name == "thrusting", compensate_bias=compensate, noise_sd=SD)
    record = _record(name, seeds=[11, 12])
    moment = record.moment_origin if spec.estimate_com else record.moment_cm
    batch = _batch(spec, record)
    incremental = EstimatorBatch(spec, 2, record.dt, record.measured[:, 0])
    chunks = np.array_split(np.arange(record.command.size), 37)  # uneven chunk sizes
    for chunk in chunks:
        incremental.update(record.measured[:, chunk + 1], moment[:, chunk], record.force[:, chunk])
    result = incremental.solve()
    assert np.all(batch.cond < 1e6)
    np.testing.assert_allclose(result.theta, batch.theta, rtol=1e-8)
    np.testing.assert_allclose(result.sd, batch.sd, rtol=1e-8)
    np.testing.assert_allclose(result.cond, batch.cond, rtol=1e-8)
    np.testing.assert_allclose(result.singular_values, batch.singular_values, rtol=1e-8)
    assert np.array_equal(result.compensated, batch.compensated)


def test_incremental_history_matches_batch_on_every_prefix():
    spec = EstimatorSpec()
    record = _record("triple", seeds=[5])
    incremental = EstimatorBatch(spec, 1, record.dt, record.measured[:, 0])
    history = incremental.update(record.measured[:, 1:], record.moment_cm, record=True)
    for k in (300, 1000, 2999):
        prefix = estimate_batch(
            spec, record.dt, record.measured[:, : k + 2], record.moment_cm[:, : k + 1]
        )
        from massprops_env.core.estimation.lse import solve_sqrt_information

        at_k = solve_sqrt_information(spec, history[:, k], np.array([k + 1]))
        np.testing.assert_allclose(at_k.theta, prefix.theta, rtol=1e-8)
        np.testing.assert_allclose(at_k.cond, prefix.cond, rtol=1e-8)


def test_window_and_known_values_in_the_incremental_form():
    record = _record("single", seeds=[3])
    window = (record.t[1:] >= 5.0)[None]
    spec = EstimatorSpec(known=("I23",))
    known = [[NOMINAL.theta[5]]]
    batch = _batch(spec, record, window, known)
    incremental = EstimatorBatch(spec, 1, record.dt, record.measured[:, 0], known)
    incremental.update(record.measured[:, 1:], record.moment_cm, in_window=window)
    np.testing.assert_allclose(incremental.solve().theta, batch.theta, rtol=1e-8)
    assert incremental.solve().n_rows[0] == window.sum()


def test_bias_correction_is_unbiased_for_the_noise_free_information():
    """E[z~ z~^T - C] = z z^T, checked entry by entry over many noise draws on a fixed motion."""
    maneuver = Maneuver(
        "short", (Segment("+roll", 0, 1), Segment("+x", 1, 2), Segment("+pitch", 2, 3)), 3.0
    )
    record = simulate_maneuver(maneuver, NOMINAL)
    sd = 0.03  # large noise so that the bias stands far above the Monte Carlo error
    spec = EstimatorSpec(estimate_com=True, compensate_bias=True, noise_sd=sd)
    draws = 4000
    rng = np.random.default_rng(0)
    measured = record.true_rates + rng.normal(size=(draws, *record.true_rates.shape[1:])) * sd
    moment = np.broadcast_to(record.moment_origin, (draws, *record.moment_origin.shape[1:]))
    force = np.broadcast_to(record.force, moment.shape)
    rows, _, corr = build_rows(spec, record.dt, measured, moment, force)
    info = np.einsum("bki,bkj->bij", rows, rows)
    corrected = info - corr
    clean_rows, _, _ = build_rows(
        spec, record.dt, record.true_rates, record.moment_origin, record.force
    )
    clean = clean_rows[0].T @ clean_rows[0]
    stderr = corrected.std(axis=0) / np.sqrt(draws)
    varies = stderr > 0  # entries of Omega_F that this maneuver's forces leave at zero do not
    assert np.all(clean[~varies] == 0) and varies.sum() > 50
    clean, info, corrected, stderr = (
        clean[varies],
        info[:, varies],
        corrected[:, varies],
        stderr[varies],
    )
    bias_raw = np.abs(info.mean(axis=0) - clean) / stderr
    bias_corrected = np.abs(corrected.mean(axis=0) - clean) / stderr
    assert bias_raw.max() > 20  # the plain information is visibly biased ...
    assert bias_corrected.max() < 4.5  # ... the compensated one is not


def test_bias_compensation_beats_plain_lse_on_thrusting():
    record = _record("thrusting", seeds=range(40))
    plain = _batch(EstimatorSpec(estimate_com=True), record)
    spec = EstimatorSpec(estimate_com=True, compensate_bias=True, noise_sd=SD)
    compensated = _batch(spec, record)
    assert np.all(compensated.compensated)
    for part in (slice(0, 6), slice(6, 9)):
        e_plain = np.median(relative_error(plain.theta[:, part], NOMINAL.theta[part]))
        e_comp = np.median(relative_error(compensated.theta[:, part], NOMINAL.theta[part]))
        assert e_comp < e_plain / 5


def test_single_spin_up_compensation_is_declared_untrusted():
    record = _record("single", seeds=range(10))
    spec = EstimatorSpec(compensate_bias=True, noise_sd=SD)
    estimate = _batch(spec, record)
    plain = _batch(EstimatorSpec(), record)
    assert not np.any(estimate.compensated)
    assert np.all(estimate.information_retained < spec.trust_threshold)
    np.testing.assert_array_equal(estimate.theta, plain.theta)  # falls back to, and says so


def test_an_empty_incremental_state_is_finite_and_rank_deficient():
    spec = EstimatorSpec(compensate_bias=True, noise_sd=SD)
    estimate = EstimatorBatch(spec, 3, 0.02, np.zeros((3, 3))).solve()
    assert np.all(estimate.rank_deficient)
    assert np.all(np.isfinite(estimate.theta)) and np.all(np.isfinite(estimate.cond))


def test_bad_data_is_refused_with_the_reason():
    record = _record("triple")
    spec = EstimatorSpec()
    bad = record.measured.copy()
    bad[0, 10, 1] = np.nan
    with pytest.raises(ValueError, match="measured contains NaN"):
        _batch(spec, type(record)(**{**record.__dict__, "measured": bad}))
    with pytest.raises(ValueError, match="3 rows cannot determine 6 parameters"):
        estimate_batch(spec, 0.02, record.measured[:, :4], record.moment_cm[:, :3])
    with pytest.raises(ValueError, match="moment must have shape"):
        estimate_batch(spec, 0.02, record.measured, record.moment_cm[:, :5])
    with pytest.raises(ValueError, match="known parameter 'Rx'"):
        EstimatorSpec(known=("Rx",))
    with pytest.raises(ValueError, match="known_values are needed"):
        estimate_batch(EstimatorSpec(known=("I23",)), 0.02, record.measured, record.moment_cm)
    with pytest.raises(ValueError, match="trust_threshold"):
        EstimatorSpec(trust_threshold=1.5)
