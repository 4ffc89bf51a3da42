"""The Gymnasium env: conformance, determinism, the paper's maneuvers through it, robustness."""

import pickle
import subprocess
import sys
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env as gym_check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import massprops_env  # noqa: F401  (registers the ids)
from massprops_env.config import FULL_ENV_ID, INERTIA_ENV_ID
from massprops_env.core.estimation.lse import EstimatorSpec, estimate_batch
from massprops_env.core.estimation.metrics import relative_error
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.simulate import simulate_maneuver
from massprops_env.policies import scripted_policy

IDS = [INERTIA_ENV_ID, FULL_ENV_ID]
MODES = ["discrete", "multidiscrete"]


def _rollout(env, policy=None, seed=0, options=None):
    obs, info = env.reset(seed=seed, options=options)
    trace = [(obs, 0.0, False, False, info)]
    done = False
    while not done:
        action = env.action_space.sample() if policy is None else policy.predict(obs)[0]
        obs, reward, terminated, truncated, info = env.step(action)
        trace.append((obs, reward, terminated, truncated, info))
        done = terminated or truncated
    return trace


def _same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b, strict=True))
    return np.array_equal(a, b)


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", MODES)
def test_gymnasium_and_sb3_checkers_pass_without_warnings(env_id, mode):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        gym_check_env(gym.make(env_id, action_mode=mode, render_mode="rgb_array").unwrapped)
        sb3_check_env(gym.make(env_id, action_mode=mode), warn=True)


