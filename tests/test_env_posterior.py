"""The env's running posterior (Van Trees) bound: the batch computation's on the recording,
the flight world's reference figures, the "posterior" reward, the vector env, bad input."""

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence

import massprops_env  # noqa: F401  (registers the ids)
from massprops_env.config import FULL_ENV_ID, INERTIA_ENV_ID, error_preset
from massprops_env.core.engine.recording import stack_recordings
from massprops_env.core.information.data import GyroData, OutputErrorModel
from massprops_env.core.information.posterior import posterior
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.world.calibration import JetFiring, calibration_values
from massprops_env.policies import scripted_policy

FLIGHT = error_preset("flight")
INERTIA_KEYS = ("posterior_I", "posterior_shape", "posterior_Iinv_m")
FULL_KEYS = ("posterior_I", "posterior_shape", "posterior_R", "posterior_Iinv_m")


def _episode(env, policy_name=None, seed=0):
    """Every step's info of one episode: the scripted maneuver, else seeded random actions."""
    obs, info = env.reset(seed=seed)
    policy = scripted_policy(policy_name, env.unwrapped.config) if policy_name else None
    env.action_space.seed(seed)
    infos, rewards, done = [info], [], False
    while not done:
        action = policy.predict(obs)[0] if policy else env.action_space.sample()
        obs, reward, terminated, truncated, info = env.step(action)
        infos.append(info)
        rewards.append(reward)
        done = terminated or truncated
    return infos, np.array(rewards)


def _batch_posterior(env, recording):
    """`information.posterior` of the recorded episode at its true plant and calibration,
    under the env's priors (the jets fired recovered from the nominal commands)."""
    model = SaferModel()
    data = stack_recordings([recording])
    jets = JetFiring.from_commands(model, data.moment_origin, data.force)
    data = GyroData(
        data.measured,
        data.moment_origin,
        data.force,
        data.com,
        data.dt,
        data.noise_sd,
        n_substeps=data.n_substeps,
        jets=jets,
    )
    priors = env.unwrapped.config.calibration_priors()
    calibrated = OutputErrorModel.calibrated(
        priors, jets.jet_names, estimate_com=recording.estimate_com
    )
    k = 9 if recording.estimate_com else 6
    truth = calibrated.theta_of(
        recording.true_theta[:k], calibration_values(recording.errors, model)
    )
    return posterior(calibrated, data, truth[None], priors)


@pytest.mark.parametrize(
    ("env_id", "policy_name", "mode", "kwargs"),
    [
        (INERTIA_ENV_ID, "triple", "discrete", {"priors": "flight"}),
        (INERTIA_ENV_ID, "triple", "discrete", FLIGHT),
        (INERTIA_ENV_ID, None, "discrete", FLIGHT),
        (INERTIA_ENV_ID, None, "multidiscrete", FLIGHT),
        (FULL_ENV_ID, "thrusting", "discrete", FLIGHT),
        (FULL_ENV_ID, None, "multidiscrete", FLIGHT),
    ],
    ids=[
        "triple-clean-world-flight-priors",
        "triple-flight",
        "random-flight",
        "random-multidiscrete-flight",
        "full-thrusting-flight",
        "full-random-multidiscrete",
    ],
)
def test_the_running_posterior_is_the_batch_posterior_of_the_recording(
    env_id, policy_name, mode, kwargs
):
    """At the episode's end the env's bounds, followed step by step in the compiled kernel,
    are `information.posterior`'s of the whole recording at the true plant and calibration."""
    env = gym.make(env_id, track_information=True, record_episode=True, action_mode=mode, **kwargs)
    infos, _ = _episode(env, policy_name, seed=3)
    final = infos[-1]
    reference = _batch_posterior(env, final["recording"])
    keys = FULL_KEYS if env_id == FULL_ENV_ID else INERTIA_KEYS
    assert set(keys) | {"posterior_rank"} <= set(final)
    if env_id == INERTIA_ENV_ID:
        assert "posterior_R" not in final
    for key in keys:
        assert final[key] == pytest.approx(getattr(reference, key)[0], rel=1e-8), key
    assert final["posterior_rank"] == reference.rank[0] == reference.free[0].sum()
    # Never NaN: infinite (and rank-deficient) before the data determine the inertia, then
    # finite for good; the rank never falls.
    values = np.array([[info[key] for key in keys] for info in infos])
    assert not np.isnan(values).any()
    assert np.isinf(values[0]).all() and infos[0]["posterior_rank"] == 0
    finite = np.isfinite(values[:, 0])
    first = int(np.argmax(finite))
    assert np.all(finite[first:]) and np.all(np.isinf(values[:first, 0]))
    ranks = np.array([info["posterior_rank"] for info in infos])
    assert np.all(np.diff(ranks) >= 0)


