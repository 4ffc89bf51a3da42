"""The oracle: each plant's own open-loop timeline, warm-started from the population plan."""

import dataclasses

import numpy as np
import pytest

from agents.baselines import BASELINES, make_baseline
from agents.openloop import evaluate_sequences, optimize_openloop, resolve_env_kwargs
from agents.oracle import (
    ORACLE_NAMES,
    ORACLE_SEED_BASE,
    OraclePolicy,
    OracleSettings,
    noise_seeds,
)
from agents.rollout import rollout
from massprops_env.config import INERTIA_ENV_ID
from massprops_env.core.physics.params import MassProperties
from massprops_env.vector_env import SaferVectorEnv

HELD_OUT = 100_000
TINY = OracleSettings(population=6, generations=2, elite=2, draws=2)
PLAN = {"n_plants": 3, "population": 8, "generations": 2, "elite": 2, "seed": 1}


def _env(n, **overrides):
    kwargs = resolve_env_kwargs(INERTIA_ENV_ID, overrides)
    return SaferVectorEnv(num_envs=n, autoreset_mode="SameStep", **kwargs)


def _plants(n, seed=HELD_OUT):
    """The true plants of ``n`` envs reset with ``seed`` (env i: seed + i)."""
    env = _env(n)
    env.reset(seed=seed)
    return [
        MassProperties(env.engine.inertia[i].copy(), env.engine.com[i].copy()) for i in range(n)
    ]


def _own_scores(oracle, timelines, plants, **env_kwargs):
    """Each timeline (N, T) flown on its plant with the oracle's draws: the median score."""
    seeds = oracle.noise_seeds
    n, k = seeds.shape
    env = _env(n * k, **env_kwargs)
    scores = evaluate_sequences(
        env,
        seeds.ravel(),
        np.repeat(timelines, k, axis=0),
        oracle.settings.rate_margin,
        oracle.objective,
        plants=[p for p in plants for _ in range(k)],
    )
    return np.median(scores.reshape(n, k), axis=1)


@pytest.fixture(scope="module")
def warm_plan():
    return optimize_openloop(INERTIA_ENV_ID, {}, **PLAN)


@pytest.fixture(scope="module")
def evaluated(warm_plan):
    """An oracle reset on 4 held-out envs, and the envs."""
    oracle = OraclePolicy(INERTIA_ENV_ID, {}, settings=TINY, plan=warm_plan)
    env = _env(4)
    env.reset(seed=HELD_OUT)
    oracle.reset(env)
    return oracle, env


def test_the_oracle_scores_no_worse_than_the_population_plan_on_every_plant(evaluated, warm_plan):
    oracle, env = evaluated
    plants = _plants(4)
    own = _own_scores(oracle, oracle.plans, plants)
    warm = _own_scores(oracle, np.repeat(warm_plan.actions[None], 4, axis=0), plants)
    np.testing.assert_array_equal(own, oracle.scores)
    np.testing.assert_array_equal(warm, oracle.warm_scores)
    assert (own <= warm).all()
    assert (own < warm).any()  # the search found something on some plant
    assert oracle.plans.shape == (4, env.config.max_episode_steps)


def test_a_plants_timeline_is_better_on_it_than_another_plants(warm_plan):
    """A heavy and a light plant under a 20 deg/s limit: the heavy plant's timeline fires
    what the light one cannot take. The Cramér–Rao bound does not depend on the noise, so
    the comparison is exact."""
    base = _plants(1)[0]
    heavy = MassProperties(1.6 * base.inertia, base.com)
    light = MassProperties(0.6 * base.inertia, base.com)
    kwargs = {"rate_limit_deg_s": 20.0, "jet_budget": 60.0}
    plan = optimize_openloop(INERTIA_ENV_ID, kwargs, objective="crlb", **PLAN)
    settings = OracleSettings(population=8, generations=3, elite=2, draws=1)
    oracle = OraclePolicy(INERTIA_ENV_ID, kwargs, objective="crlb", settings=settings, plan=plan)
    plans = oracle.optimize([heavy, light])
    track = {**kwargs, "track_information": True}
    own = _own_scores(oracle, plans, [heavy, light], **track)
    swapped = _own_scores(oracle, plans[::-1], [heavy, light], **track)
    np.testing.assert_array_equal(own, oracle.scores)
    assert (own < swapped).all()