def test_reachable_without_importing_the_package():
    code = (
        "import gymnasium as gym, sys\n"
        "env = gym.make('massprops_env:MassProps/SaferInertia-v0')\n"
        "obs, info = env.reset(seed=0)\n"
        "assert env.spec.max_episode_steps == 60, env.spec\n"
        "print(type(env.unwrapped).__name__)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "SaferEnv"


@pytest.mark.parametrize("env_id", IDS)
def test_spaces_and_episode_length(env_id):
    env = gym.make(env_id)
    assert env.action_space == gym.spaces.Discrete(13)
    assert env.observation_space.dtype == np.float32
    assert np.all(np.isfinite(env.observation_space.low)) and np.all(
        np.isfinite(env.observation_space.high)
    )
    trace = _rollout(env, scripted_policy("triple", env.unwrapped.config))
    steps = 60 if env_id == INERTIA_ENV_ID else 64
    assert len(trace) - 1 == steps and trace[-1][3] and not trace[-1][2]
    assert (
        gym.make(env_id, observe_estimator=True).observation_space.shape[0]
        > env.observation_space.shape[0]
    )


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", MODES)
def test_same_seed_same_rollout_and_another_seed_differs(env_id, mode):
    runs = []
    for seed in (3, 3, 4):
        env = gym.make(env_id, action_mode=mode, observe_estimator=True)
        env.action_space.seed(seed)
        runs.append(_rollout(env, seed=seed))
    assert _same(runs[0], runs[1])
    assert not _same(runs[0], runs[2])


def test_plant_and_noise_follow_the_seed():
    env = gym.make(INERTIA_ENV_ID)
    _, info_a = env.reset(seed=10)
    _, info_b = env.reset(seed=11)
    _, info_c = env.reset(seed=10)
    assert not np.array_equal(info_a["true_theta"], info_b["true_theta"])
    np.testing.assert_array_equal(info_a["true_theta"], info_c["true_theta"])
    _, nominal = env.reset(seed=10, options={"plant": "nominal"})
    np.testing.assert_array_equal(
        nominal["true_theta"], env.unwrapped.engine.model.nominal.theta[:6]
    )
    fixed = gym.make(INERTIA_ENV_ID, plant="nominal")
    _, info = fixed.reset(seed=1)
    np.testing.assert_array_equal(info["true_theta"], nominal["true_theta"])


def test_pickle_round_trip_of_a_live_env():
    env = gym.make(FULL_ENV_ID, action_mode="multidiscrete")
    env.reset(seed=5)
    for action in ([1, 0, 0, 1, 0, 0], [0, 0, 0, 0, 2, 0], [0, 2, 0, 0, 0, 0]):
        env.step(np.array(action))
    twin = pickle.loads(pickle.dumps(env))
    for _ in range(20):
        action = env.action_space.sample()
        assert _same(env.step(action), twin.step(action))


def test_triple_spin_up_in_the_env_gives_the_reproductions_4d_and_4n():
    """Same core: the env's triple spin-up on the nominal plant equals the batch estimate.

    With the nominal plant the env draws nothing but gyro noise from its seed, in the same
    order as the reproduction's generator, so even noisy runs agree seed by seed.
    """
    nominal = gym.make(INERTIA_ENV_ID).unwrapped.engine.model.nominal
    for noise, seeds in ((0.0, [0]), (0.1, range(200))):
        env = gym.make(INERTIA_ENV_ID, plant="nominal", gyro_noise_deg_s=noise)
        policy = scripted_policy("triple", env.unwrapped.config)
        estimates, jet_seconds = [], set()
        for seed in seeds:
            info = _rollout(env, policy, seed=seed)[-1][4]
            estimates.append(info["estimate"])
            jet_seconds.add(float(info["jet_seconds_used"]))
        rngs = None if noise == 0 else [np.random.default_rng(s) for s in seeds]
        record = simulate_maneuver(MANEUVERS["triple"], [nominal] * len(seeds), rngs)
        batch = estimate_batch(EstimatorSpec(), record.dt, record.measured, record.moment_cm)
        np.testing.assert_allclose(estimates, batch.theta, rtol=1e-9)
        eps = relative_error(np.array(estimates), nominal.theta[:6])
        assert jet_seconds == {30.0}
        if noise == 0:
            assert eps[0] < 1e-3
        else:
            assert 0.1 < np.median(eps) < 1.5  # the reproduction's 4n: 0.26 % median


def test_thrusting_in_the_full_env_gives_the_reproductions_7d_and_7n():
    nominal = gym.make(FULL_ENV_ID).unwrapped.engine.model.nominal
    for noise, seeds in ((0.0, [0]), (0.1, range(50))):
        env = gym.make(FULL_ENV_ID, plant="nominal", gyro_noise_deg_s=noise)
        policy = scripted_policy("thrusting", env.unwrapped.config)
        estimates = [_rollout(env, policy, seed=s)[-1][4]["estimate"] for s in seeds]
        rngs = None if noise == 0 else [np.random.default_rng(s) for s in seeds]
        record = simulate_maneuver(MANEUVERS["thrusting"], [nominal] * len(seeds), rngs)
        spec = EstimatorSpec(estimate_com=True)
        batch = estimate_batch(spec, record.dt, record.measured, record.moment_origin, record.force)
        np.testing.assert_allclose(estimates, batch.theta, rtol=1e-9)


def test_bias_compensated_estimator_by_kwarg():
    env = gym.make(FULL_ENV_ID, plant="nominal", estimator="bias_compensated")
    policy = scripted_policy("thrusting", env.unwrapped.config)
    plain = gym.make(FULL_ENV_ID, plant="nominal")
    eps_bc, eps_plain = [], []
    for seed in range(20):
        info = _rollout(env, policy, seed=seed)[-1][4]
        assert info["compensated"]
        eps_bc.append(info["eps_I"])
        eps_plain.append(_rollout(plain, policy, seed=seed)[-1][4]["eps_I"])
    assert np.median(eps_bc) < np.median(eps_plain) / 3


def test_return_is_a_function_of_the_final_cond_and_error():
    env = gym.make(INERTIA_ENV_ID, cond_weight=0.7, error_weight=1.3)
    config = env.unwrapped.config
    for seed in range(3):
        trace = _rollout(env, scripted_policy("triple", config), seed=seed)
        final = trace[-1][4]
        expected = 0.7 * (config.log10_cond_cap - np.log10(final["cond"]))
        expected += 1.3 * (np.log10(config.error_cap_percent) - np.log10(final["eps_I"]))
        assert sum(step[1] for step in trace) == pytest.approx(expected, rel=1e-9)


def test_propellant_runs_out_refused_firings_coast_and_the_mask_says_so():
    env = gym.make(INERTIA_ENV_ID, jet_budget=5.0, propellant_cost=0.1)
    obs, info = env.reset(seed=0)
    assert info["action_mask"].all()
    rewards = []
    for step in range(4):
        obs, reward, *_, info = env.step(1)  # +roll: 2 jets, 2 jet-seconds per step
        rewards.append(reward)
        if step < 2:
            assert not info["firing_refused"] and info["jets_fired"] == 2
    assert info["firing_refused"] and info["jets_fired"] == 0
    assert info["jet_seconds_used"] == 4.0
    mask = env.unwrapped.action_masks()
    assert mask[0] and not mask[1:7].any() and mask[7:].all()  # 1 jet-second left: singles only
    np.testing.assert_array_equal(mask, info["action_mask"])
    obs, _, _, _, info = env.step(7)  # +x fits
    assert info["jets_fired"] == 1 and obs[7] == 0.0


def test_rate_limit_ends_the_episode_with_the_penalty():
    env = gym.make(INERTIA_ENV_ID, jet_budget=500.0, rate_limit_deg_s=20.0, rate_limit_penalty=7.0)
    env.reset(seed=0)
    for _ in range(60):
        _, reward, terminated, truncated, info = env.step(1)
        if terminated:
            break
    assert terminated and not truncated and info["rate_limit_exceeded"]
    assert info["peak_rate_deg_s"] > 20.0
    assert reward < -6.0
    with pytest.raises(RuntimeError, match="reset"):
        env.unwrapped.step(0)


@pytest.mark.parametrize(
    ("action", "mode"),
    [
        (13, "discrete"),
        (-1, "discrete"),
        (np.array([0, 0, 0, 0, 0, 3]), "multidiscrete"),
        ("x", "discrete"),
    ],
)
def test_invalid_actions_are_named(action, mode):
    env = gym.make(INERTIA_ENV_ID, action_mode=mode).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="not in the action space"):
        env.step(action)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"jet_budjet": 3}, "unknown env kwarg 'jet_budjet'"),
        ({"action_mode": "continuous"}, "action_mode='continuous'"),
        ({"decision_interval": 0.03}, "decision_interval"),
        ({"render_mode": "ansi"}, "render_mode='ansi'"),
        ({"estimator": "kalman"}, "estimator='kalman'"),
    ],
)
@pytest.mark.filterwarnings("ignore:.*render_mode='ansi'")  # gym.make's own notice
def test_invalid_kwargs_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make(INERTIA_ENV_ID, **kwargs)