def test_the_triple_spin_up_under_flight_priors_gives_the_flight_worlds_figures():
    """The nominal plant's triple spin-up with the `flight` preset's bounds as priors: the
    flight-world reference figures, bound_I 1.26 % and bound_shape 0.142 %, within 15 % (at
    the nominal calibration, and in the flight world at a drawn one)."""
    for kwargs in ({"priors": "flight"}, FLIGHT):
        env = gym.make(INERTIA_ENV_ID, plant="nominal", track_information=True, **kwargs)
        final = _episode(env, "triple", seed=0)[0][-1]
        assert final["posterior_I"] == pytest.approx(1.26, rel=0.15)
        assert final["posterior_shape"] == pytest.approx(0.142, rel=0.15)
        # The calibration costs the clean bound most of its worth.
        assert final["posterior_I"] > 20 * final["crlb_I"]


def _clipped_log_mean(info, keys, config):
    lo, hi = np.log10(config.error_floor_percent), np.log10(config.error_cap_percent)
    return np.mean([np.clip(np.log10(info[key]), lo, hi) for key in keys])


@pytest.mark.parametrize(
    ("env_id", "policy_name"), [(INERTIA_ENV_ID, "triple"), (FULL_ENV_ID, None)]
)
def test_posterior_reward_is_the_decrease_of_the_clipped_mean_log_bound(env_id, policy_name):
    env = gym.make(
        env_id, reward_mode="posterior", priors="flight", error_weight=1.3, propellant_cost=0.01
    )
    config = env.unwrapped.config
    infos, rewards = _episode(env, policy_name, seed=4)
    keys = ("posterior_I", "posterior_shape") + (("posterior_R",) if env_id == FULL_ENV_ID else ())
    e = np.array([_clipped_log_mean(info, keys, config) for info in infos])
    assert e[0] == pytest.approx(np.log10(config.error_cap_percent))
    fired = np.diff([info["jet_seconds_used"] for info in infos])
    # (the episode ends at the first step past the rate limit)
    penalty = [config.rate_limit_penalty * info["rate_limit_exceeded"] for info in infos[1:]]
    expected = 1.3 * (e[:-1] - e[1:]) - 0.01 * fired - np.array(penalty)
    np.testing.assert_allclose(rewards, expected, rtol=1e-9, atol=1e-12)
    assert e[-1] < e[0]  # the maneuver did tell something


def test_posterior_off_without_priors_and_the_default_env_unchanged():
    """Tracking the information in the clean world puts no prior in play: no posterior
    entries, and the same steps as before the priors existed (the Cramér–Rao bound alone)."""
    infos, _ = _episode(gym.make(INERTIA_ENV_ID, track_information=True), "triple", seed=1)
    assert all("posterior_I" not in info for info in infos)
    flown = gym.make(INERTIA_ENV_ID, track_information=True, priors="flight")
    with_priors, _ = _episode(flown, "triple", seed=1)
    for a, b in zip(infos, with_priors, strict=True):
        assert a["crlb_I"] == b["crlb_I"] or (np.isinf(a["crlb_I"]) and np.isinf(b["crlb_I"]))
        np.testing.assert_array_equal(a["estimate"], b["estimate"])


@pytest.mark.parametrize("env_id", [INERTIA_ENV_ID, FULL_ENV_ID])
def test_vector_env_with_the_posterior_equals_single_envs(env_id):
    n = 20  # above the parallel threshold: the multi-threaded kernel is the one compared
    kwargs = {"reward_mode": "posterior", "action_mode": "multidiscrete", **FLIGHT}
    native = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
    reference = gym.make_vec(env_id, num_envs=n, vectorization_mode="sync", **kwargs)
    assert data_equivalence(native.reset(seed=7), reference.reset(seed=7))
    native.action_space.seed(2)
    for _ in range(70):  # through an autoreset of every env
        actions = native.action_space.sample()
        a, b = native.step(actions), reference.step(actions)
        assert "posterior_I" in a[-1]
        assert data_equivalence(a, b, exact=True)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"priors": "flihgt"}, "priors='flihgt': unknown error preset \\(did you mean 'flight'"),
        ({"priors": {"thrust_error": -0.1}}, "priors\\['thrust_error'\\]"),
        ({"priors": {"gyro_scale_error": float("nan")}}, "priors\\['gyro_scale_error'\\]"),
        ({"priors": {"aero_torque_nm": float("inf")}}, "priors\\['aero_torque_nm'\\]"),
        ({"priors": {"thrust_eror": 0.05}}, "thrust_eror"),
        ({"priors": 0.05}, "priors=0.05"),
        ({"reward_mode": "posterior"}, "posterior"),
        ({"reward_mode": "posterior", "priors": {"thrust_error": 0.0}}, "priors"),
    ],
)
def test_bad_priors_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make(INERTIA_ENV_ID, **kwargs)
