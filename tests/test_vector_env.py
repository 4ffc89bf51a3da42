"""The native vector env against N single envs (its SB3 adapter: tests/test_sb3.py)."""

import dataclasses

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import data_equivalence
from gymnasium.vector import AutoresetMode

import massprops_env  # noqa: F401
from massprops_env.config import FULL_ENV_ID, INERTIA_ENV_ID
from massprops_env.vector_env import SaferVectorEnv

IDS = [INERTIA_ENV_ID, FULL_ENV_ID]


MODES = [AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP]
FLIGHT_ERRORS = {
    "thrust_error": 0.05, "jet_misalignment_deg": 1.0, "gyro_bias_range_deg_s": 0.05,
    "gyro_scale_error": 0.01, "gyro_misalignment_deg": 0.5, "gyro_quantization_deg_s": 0.025,
    "gravity_gradient_torque_nm": 7.6e-5, "aero_torque_nm": 7.0e-4, "solar_torque_nm": 5e-6,
}  # fmt: skip


def _pair(env_id, n, mode=AutoresetMode.SAME_STEP, **kwargs):
    native = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        autoreset_mode=mode,
        **kwargs,
    )
    reference = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": mode},
        **kwargs,
    )
    return native, reference


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize(
    "kwargs",
    [
        {},
        {"action_mode": "multidiscrete", "observe_estimator": True},
        {"estimator": "bias_compensated", "jet_budget": 12.0},
        {"track_information": True, "record_episode": True, **FLIGHT_ERRORS},
        {
            "plant": "population",
            "rate_shield": True,
            "jet_budget": 200.0,
            "rate_limit_deg_s": 20.0,
            "action_mode": "multidiscrete",
            **FLIGHT_ERRORS,
        },
    ],
    ids=[
        "default",
        "multidiscrete",
        "bias_compensated",
        "information_recorded_flight",
        "shielded_population_flight",
    ],
)
def test_native_vector_env_equals_n_single_envs_through_autoresets(mode, env_id, kwargs):
    n = 20  # above the parallel threshold, so the multi-threaded kernel is the one compared
    native, reference = _pair(env_id, n, mode, **kwargs)
    assert isinstance(native.unwrapped, SaferVectorEnv)
    _assert_same_steps(native, reference, seed=42, steps=140)  # two autoresets of every env


def test_the_default_autoreset_mode_is_gymnasiums_and_its_vector_wrappers_compose():
    """NEXT_STEP by default, as Gymnasium's own vector envs: its stateful vector wrappers
    (which refuse SAME_STEP) stack on the native env and see whole episodes."""
    from gymnasium.wrappers.vector import NormalizeObservation, RecordEpisodeStatistics

    env = gym.make_vec(INERTIA_ENV_ID, num_envs=4, vectorization_mode="vector_entry_point")
    assert env.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    wrapped = RecordEpisodeStatistics(NormalizeObservation(env))
    obs, _ = wrapped.reset(seed=3)
    wrapped.action_space.seed(3)
    lengths = []
    for _ in range(130):
        obs, _, _, _, info = wrapped.step(wrapped.action_space.sample())
        assert np.all(np.isfinite(obs))
        if "episode" in info:
            lengths += info["episode"]["l"][info["_episode"]].tolist()
    assert len(lengths) >= 4 and set(lengths) <= set(range(1, 61))
    assert 60 in lengths  # full episodes (truncated at 60 s) are recorded whole