def test_invalid_reset_options_are_named():
    env = gym.make(INERTIA_ENV_ID)
    with pytest.raises(ValueError, match="unknown reset option 'plnt'"):
        env.reset(options={"plnt": "nominal"})
    with pytest.raises(ValueError, match="plant='big'"):
        env.reset(options={"plant": "big"})


@pytest.mark.slow
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("mode", MODES)
def test_fuzz_random_episodes_stay_finite_and_inside_the_space(env_id, mode):
    env = gym.make(env_id, action_mode=mode, observe_estimator=True, estimator="bias_compensated")
    env.action_space.seed(0)
    space = env.observation_space
    for episode in range(500):
        obs, info = env.reset(seed=1000 + episode)
        done = False
        while not done:
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert space.contains(obs), (episode, obs)
            assert np.isfinite(reward)
            for key, value in info.items():
                assert np.all(np.isfinite(value)), (key, value)
            done = terminated or truncated


# ----------------------------------------------------------------------------------------------
# The information limit: bounds in the info, the information reward, recorded episodes
# ----------------------------------------------------------------------------------------------


def _recorded_episode(env_id, policy_name, seed=0, **kwargs):
    env = gym.make(env_id, record_episode=True, **kwargs)
    trace = _rollout(env, scripted_policy(policy_name, env.unwrapped.config), seed=seed)
    return env, trace