def test_reset_reads_each_envs_true_plant(warm_plan):
    plants = [_plants(3)[2], _plants(1)[0]]
    env = _env(2)
    env.reset(seed=HELD_OUT, options={"plant": plants})
    oracle = OraclePolicy(INERTIA_ENV_ID, {}, settings=TINY, plan=warm_plan)
    oracle.reset(env)
    again = OraclePolicy(INERTIA_ENV_ID, {}, settings=TINY, plan=warm_plan)
    np.testing.assert_array_equal(again.optimize(plants), oracle.plans)
    other = OraclePolicy(INERTIA_ENV_ID, {}, settings=TINY, plan=warm_plan)
    assert not np.array_equal(other.optimize(plants[::-1]), oracle.plans)


def test_the_noise_draws_are_disjoint_from_the_evaluation_seeds(evaluated):
    oracle, env = evaluated
    used = set(oracle.noise_seeds.ravel().tolist())
    assert len(used) == oracle.noise_seeds.size == 4 * TINY.draws
    assert not used & set(range(HELD_OUT, HELD_OUT + env.num_envs))
    for start, count in ((HELD_OUT, 200), (500_000, 64), (900_000, 16)):  # eval, val, train
        assert not used & set(range(start, start + count))
    assert min(used) == ORACLE_SEED_BASE and max(used) < 2**32  # below the training envs'
    np.testing.assert_array_equal(
        noise_seeds(2, 3), [[3_000_000, 3_000_001, 3_000_002], [3_000_003, 3_000_004, 3_000_005]]
    )


def test_the_same_plants_give_the_same_timelines_however_many_are_optimized(evaluated, warm_plan):
    oracle, _ = evaluated
    again = OraclePolicy(INERTIA_ENV_ID, {}, settings=TINY, plan=warm_plan)
    np.testing.assert_array_equal(again.optimize(_plants(4)), oracle.plans)
    fewer = OraclePolicy(INERTIA_ENV_ID, {}, settings=TINY, plan=warm_plan)
    np.testing.assert_array_equal(fewer.optimize(_plants(2)), oracle.plans[:2])
    chunks = dataclasses.replace(TINY, max_envs=20)  # one plant per env
    chunked = OraclePolicy(INERTIA_ENV_ID, {}, settings=chunks, plan=warm_plan)
    np.testing.assert_array_equal(chunked.optimize(_plants(4)), oracle.plans)


def test_act_replays_each_envs_own_timeline(evaluated):
    oracle, _ = evaluated
    env = _env(4)
    obs, _ = env.reset(seed=HELD_OUT)
    oracle.reset(env)
    for t in range(env.config.max_episode_steps):
        actions = oracle.act(obs, env)
        np.testing.assert_array_equal(actions, oracle.plans[:, t])
        obs, *_ = env.step(actions)


def test_the_shielded_oracle_flies_population_plants_within_the_limit():
    kwargs = {
        "plant": "population",
        "rate_shield": True,
        "rate_limit_deg_s": 20.0,
        "jet_budget": 120.0,
    }
    oracle = make_baseline(
        "oracle_crlb",
        INERTIA_ENV_ID,
        kwargs,
        population=4,
        generations=2,
        elite=2,
        plan_options=PLAN,
    )
    results = rollout(oracle, _env(3, **kwargs), seed=HELD_OUT)
    assert not results.rate_violation.any() and results.peak_rate_deg_s.max() <= 20.0
    assert (oracle.scores <= oracle.warm_scores).all()


def test_the_full_env_with_multidiscrete_actions():
    from massprops_env.config import FULL_ENV_ID

    kwargs = {"action_mode": "multidiscrete"}
    oracle = make_baseline(
        "oracle",
        FULL_ENV_ID,
        kwargs,
        population=4,
        generations=1,
        elite=2,
        draws=2,
        plan_options=PLAN,
    )
    env = SaferVectorEnv(
        num_envs=2, autoreset_mode="SameStep", **resolve_env_kwargs(FULL_ENV_ID, kwargs)
    )
    results = rollout(oracle, env, seed=HELD_OUT)
    assert oracle.plans.shape == (2, env.config.max_episode_steps, 6)
    assert (oracle.scores <= oracle.warm_scores).all() and results.eps_R is not None