def _plain(value):
    """``value`` with every recording (and its drawn errors) as a dict of its fields, so that
    `data_equivalence` compares their arrays, not the objects' identities."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, tuple):
        return tuple(_plain(v) for v in value)
    if isinstance(value, np.ndarray) and value.dtype == object:
        return [_plain(v) for v in value]
    return value


def _assert_same_steps(native, reference, seed: int, steps: int) -> None:
    """Same reset and, under the same random actions, the same steps (recordings included,
    field by field); every env ends at least twice on the way."""
    assert data_equivalence(native.reset(seed=seed), reference.reset(seed=seed))
    native.action_space.seed(seed)
    ended = 0
    for _ in range(steps):
        actions = native.action_space.sample()
        a, b = native.step(actions), reference.step(actions)
        assert data_equivalence(_plain(a), _plain(b), exact=True)
        ended += int(np.sum(a[2] | a[3]))
    assert ended >= 2 * native.num_envs


@pytest.mark.parametrize("env_id", IDS)
def test_next_step_autoreset_equals_gymnasiums_sync_vector_env(env_id):
    """RLlib's convention: the ending step shows the last observation, the next step the
    reset one (reward 0, action ignored); the episodes are those of N single envs."""
    n = 20
    native = gym.make_vec(
        env_id, num_envs=n, vectorization_mode="vector_entry_point", autoreset_mode="NextStep"
    )
    reference = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="sync",
        vector_kwargs={"autoreset_mode": AutoresetMode.NEXT_STEP},
    )
    assert native.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    _assert_same_steps(native, reference, seed=7, steps=150)  # reset steps in between


def test_next_step_autoreset_draws_the_same_episodes_as_same_step():
    n = 3
    same = SaferVectorEnv(
        num_envs=n, episode_duration=4.0, record_episode=True, autoreset_mode="SameStep"
    )
    following = SaferVectorEnv(num_envs=n, episode_duration=4.0, record_episode=True)
    same.reset(seed=5)
    following.reset(seed=5)
    actions = np.array([1, 5, 9])
    for _ in range(4):
        ended_same = same.step(actions)
        ended_following = following.step(actions)
    assert ended_same[3].all() and ended_following[3].all()
    np.testing.assert_array_equal(ended_following[0], ended_same[4]["final_obs"].tolist())
    for i in range(n):
        np.testing.assert_array_equal(
            ended_following[4]["recording"][i].measured,
            ended_same[4]["final_info"]["recording"][i].measured,
        )
    obs, reward, terminated, truncated, _ = following.step(np.array([12, 12, 12]))
    np.testing.assert_array_equal(obs, ended_same[0])  # the new episodes' first observation
    assert not reward.any() and not terminated.any() and not truncated.any()
    np.testing.assert_array_equal(following.step(actions)[0], same.step(actions)[0])
    with pytest.raises(ValueError, match=r"autoreset_mode='Partial'.*'SameStep', 'NextStep'"):
        SaferVectorEnv(num_envs=2, autoreset_mode="Partial")


def test_rate_limit_terminations_autoreset_like_single_envs():
    n = 4
    native, reference = _pair(INERTIA_ENV_ID, n, jet_budget=200.0, rate_limit_deg_s=15.0)
    native.reset(seed=0)
    reference.reset(seed=0)
    terminated = 0
    for t in range(40):
        actions = np.full(n, 1 if t % 20 < 15 else 0)
        a, b = native.step(actions), reference.step(actions)
        assert data_equivalence(a, b, exact=True)
        terminated += int(a[2].sum())
    assert terminated >= n


def test_vector_env_checks_its_arguments():
    env = SaferVectorEnv(num_envs=3)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(3, dtype=int))
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape \\(3,\\)"):
        env.step(np.zeros(4, dtype=int))
    with pytest.raises(ValueError, match="envs \\[1\\]"):
        env.step(np.array([0, 13, 2]))
    with pytest.raises(ValueError, match="num_envs"):
        SaferVectorEnv(num_envs=0)
    with pytest.raises(ValueError, match="unknown env kwarg"):
        SaferVectorEnv(num_envs=2, budget=3)
    with pytest.raises(ValueError, match="reset needs 3 seeds"):
        env.reset(seed=[1, 2])


@pytest.mark.parametrize("env_id", IDS)
def test_vector_env_with_the_information_equals_single_envs(env_id):
    n = 20
    kwargs = {"reward_mode": "crlb"}
    native, reference = _pair(env_id, n, **kwargs)
    assert data_equivalence(native.reset(seed=7), reference.reset(seed=7))
    native.action_space.seed(2)
    for _ in range(70):
        actions = native.action_space.sample()
        assert data_equivalence(native.step(actions), reference.step(actions), exact=True)


def test_vector_env_hands_over_the_recordings_of_finished_episodes():
    n = 3
    native, reference = _pair(INERTIA_ENV_ID, n, record_episode=True, episode_duration=5.0)
    native.reset(seed=11)
    reference.reset(seed=11)
    for t in range(5):
        actions = np.array([1, 3, 0]) if t < 2 else np.zeros(n, dtype=int)
        a, b = native.step(actions), reference.step(actions)
    assert a[3].all()
    mine, theirs = a[4]["final_info"]["recording"], b[4]["final_info"]["recording"]
    for i in range(n):
        np.testing.assert_array_equal(mine[i].measured, theirs[i].measured)
        np.testing.assert_array_equal(mine[i].moment_origin, theirs[i].moment_origin)
        assert mine[i].measured.shape == (5 * 50 + 1, 3)


def test_info_keys_builds_only_the_info_asked_for_and_steps_the_same():
    """Training asks for no info (info_keys=()): the same observations, rewards and ends,
    the final observations still there, and no info arrays built; a subset builds that."""
    full = SaferVectorEnv(num_envs=4, episode_duration=5.0, autoreset_mode="SameStep")
    bare = SaferVectorEnv(num_envs=4, episode_duration=5.0, autoreset_mode="SameStep", info_keys=())
    some = SaferVectorEnv(num_envs=4, episode_duration=5.0, info_keys=("eps_I",))
    for env in (full, bare, some):
        env.reset(seed=9)
    actions = np.array([1, 3, 8, 12])
    for _ in range(5):
        a, b = full.step(actions), bare.step(actions)
        for x, y in zip(a[:4], b[:4], strict=True):
            np.testing.assert_array_equal(x, y)
    assert b[3].all() and not {k for k in b[4] if not k.endswith("final_obs")} - {
        "final_info",
        "_final_info",
    }
    np.testing.assert_array_equal(np.stack(b[4]["final_obs"]), np.stack(a[4]["final_obs"]))
    info = some.step(actions)[4]
    assert set(info) == {"eps_I", "_eps_I"}
    with pytest.raises(ValueError, match="info_keys='eps_I'"):
        SaferVectorEnv(num_envs=2, info_keys="eps_I")


# ---------------------------------------------------------------- the crew population, the shield


def _extreme_plants():
    from massprops_env.core.world.plants import crew_population

    return [plant for _, plant in crew_population().extreme_plants()]


def test_two_thousand_random_action_episodes_on_the_extreme_plants_never_pass_the_limit():
    """The shield's guarantee through the env: the population's 33 extreme members (its
    corners and its smallest principal moment), flight jet errors and disturbance torques,
    uniformly random actions (the shield coasts the masked ones), 120 jet-seconds."""
    extremes = _extreme_plants()
    n = 2000
    plants = [extremes[i % len(extremes)] for i in range(n)]
    world = {
        "thrust_error": 0.03,
        "jet_misalignment_deg": 1.0,
        "aero_torque_nm": 7e-4,
        "gravity_gradient_torque_nm": 7.6e-5,
    }
    outcome = {}
    for shield in (True, False):
        env = SaferVectorEnv(
            num_envs=n,
            plant="population",
            rate_shield=shield,
            jet_budget=120.0,
            autoreset_mode="SameStep",
            **world,
        )
        env.reset(seed=0, options={"plant": plants})
        env.action_space.seed(0)
        violated, peak, shielded = np.zeros(n, dtype=bool), np.zeros(n), 0
        for _ in range(env.config.max_episode_steps):  # one episode per env
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            last = info["final_info"] if (terminated | truncated).any() else info
            ended = terminated | truncated
            violated |= terminated
            peak = np.maximum(
                peak, np.where(ended, last["peak_rate_deg_s"], info["peak_rate_deg_s"])
            )
            shielded += int(
                np.sum(np.where(ended, last.get("shielded", 0), info.get("shielded", 0)))
            )
        outcome[shield] = violated.sum(), peak.max(), shielded
    violations, peak, shielded = outcome[True]
    assert violations == 0 and peak <= 60.0
    assert peak > 0.9 * 60.0 and shielded > 0  # the shield worked near the limit
    assert outcome[False][0] > 0  # the same actions without it pass the limit


def test_a_reset_list_gives_every_env_its_own_plant_and_is_checked():
    extremes = _extreme_plants()[:3]
    env = SaferVectorEnv(num_envs=3, plant="population")
    env.reset(seed=4, options={"plant": extremes})
    for i, plant in enumerate(extremes):
        np.testing.assert_array_equal(env.engine.inertia[i], plant.inertia)
        np.testing.assert_array_equal(env.engine.com[i], plant.com)
    # The gyro noise is still each env's own: env 0 alone, seeded the same, flies the same.
    single = SaferVectorEnv(num_envs=1, plant="population")
    single.reset(seed=4, options={"plant": [extremes[0]]})
    np.testing.assert_array_equal(single.engine.noise[0], env.engine.noise[0])
    with pytest.raises(ValueError, match=r"one per env \(3\), got 2"):
        env.reset(options={"plant": extremes[:2]})
    with pytest.raises(ValueError, match="entry 1 must be a MassProperties"):
        env.reset(options={"plant": [extremes[0], "nominal", extremes[2]]})
    with pytest.raises(ValueError, match="plant='crew'"):
        env.reset(options={"plant": "crew"})