@pytest.mark.parametrize(
    ("env_id", "maneuver"), [(INERTIA_ENV_ID, "triple"), (FULL_ENV_ID, "thrusting")]
)
def test_the_bound_in_the_info_is_the_cores_bound_of_the_recorded_data(env_id, maneuver):
    from massprops_env.core.engine.recording import stack_recordings
    from massprops_env.core.information.data import OutputErrorModel
    from massprops_env.core.information.fisher import cramer_rao

    env, trace = _recorded_episode(env_id, maneuver, seed=3, track_information=True)
    final = trace[-1][-1]
    recording = final["recording"]
    assert recording.measured.shape == (env.unwrapped.config.max_episode_steps * 50 + 1, 3)
    model = OutputErrorModel(estimate_com=recording.estimate_com)
    truth = recording.true_theta[None, : model.n_params]
    core = cramer_rao(model, stack_recordings([recording]), truth)
    assert final["crlb_I"] == pytest.approx(core.crlb_I[0], rel=1e-9)
    if recording.estimate_com:
        assert final["crlb_R"] == pytest.approx(core.crlb_R[0], rel=1e-9)
    # The bound only falls as data come in, and is infinite before the data determine theta.
    bounds = np.array([step[-1]["crlb_I"] for step in trace])
    first = np.argmax(np.isfinite(bounds))
    assert first >= 1 and np.all(np.isinf(bounds[:first])) and np.all(np.isfinite(bounds[first:]))
    assert np.all(np.diff(bounds[first:]) <= 1e-12 * bounds[first + 1 :])


def test_a_recorded_episode_gives_the_envs_own_estimate_to_the_batch_estimator():
    from massprops_env.core.engine.recording import stack_recordings
    from massprops_env.core.estimation.lse import EstimatorSpec, estimate_batch
    from massprops_env.core.physics.safer import moment_about_com

    _, trace = _recorded_episode(INERTIA_ENV_ID, "triple", seed=5)
    final = trace[-1][-1]
    data = stack_recordings([final["recording"]])
    moment = moment_about_com(data.moment_origin, data.force, data.com[:, None, :])
    batch = estimate_batch(EstimatorSpec(), data.dt, data.measured, moment)
    np.testing.assert_allclose(batch.theta[0], final["estimate"], rtol=1e-9)
    assert "recording" not in trace[-2][-1]  # only the episode's last step carries it


def test_information_reward_return_is_a_function_of_the_final_bound():
    env = gym.make(INERTIA_ENV_ID, reward_mode="crlb", error_weight=1.3, propellant_cost=0.01)
    config = env.unwrapped.config
    trace = _rollout(env, scripted_policy("triple", config), seed=2)
    final = trace[-1][-1]
    expected = 1.3 * (np.log10(config.error_cap_percent) - np.log10(final["crlb_I"]))
    expected -= 0.01 * final["jet_seconds_used"]
    assert sum(step[1] for step in trace) == pytest.approx(expected, rel=1e-9)
    # The LSE is still run and reported.
    assert 0 < final["eps_I"] < 5


def test_information_reward_in_the_full_env_is_the_mean_over_groups():
    env = gym.make(FULL_ENV_ID, reward_mode="crlb")
    trace = _rollout(env, scripted_policy("thrusting", env.unwrapped.config), seed=1)
    final = trace[-1][-1]
    cap = np.log10(env.unwrapped.config.error_cap_percent)
    expected = cap - 0.5 * (np.log10(final["crlb_I"]) + np.log10(final["crlb_R"]))
    penalty = env.unwrapped.config.rate_limit_penalty if final["rate_limit_exceeded"] else 0.0
    assert sum(step[1] for step in trace) == pytest.approx(expected - penalty, rel=1e-9)


def test_default_env_reports_no_bound_and_records_nothing():
    trace = _rollout(gym.make(INERTIA_ENV_ID), seed=0)
    assert all("crlb_I" not in step[-1] and "recording" not in step[-1] for step in trace)