def test_the_oracles_are_baselines_by_name(warm_plan, tmp_path):
    from agents.evaluate import ORACLES

    assert set(ORACLE_NAMES.values()) == set(ORACLES) and set(ORACLES) <= set(BASELINES)
    path = tmp_path / "plan.json"
    warm_plan.save(path)
    oracle = make_baseline("oracle", INERTIA_ENV_ID, {}, plan_path=path, draws=3)
    assert oracle.name == "oracle" and oracle.objective == "lse"
    assert oracle.settings.draws == 3 and oracle.settings.population == OracleSettings().population
    np.testing.assert_array_equal(oracle.plan.actions, warm_plan.actions)
    bound = make_baseline("oracle_posterior", INERTIA_ENV_ID, {}, plan_options=PLAN, generations=1)
    assert bound.name == "oracle_posterior" and bound.plan.settings["objective"] == "posterior"
    assert bound.settings.draws == 1  # the bounds do not depend on the noise


@pytest.fixture
def no_optimizing(monkeypatch):
    """Fail loudly if the population plan is optimized: bad input must be named first."""

    def refuse(*args, **kwargs):
        raise AssertionError("optimized before naming the bad input")

    monkeypatch.setattr("agents.oracle.optimize_openloop", refuse)


@pytest.mark.parametrize(
    ("name", "env_kwargs", "options", "match"),
    [
        ("oracle", {"thrust_error": 0.02}, {}, "thrust_error=0.02.*drawn per episode"),
        ("oracle", {"aero_torque_nm": 7e-4}, {}, "aero_torque_nm"),
        ("oracle_posterior", {}, {"priors": {"thrust_error": 0.0}}, "priors=.*no calibration"),
        ("oracle_crlb", {}, {"priors": "flight"}, "only the 'posterior' objective"),
        ("oracle", {}, {"draws": 0}, "draws=0: must be a positive integer"),
        ("oracle", {}, {"warm_prob": 1.0}, "warm_prob=1.0"),
        ("oracle", {}, {"elite": 4}, "elite=4 must not exceed population=3"),
        ("oracle", {}, {"rate_margin": 0.0}, "rate_margin"),
        ("oracle", {}, {"seed": -1}, "seed=-1"),
        ("oracle", {}, {"generation": 3}, "unknown oracle options \\['generation'\\]"),
        ("oracle", {}, {"plan_options": {"objective": "crlb"}}, "plan_options \\['objective'\\]"),
        ("oracle_crlb", {}, {"plan_path": "/nowhere.json"}, "nowhere.json' does not exist"),
        ("oracle", {}, {"plan": "plan.json"}, "must be an OpenLoopPlan"),
        ("oracle_best", {}, {}, "unknown baseline 'oracle_best'"),
    ],
)
def test_bad_input_is_named_before_any_work(no_optimizing, name, env_kwargs, options, match):
    with pytest.raises(ValueError, match=match):
        make_baseline(name, INERTIA_ENV_ID, env_kwargs, **options)


def test_a_plan_for_another_objective_or_episode_is_refused(no_optimizing, warm_plan):
    with pytest.raises(ValueError, match=r"plan: optimized for objective 'lse'.*'crlb'"):
        OraclePolicy(INERTIA_ENV_ID, {}, objective="crlb", plan=warm_plan)
    with pytest.raises(ValueError, match=r"plan: optimized for episode_duration=60.0"):
        OraclePolicy(INERTIA_ENV_ID, {"episode_duration": 30.0}, plan=warm_plan)
    with pytest.raises(ValueError, match="a plan given to the oracle takes none"):
        OraclePolicy(INERTIA_ENV_ID, {}, plan=warm_plan, plan_options={"seed": 2})
    quantized = OraclePolicy(INERTIA_ENV_ID, {"gyro_quantization_deg_s": 0.01}, plan=warm_plan)
    assert quantized.name == "oracle"  # the same rounding every episode: a world it can fly
    oracle = OraclePolicy(INERTIA_ENV_ID, {}, settings=TINY, plan=warm_plan)
    with pytest.raises(ValueError, match=r"built for rate_limit_deg_s=60.0, the env has 30.0"):
        oracle.reset(_env(2, rate_limit_deg_s=30.0))
