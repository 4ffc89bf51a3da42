"""Every estimator on the same recorded episodes (`massprops evaluate --estimators`)."""

import json
from pathlib import Path

import numpy as np
import pytest

from agents.estimators import (
    CALIBRATED_ESTIMATORS,
    ESTIMATORS,
    POSTERIOR_KEYS,
    estimate_episodes,
    parse_estimators,
)
from agents.estimators import summarize as estimator_summary
from agents.evaluate import ESTIMATOR_KEYS as ESTIMATOR_TABLE_KEYS
from agents.evaluate import evaluate_policies, summarize
from massprops.commands.evaluate import main
from massprops_env.config import ENV_DEFAULTS, FULL_ENV_ID, INERTIA_ENV_ID

INERTIA = ENV_DEFAULTS[INERTIA_ENV_ID].as_kwargs()
ESTIMATOR_KEYS = set(ESTIMATOR_TABLE_KEYS)
"""What every estimator's summary holds: the columns the evaluation's table writes."""


@pytest.fixture(scope="module")
def inertia_results():
    return evaluate_policies(
        ["single", "coast"], INERTIA_ENV_ID, INERTIA, (100000, 12), estimators=ESTIMATORS
    )


def test_the_lse_on_the_recording_is_the_envs_own_estimate(inertia_results):
    for result in inertia_results.values():
        np.testing.assert_allclose(result.estimates["lse"].eps_I, result.results.eps_I, rtol=1e-7)


def test_ml_is_near_the_bound_and_far_below_the_lse_on_the_single_spin_up(inertia_results):
    single = inertia_results["single"]
    bound = single.results.crlb_I
    ml = single.estimates["ml"]
    assert ml.converged.all()
    assert np.sqrt(np.mean((ml.eps_I / bound) ** 2)) < 1.5
    assert np.median(ml.eps_I) < np.median(single.estimates["lse"].eps_I) / 100
    # The bias-compensated LSE does not trust itself there and reports the plain LSE.
    assert not single.estimates["bias_compensated"].converged.any()


def test_summary_has_the_information_keys_and_no_infinity(inertia_results):
    summary = summarize(inertia_results, INERTIA_ENV_ID, (100000, 12))
    for policy in summary["policies"].values():
        assert set(policy["estimators"]) == set(ESTIMATORS)
        for name, entry in policy["estimators"].items():
            extra = set(POSTERIOR_KEYS) if name in CALIBRATED_ESTIMATORS else set()
            assert set(entry) == ESTIMATOR_KEYS | extra
        assert policy["crlb_R_median"] is None
    coast = summary["policies"]["coast"]
    assert coast["crlb_I_median"] is None  # no excitation: an infinite bound
    assert coast["estimators"]["ml"]["converged_fraction"] == 0.0
    assert summary["policies"]["triple"]["ml_ratio_to_triple"] == 1.0
    json.dumps(summary, allow_nan=False)


def test_full_env_reports_the_com_too():
    results = evaluate_policies(
        ["thrusting"],
        FULL_ENV_ID,
        ENV_DEFAULTS[FULL_ENV_ID].as_kwargs(),
        (100000, 4),
        estimators=("ml",),
    )
    summary = summarize(results, FULL_ENV_ID, (100000, 4))
    thrusting = summary["policies"]["thrusting"]
    assert thrusting["crlb_R_median"] > 0 and thrusting["estimators"]["ml"]["eps_R_median"] > 0
    # The triple spin-up fires couples only: its data hold no c.m. information.
    triple = summary["policies"]["triple"]
    assert triple["crlb_R_median"] is None
    assert triple["estimators"]["ml"]["converged_fraction"] == 0.0


def test_default_evaluation_output_is_unchanged():
    summary = summarize(
        evaluate_policies(["single"], INERTIA_ENV_ID, INERTIA, (5, 3)), INERTIA_ENV_ID, (5, 3)
    )
    assert all(
        "estimators" not in p and "crlb_I_median" not in p for p in summary["policies"].values()
    )