def test_tracking_the_information_leaves_the_episode_as_it_was():
    """Same seed, with and without the bound: the same actions give the same estimates to
    rounding (the tracked rates come from the sensitivity RK4 with fused multiply-adds)."""
    plain = _rollout(
        gym.make(INERTIA_ENV_ID),
        scripted_policy("triple", gym.make(INERTIA_ENV_ID).unwrapped.config),
        seed=4,
    )
    tracked_env = gym.make(INERTIA_ENV_ID, track_information=True)
    tracked = _rollout(tracked_env, scripted_policy("triple", tracked_env.unwrapped.config), seed=4)
    for a, b in zip(plain, tracked, strict=True):
        np.testing.assert_allclose(a[0], b[0], rtol=1e-6, atol=1e-7)  # float32 observations
        np.testing.assert_allclose(a[-1]["estimate"], b[-1]["estimate"], rtol=1e-9)
        assert a[1] == pytest.approx(b[1], rel=1e-9, abs=1e-9)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"reward_mode": "bound"}, "reward_mode='bound'"),
        ({"track_information": "yes"}, "track_information='yes'"),
        ({"record_episode": 1}, "record_episode=1"),
    ],
)
def test_invalid_information_kwargs_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        gym.make(INERTIA_ENV_ID, **kwargs)


# ---------------------------------------------------------------- the crew population, the shield

EXAMPLE_PLANTS = "configs/plants/example.yaml"


def test_population_plants_are_the_populations_draws_from_the_seed():
    from massprops_env.core.world.population import CrewPopulation

    env = gym.make(INERTIA_ENV_ID, plant="population")
    for seed in (3, 4):
        env.reset(seed=seed)
        inertia, com = CrewPopulation().sample_arrays(np.random.default_rng(seed))
        np.testing.assert_array_equal(env.unwrapped.true_plant.inertia, inertia)
        np.testing.assert_array_equal(env.unwrapped.true_plant.com, com)
    wide = gym.make(INERTIA_ENV_ID, plant="population", population_spread=1.5)
    wide.reset(seed=4)
    inertia, _ = CrewPopulation().widened(1.5).sample_arrays(np.random.default_rng(4))
    np.testing.assert_array_equal(wide.unwrapped.true_plant.inertia, inertia)
    assert not np.array_equal(inertia, env.unwrapped.true_plant.inertia)
    # A reset may ask for the population in an env configured otherwise.
    plain = gym.make(INERTIA_ENV_ID)
    plain.reset(seed=4, options={"plant": "population"})
    np.testing.assert_array_equal(
        plain.unwrapped.true_plant.inertia, env.unwrapped.true_plant.inertia
    )


def test_a_plant_file_flies_each_of_its_plants():
    from massprops_env.plant_files import load_plants

    plants = load_plants(EXAMPLE_PLANTS)
    env = gym.make(INERTIA_ENV_ID, plant=EXAMPLE_PLANTS)
    flown = set()
    for seed in range(20):
        env.reset(seed=seed)
        inertia = env.unwrapped.true_plant.inertia
        matches = [i for i, p in enumerate(plants) if np.array_equal(p.inertia, inertia)]
        assert len(matches) == 1
        flown.add(matches[0])
    assert flown == {0, 1, 2}


def _spin_until_masked(env, action=1):
    """Fire ``action`` until the shield masks it; the observation then."""
    obs, info = env.reset(seed=0)
    for _ in range(60):
        if not info["action_mask"][action]:
            return obs, info
        obs, _, _, _, info = env.step(action)
    raise AssertionError("the shield never masked the command")


def test_a_masked_action_is_flown_as_a_coast_and_says_so():
    kwargs = {"plant": "population", "rate_shield": True, "jet_budget": 200.0}
    sent, coasted = gym.make(INERTIA_ENV_ID, **kwargs), gym.make(INERTIA_ENV_ID, **kwargs)
    _spin_until_masked(sent)
    _spin_until_masked(coasted)
    assert not sent.unwrapped.engine.shield_masks()[0, 1]  # the shield's own mask, not the budget
    a, b = sent.step(1), coasted.step(0)
    assert a[4]["shielded"] and not b[4]["shielded"]
    assert a[4]["jets_fired"] == 0 and not a[4]["firing_refused"]
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1] and a[4]["eps_I"] == b[4]["eps_I"]


def test_the_shield_changes_nothing_when_it_masks_nothing():
    """The triple spin-up on Table 2 under the population's shield: nothing masked (the
    energy certificate lets all 30 jet-seconds through), so the episode is the unshielded
    one bit for bit."""
    shielded = gym.make(INERTIA_ENV_ID, plant="population", rate_shield=True)
    plain = gym.make(INERTIA_ENV_ID, plant="population")
    policy = scripted_policy("triple", shielded.unwrapped.config)
    options = {"plant": "nominal"}
    a = _rollout(shielded, policy, seed=2, options=options)
    b = _rollout(plain, policy, seed=2, options=options)
    assert len(a) == len(b) == 61
    assert not any(step[4].get("shielded", False) for step in a)
    for x, y in zip(a, b, strict=True):
        assert _same(x[:4], y[:4]) and x[4]["eps_I"] == y[4]["eps_I"]
    assert "shielded" not in b[-1][4]  # and the unshielded env says nothing of a shield


def test_the_triple_spin_up_is_shielded_on_the_smallest_crew_member():
    from massprops_env.core.world.plants import crew_population

    smallest = dict(crew_population().extreme_plants())["smallest-moment"]
    runs = {}
    for shield in (False, True):
        env = gym.make(INERTIA_ENV_ID, plant="population", rate_shield=shield)
        trace = _rollout(
            env,
            scripted_policy("triple", env.unwrapped.config),
            seed=0,
            options={"plant": smallest},
        )
        runs[shield] = trace
    last = runs[True][-1][4]
    coasted = sum(step[4]["shielded"] for step in runs[True])
    assert 0 < coasted < 30 and last["jet_seconds_used"] == 30 - 2 * coasted
    assert last["peak_rate_deg_s"] < runs[False][-1][4]["peak_rate_deg_s"]
    assert not last["rate_limit_exceeded"] and runs[True][-1][3]  # ran its time out


def test_bad_shield_input_is_named(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("plants:\n  - name: light\n    inertia: [[1, 0, 0], [0, 2, 0], [0, 0, -3]]\n"
                   "    com: [0, 0, 0]\n")  # fmt: skip
    with pytest.raises(ValueError, match=r"plant=.*plant 0 \('light'\).*positive definite"):
        gym.make(INERTIA_ENV_ID, plant=str(bad), rate_shield=True)
    with pytest.raises(ValueError, match=r"population_spread=0\.5: must be at least 1"):
        gym.make(INERTIA_ENV_ID, plant="population", population_spread=0.5)
    with pytest.raises(ValueError, match=r"population_spread=9\.0: the widened crew population"):
        gym.make(INERTIA_ENV_ID, plant="population", population_spread=9.0)
    with pytest.raises(ValueError, match="rate_shield=1: must be true or false"):
        gym.make(INERTIA_ENV_ID, rate_shield=1)
    # Torques that alone would pass the limit within the episode leave nothing to guarantee.
    with pytest.raises(ValueError, match="disturbance torques"):
        gym.make(INERTIA_ENV_ID, rate_shield=True, aero_torque_nm=1.0)
    # A reset plant the shield does not cover: the population's smallest member is lighter
    # than the randomized plants the shield was built for.
    from massprops_env.core.world.plants import crew_population

    smallest = dict(crew_population().extreme_plants())["smallest-moment"]
    env = gym.make(INERTIA_ENV_ID, rate_shield=True)
    with pytest.raises(ValueError, match="outside the rate shield's plants"):
        env.reset(seed=0, options={"plant": smallest})
    with pytest.raises(ValueError, match="'population' is outside"):
        env.reset(seed=0, options={"plant": "population"})
    env.reset(seed=0, options={"plant": "nominal"})  # Table 2 is inside


def test_a_shielded_env_pickles_with_its_shield():
    env = gym.make(INERTIA_ENV_ID, plant="population", rate_shield=True, jet_budget=200.0)
    env.reset(seed=6)
    for _ in range(10):
        env.step(1)  # spin up to where the shield masks
    twin = pickle.loads(pickle.dumps(env))
    from massprops_env.core.world.plants import crew_population

    assert twin.unwrapped.engine.shield.envelope.lambda_min == crew_population().lambda_min
    env.action_space.seed(1)
    for _ in range(30):
        action = env.action_space.sample()
        assert _same(env.step(action), twin.step(action))