def test_cli_writes_the_tables_and_the_plot(tmp_path, capsys):
    out = tmp_path / "evaluation"
    assert main(["single", "--seeds", "100000:3", "--estimators", "lse,ml", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "RMS ε(I)/crlb" in printed and "ML ε(I) / triple's" in printed
    for name in (
        "evaluation.json",
        "estimators.csv",
        "eps_vs_crlb.png",
        "evaluation.md",
        "episodes.npz",
    ):
        assert (out / name).exists(), name
    data = json.loads((out / "evaluation.json").read_text())
    assert set(data["policies"]["single"]["estimators"]) == {"lse", "ml"}


@pytest.mark.parametrize(
    ("text", "message"),
    [("lse,kalman", "unknown estimator 'kalman'"), (" , ", "name at least one")],
)
def test_bad_estimator_names_are_named(text, message):
    with pytest.raises(ValueError, match=message):
        parse_estimators(text)


def test_bad_estimator_on_the_command_line_is_an_argparse_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["single", "--estimators", "lsq"])
    assert exit_info.value.code == 2
    assert "unknown estimator 'lsq'" in capsys.readouterr().err


# ------------------------------------------------- estimators that expect the real errors
def _recorded(policy: str, count: int = 3, **errors):
    """Noise-free recorded episodes of ``policy`` in a world with ``errors``."""
    from agents.rollout import CoastPolicy, ScriptedPolicy, rollout
    from massprops_env.vector_env import SaferVectorEnv

    env = SaferVectorEnv(num_envs=count, record_episode=True, gyro_noise_deg_s=0.0, **errors)
    actor = CoastPolicy() if policy == "coast" else ScriptedPolicy(policy)
    return rollout(actor, env, seed=100000).recordings


def test_augmented_estimators_recover_an_injected_bias_and_torque_noise_free():
    """The env draws a gyro bias and Table 6's torques; from the recorded gyro data and the
    nominal jets the ML with bias and torque recovers the plant, and the LSE with a bias
    recovers it where only the bias is on, while the plain estimators are biased."""
    both = _recorded("triple", gyro_bias_range_deg_s=0.05, aero_torque_nm=7e-4)
    out = estimate_episodes(both, ("ml", "ml_bias"))
    assert np.all(out["ml_bias"].eps_I < 1e-4) and out["ml_bias"].converged.all()
    assert np.all(out["ml"].eps_I > 100 * out["ml_bias"].eps_I)
    bias_only = _recorded("triple", gyro_bias_range_deg_s=0.05)
    out = estimate_episodes(bias_only, ("lse", "lse_bias", "bias_compensated_bias"))
    assert np.all(out["lse_bias"].eps_I < 1e-3)
    assert np.all(out["lse"].eps_I > 30 * out["lse_bias"].eps_I)


def test_the_command_estimator_sees_through_jet_errors_noise_free():
    recordings = _recorded("triple", thrust_error=0.05, jet_misalignment_deg=1.0)
    out = estimate_episodes(recordings, ("lse", "lse_commands"))
    commands, lse = out["lse_commands"], out["lse"]
    assert np.all(commands.eps_shape < 1e-2) and np.all(commands.eps_Iinv_m < 1e-2)
    assert np.all(lse.eps_Iinv_m > 0.3) and np.all(lse.eps_shape > 10 * commands.eps_shape)


def test_scores_of_an_episode_that_fired_nothing_are_defined():
    out = estimate_episodes(_recorded("coast", count=1), ("lse", "lse_commands"))
    for result in out.values():
        assert result.eps_shape[0] == 100.0 and result.eps_I[0] == 100.0
        assert np.isnan(result.eps_Iinv_m[0])  # no command: left out of every statistic
    assert not out["lse_commands"].converged[0]


# ------------------------------------------------- today's estimators, bit for bit
VERSION_0_1 = Path(__file__).resolve().parent.parent / "data" / "estimators_v0_1.json"


def _flight_cases():
    from massprops_env.core.physics.maneuvers import MANEUVERS
    from tests.core.flight_data import FLIGHT, fly_with_errors

    return {
        "triple_flight": lambda: [
            fly_with_errors(MANEUVERS["triple"], s, FLIGHT) for s in (0, 1, 2)
        ],
        "thrusting_flight_full": lambda: [
            fly_with_errors(MANEUVERS["thrusting"], s, FLIGHT, estimate_com=True) for s in (3, 4)
        ],
        "single_clean": lambda: [fly_with_errors(MANEUVERS["single"], s) for s in (5, 6)],
    }


def _host_has_avx512() -> bool:
    import llvmlite.binding as llvm

    return bool(llvm.get_host_cpu_features().get("avx512f"))


VERSION_0_1_RTOL = 1e-5
"""How far a host whose compiled code rounds otherwise may sit from version 0.1's numbers:
the recordings then differ in their last bits, and the iterative ML fits carry that to
about 1e-6 relative in the errors of their estimates."""


@pytest.mark.parametrize("case", ["triple_flight", "thrusting_flight_full", "single_clean"])
def test_the_estimators_give_the_numbers_of_version_0_1(case):
    """Every estimator that does not calibrate (no priors) on flight-world and clean data: the
    same eps, shape, I^-1 m errors and convergence as version 0.1's code gave them, before
    the calibration parameters and the kernels' named state existed
    (tests/data/estimators_v0_1.json, computed by that code on a host with AVX-512). numba
    compiles for the host CPU, so the comparison is to the last bit on such a host and to
    `VERSION_0_1_RTOL` on others (convergence flags exactly on every host)."""
    reference = json.loads(VERSION_0_1.read_text())[case]
    out = estimate_episodes(_flight_cases()[case](), tuple(reference))
    exact = _host_has_avx512()
    for name, fields in reference.items():
        for field, expected in fields.items():
            value = getattr(out[name], field)
            if expected is None:
                assert value is None, (name, field)
                continue
            value = np.asarray(value)
            if value.dtype == bool:
                assert value.tolist() == expected, (name, field)
            elif exact:
                assert [float(x).hex() for x in value] == expected, (name, field)
            else:
                want = [float.fromhex(x) for x in expected]
                np.testing.assert_allclose(value, want, rtol=VERSION_0_1_RTOL, err_msg=name)


# ------------------------------------------------- map, with the world's priors or any
def _flight_recordings(name: str, count: int, **kwargs):
    from massprops_env.core.physics.maneuvers import MANEUVERS
    from tests.core.flight_data import FLIGHT, fly_with_errors

    return [fly_with_errors(MANEUVERS[name], 200 + s, FLIGHT, **kwargs) for s in range(count)]


def test_map_with_the_worlds_priors_reaches_its_posterior_bound_where_ml_bias_does_not():
    """Six flight-world triple spin-ups on the nominal plant: map converges with white
    residuals, its bound at the true plant is the note's (posterior_I 1.26 %, posterior_shape
    0.142 %, within the spread the drawn calibration gives the information: 5 %), and its
    shape error is well below the bias- and torque-augmented ML's (which leaves the jets' and
    the gyro's errors in it); a preset name gives the same numbers as the world's bounds."""
    from tests.core.flight_data import FLIGHT

    recordings = _flight_recordings("triple", 6)
    out = estimate_episodes(recordings, ("ml_bias", "map"), world=FLIGHT)
    result = out["map"]
    assert result.converged.all() and result.white.all()
    np.testing.assert_allclose(result.posterior_I, 1.26, rtol=0.05)
    np.testing.assert_allclose(result.posterior_shape, 0.142, rtol=0.05)
    assert result.posterior_R is None and np.all(np.isfinite(result.posterior_Iinv_m))
    assert np.median(result.eps_shape) < 0.5 * np.median(out["ml_bias"].eps_shape)
    ratio = np.sqrt(np.mean((result.eps_shape / result.posterior_shape) ** 2))
    assert 0.4 < ratio < 2.0  # 6 episodes: a loose check, the core's Monte Carlo is tight
    named = estimate_episodes(recordings, ("map",), priors="flight")["map"]
    np.testing.assert_array_equal(named.eps_I, result.eps_I)
    summary = estimator_summary(out, np.full(6, 0.0238), None)
    entry = summary["estimators"]["map"]
    assert entry["white_fraction"] == 1.0 and entry["posterior_R_median"] is None
    assert entry["eps_shape_over_posterior_rms"] == pytest.approx(ratio)
    json.dumps(summary, allow_nan=False)


def test_map_in_the_full_env_reports_the_com_bound():
    from tests.core.flight_data import FLIGHT

    recordings = _flight_recordings("thrusting", 2, estimate_com=True)
    result = estimate_episodes(recordings, ("map",), world=FLIGHT)["map"]
    assert result.converged.all()
    assert np.all(np.isfinite(result.posterior_R)) and np.all(result.eps_R > 0)


def test_flight_priors_in_the_clean_world():
    """A flight computer that assumes its hardware spec where the hardware is perfect: map
    with the flight priors on clean data still converges, near its (larger) bound."""
    from massprops_env.core.physics.maneuvers import MANEUVERS
    from tests.core.flight_data import fly_with_errors

    recordings = [fly_with_errors(MANEUVERS["triple"], 300 + s) for s in range(3)]
    out = estimate_episodes(recordings, ("ml", "map"), priors="flight")
    assert out["map"].converged.all()
    assert np.all(out["map"].posterior_I > 10 * np.median(out["ml"].eps_I))
    # The clean world's own priors (none): map is the plain output-error fit.
    clean = estimate_episodes(recordings, ("map",))["map"]
    np.testing.assert_allclose(clean.eps_I, out["ml"].eps_I, rtol=1e-3)


def test_map_without_the_data_it_needs_is_named():
    from tests.core.flight_data import FLIGHT

    recordings = _flight_recordings("triple", 1)
    with pytest.raises(ValueError, match="estimator 'map' needs priors"):
        estimate_episodes(recordings, ("map",))
    with pytest.raises(ValueError, match="unknown error preset 'flihgt' \\(did you mean 'flight'"):
        estimate_episodes(recordings, ("map",), priors="flihgt")
    with pytest.raises(ValueError, match="priors must be a preset name"):
        estimate_episodes(recordings, ("map",), priors=0.05)
    noise_free = _flight_recordings("triple", 1, noise_sd=0.0)
    with pytest.raises(ValueError, match="map needs the gyro noise SD"):
        estimate_episodes(noise_free, ("map",), world=FLIGHT)
