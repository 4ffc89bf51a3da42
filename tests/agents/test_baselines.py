"""Baselines: the open-loop CEM plan and the greedy information planner."""

import json

import numpy as np
import pytest

from agents.baselines import (
    BASELINES,
    GreedyPolicy,
    OpenLoopPlan,
    OpenLoopPolicy,
    final_scores,
    make_baseline,
    optimize_openloop,
    resolve_env_kwargs,
)
from agents.rollout import CoastPolicy, RandomPolicy, rollout
from massprops_env.config import FULL_ENV_ID, INERTIA_ENV_ID, EnvConfig
from massprops_env.vector_env import SaferVectorEnv

HELD_OUT = 100_000
TINY = {"n_plants": 4, "population": 16, "generations": 4, "elite": 4}


def _env(env_id, n, **overrides):
    return SaferVectorEnv(
        num_envs=n, autoreset_mode="SameStep", **resolve_env_kwargs(env_id, overrides)
    )


@pytest.fixture(scope="module")
def tiny_plan():
    return optimize_openloop(INERTIA_ENV_ID, {}, seed=3, **TINY)


def _run_checking_masks(policy, env, seed):
    """One episode per env; asserts every chosen action is allowed by the env's mask."""
    obs, _ = env.reset(seed=seed)
    policy.reset(env)
    actions_taken = []
    for _ in range(env.config.max_episode_steps):
        mask = env.action_masks()
        actions = np.asarray(policy.act(obs, env))
        assert mask[np.arange(env.num_envs), actions].all()
        actions_taken.append(actions)
        obs, _, terminated, _, info = env.step(actions)
        assert not terminated.any()
        assert not info["firing_refused"].any()
    return np.array(actions_taken), info


# ------------------------------------------------------------------ open loop


def test_openloop_same_seed_same_plan_other_seed_other_plan(tiny_plan):
    again = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, **TINY)
    np.testing.assert_array_equal(again.actions, tiny_plan.actions)
    assert again.objective == tiny_plan.objective
    other = optimize_openloop(INERTIA_ENV_ID, {}, seed=4, **TINY)
    assert not np.array_equal(other.actions, tiny_plan.actions)


def test_openloop_plan_records_what_it_was_optimized_for(tiny_plan):
    assert tiny_plan.actions.shape == (60,)
    assert tiny_plan.plant_seeds == (900_000, 900_001, 900_002, 900_003)
    assert len(tiny_plan.history) == TINY["generations"]
    assert list(tiny_plan.history) == sorted(tiny_plan.history, reverse=True)  # elite kept
    assert tiny_plan.objective == tiny_plan.history[-1]
    assert tiny_plan.env_kwargs["jet_budget"] == 30.0


def test_openloop_replay_respects_budget_and_beats_coast_and_random(tiny_plan):
    env = _env(INERTIA_ENV_ID, 8)
    plan = rollout(OpenLoopPolicy(tiny_plan), env, seed=HELD_OUT)
    coast = rollout(CoastPolicy(), env, seed=HELD_OUT)
    random = rollout(RandomPolicy(0), env, seed=HELD_OUT)
    assert (plan.jet_seconds <= 30.0).all()
    assert not plan.rate_violation.any()
    assert np.median(plan.eps_I) < np.median(random.eps_I) < np.median(coast.eps_I)


def test_openloop_objective_is_the_median_training_score(tiny_plan):
    env = _env(INERTIA_ENV_ID, 4)
    results = rollout(OpenLoopPolicy(tiny_plan), env, seed=900_000)
    margin = results.peak_rate_deg_s > 0.95 * env.config.rate_limit_deg_s
    scores = final_scores(env.config, results.eps_I, None, results.rate_violation | margin)
    assert np.median(scores) == pytest.approx(tiny_plan.objective, rel=1e-12)


def test_plan_json_round_trip(tiny_plan, tmp_path):
    path = tmp_path / "plan.json"
    tiny_plan.save(path)
    loaded = OpenLoopPlan.load(path)
    np.testing.assert_array_equal(loaded.actions, tiny_plan.actions)
    assert loaded.to_dict() == tiny_plan.to_dict()
    assert json.loads(path.read_text())["env_id"] == INERTIA_ENV_ID


def test_bad_plans_are_rejected(tiny_plan, tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        OpenLoopPlan.load(tmp_path / "missing.json")
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ValueError, match="not valid JSON"):
        OpenLoopPlan.load(tmp_path / "bad.json")
    data = tiny_plan.to_dict()
    with pytest.raises(ValueError, match="shape"):
        OpenLoopPlan.from_dict({**data, "actions": data["actions"][:-1]})
    with pytest.raises(ValueError, match="lie in"):
        OpenLoopPlan.from_dict({**data, "actions": [13] * 60})
    with pytest.raises(ValueError, match="unknown open-loop plan keys"):
        OpenLoopPlan.from_dict({**data, "colour": 1})


def test_openloop_policy_refuses_an_env_of_another_shape(tiny_plan):
    env = _env(INERTIA_ENV_ID, 2, episode_duration=30.0)
    with pytest.raises(ValueError, match="episode_duration"):
        rollout(OpenLoopPolicy(tiny_plan), env, seed=0)


def test_rate_violations_count_as_the_error_cap():
    config = EnvConfig()
    scores = final_scores(config, np.array([0.1, 0.1]), None, np.array([False, True]))
    np.testing.assert_allclose(scores, [-1.0, 2.0])
    full = final_scores(config, np.array([0.1]), np.array([10.0]), np.array([False]))
    np.testing.assert_allclose(full, [0.0])


def test_openloop_invalid_settings():
    with pytest.raises(ValueError, match="elite"):
        optimize_openloop(INERTIA_ENV_ID, {}, population=4, elite=5)
    with pytest.raises(ValueError, match="env_id"):
        optimize_openloop("MassProps/Nope-v0", {})


# ------------------------------------------------------------------ greedy


@pytest.fixture(scope="module")
def greedy_run():
    env = _env(INERTIA_ENV_ID, 4)
    return rollout(GreedyPolicy(), env, seed=HELD_OUT)


def test_greedy_is_deterministic_and_beats_random(greedy_run):
    env = _env(INERTIA_ENV_ID, 4)
    again = rollout(GreedyPolicy(), env, seed=HELD_OUT)
    np.testing.assert_array_equal(again.eps_I, greedy_run.eps_I)
    assert again.trace["fired"] == greedy_run.trace["fired"]
    random = rollout(RandomPolicy(0), env, seed=HELD_OUT)
    assert np.median(greedy_run.eps_I) < np.median(random.eps_I)
    assert (greedy_run.jet_seconds <= 30.0).all()
    assert not greedy_run.rate_violation.any()


def test_greedy_never_picks_a_masked_action_and_stays_in_budget():
    env = _env(INERTIA_ENV_ID, 3, jet_budget=7.0, episode_duration=20.0)
    policy = GreedyPolicy(wait_steps=0)
    actions, info = _run_checking_masks(policy, env, seed=HELD_OUT)
    assert (info["final_info"]["jet_seconds_used"] <= 7.0).all()
    # A 1-jet-second remainder only pays for a single jet: couples (1-6) are then masked.
    assert (actions > 0).any()


def test_greedy_keeps_its_predicted_rates_under_the_margin():
    env = _env(INERTIA_ENV_ID, 2, jet_budget=200.0, rate_limit_deg_s=20.0, episode_duration=20.0)
    result = rollout(GreedyPolicy(wait_steps=0, rate_margin=0.8), env, seed=HELD_OUT)
    assert result.jet_seconds.max() > 0
    assert not result.rate_violation.any()
    assert result.peak_rate_deg_s.max() < 20.0


def test_greedy_invalid_options():
    for kwargs, field in (
        ({"criterion": "a_opt"}, "criterion"),
        ({"lookahead": "forever"}, "lookahead"),
        ({"rate_margin": 1.5}, "rate_margin"),
        ({"wait_steps": -1}, "wait_steps"),
    ):
        with pytest.raises(ValueError, match=field):
            GreedyPolicy(**kwargs)
    env = _env(INERTIA_ENV_ID, 1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="coast_dt"):
        GreedyPolicy(coast_dt=0.03).reset(env)


# ------------------------------------------------------------------ other envs and modes


@pytest.mark.slow
def test_full_env_smoke_both_baselines():
    plan = optimize_openloop(FULL_ENV_ID, {}, n_plants=2, population=4, generations=2, elite=2)
    assert plan.actions.shape == (64,)
    env = _env(FULL_ENV_ID, 3)
    for policy in (OpenLoopPolicy(plan), GreedyPolicy()):
        result = rollout(policy, env, seed=HELD_OUT)
        assert (result.jet_seconds <= 68.0).all()
        assert result.eps_R is not None and np.isfinite(result.eps_R).all()
        if policy.name == "greedy":  # the c.m. is estimated, and well
            assert np.median(result.eps_R) < 5.0
            assert not result.rate_violation.any()


def test_multidiscrete_plans_and_greedy():
    plan = optimize_openloop(
        INERTIA_ENV_ID,
        {"action_mode": "multidiscrete"},
        n_plants=2,
        population=4,
        generations=2,
        elite=2,
    )
    assert plan.actions.shape == (60, 6)
    assert plan.actions.max() <= 2
    env = _env(INERTIA_ENV_ID, 2, action_mode="multidiscrete", episode_duration=20.0)
    env.reset(seed=HELD_OUT)
    greedy = GreedyPolicy(wait_steps=0)
    greedy.reset(env)
    actions = greedy.act(None, env)
    assert actions.shape == (2, 6)
    assert ((actions > 0).sum(axis=1) <= 1).all()  # one elementary command at a time


# ------------------------------------------------------------------ registry


def test_make_baseline(tiny_plan, tmp_path):
    assert isinstance(make_baseline("greedy", INERTIA_ENV_ID, {}), GreedyPolicy)
    path = tmp_path / "plan.json"
    tiny_plan.save(path)
    loaded = make_baseline("openloop", INERTIA_ENV_ID, {}, plan_path=path)
    assert isinstance(loaded, OpenLoopPolicy) and loaded.name == "openloop"
    np.testing.assert_array_equal(loaded.plan.actions, tiny_plan.actions)
    with pytest.raises(ValueError, match="optimized for"):
        make_baseline("openloop", FULL_ENV_ID, {}, plan_path=path)
    with pytest.raises(ValueError, match="episode_duration"):
        make_baseline("openloop", INERTIA_ENV_ID, {"episode_duration": 30.0}, plan_path=path)
    with pytest.raises(ValueError, match="takes none"):
        make_baseline("openloop", INERTIA_ENV_ID, {}, plan_path=path, population=3)


def test_make_baseline_unknown_names():
    with pytest.raises(ValueError, match="known: greedy, openloop, oed, greedy_crlb") as error:
        make_baseline("ppo-ish", INERTIA_ENV_ID, {})
    assert all(name in str(error.value) for name in BASELINES)
    with pytest.raises(ValueError, match="env_id"):
        make_baseline("greedy", "MassProps/Nope-v0", {})
    with pytest.raises(ValueError, match="unknown env kwarg"):
        make_baseline("greedy", INERTIA_ENV_ID, {"budget": 3})


# ------------------------------------------------------------------ for the bound


def test_oed_optimizes_the_bound_where_openloop_optimizes_the_lse_error():
    """The same CEM with the final Cramér–Rao bound as its objective (optimal experiment
    design). With one generation both searches draw the same candidates, so the oed plan's
    bound on the training plants is the lowest of them, at most the LSE plan's."""
    settings = {**TINY, "generations": 1}
    oed = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, objective="crlb", **settings)
    lse = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, **settings)
    assert oed.settings["objective"] == "crlb" and lse.settings["objective"] == "lse"
    env = _env(INERTIA_ENV_ID, 4, track_information=True)
    seeds = list(oed.plant_seeds)

    def bound_score(plan):
        from agents.baselines import evaluate_sequences

        actions = np.repeat(plan.actions[None], 4, axis=0)
        return np.median(evaluate_sequences(env, seeds, actions, 0.95, objective="crlb"))

    assert bound_score(oed) == pytest.approx(oed.objective)
    assert bound_score(oed) <= bound_score(lse)
    policy = make_baseline("oed", INERTIA_ENV_ID, {}, seed=3, **settings)
    assert policy.name == "oed"
    np.testing.assert_array_equal(policy.plan.actions, oed.actions)
    with pytest.raises(ValueError, match="objective='eps'"):
        optimize_openloop(INERTIA_ENV_ID, {}, objective="eps", **TINY)


def test_oed_posterior_optimizes_the_posterior_bound_under_the_calibration_priors():
    """The CEM with the final posterior bound as its objective: in the clean world under
    the flight preset's bounds (the fallback priors), in the flight world under its own.
    With one generation the searches draw the same candidates, so its plan's posterior
    score on the training plants is the lowest of them, at most the Cramér–Rao plan's."""
    from agents.baselines import POSTERIOR_FALLBACK_PRIORS, evaluate_sequences
    from massprops_env.config import error_preset

    settings = {**TINY, "generations": 1}
    posterior = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, objective="posterior", **settings)
    crlb = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, objective="crlb", **settings)
    assert posterior.settings["priors"] == POSTERIOR_FALLBACK_PRIORS == "flight"
    env = _env(INERTIA_ENV_ID, 4, track_information=True, priors="flight")
    seeds = list(posterior.plant_seeds)

    def score(plan):
        actions = np.repeat(plan.actions[None], 4, axis=0)
        return np.median(evaluate_sequences(env, seeds, actions, 0.95, objective="posterior"))

    assert score(posterior) == pytest.approx(posterior.objective)
    assert score(posterior) <= score(crlb)
    assert 0.0 < 10**posterior.objective < 5.0  # percent: near the thrust prior
    policy = make_baseline("oed_posterior", INERTIA_ENV_ID, {}, seed=3, **settings)
    assert policy.name == "oed_posterior"
    np.testing.assert_array_equal(policy.plan.actions, posterior.actions)
    flight = optimize_openloop(
        INERTIA_ENV_ID, error_preset("flight"), seed=3, objective="posterior", **settings
    )
    assert flight.settings["priors"] is None  # the world's own bounds
    with pytest.raises(ValueError, match="only the 'posterior' objective takes priors"):
        optimize_openloop(INERTIA_ENV_ID, {}, objective="crlb", priors="flight", **TINY)
    with pytest.raises(ValueError, match="follows the posterior"):
        evaluate_sequences(
            _env(INERTIA_ENV_ID, 4, track_information=True),
            seeds,
            np.zeros((4, 60), dtype=np.int64),
            objective="posterior",
        )


def test_greedy_crlb_plans_for_the_fisher_information_and_gets_a_lower_bound():
    """The planner scoring the rates' Fisher information ends with a lower bound than the
    one scoring the LSE's regressor, on the same plants, within the budget and the limit."""
    env = _env(INERTIA_ENV_ID, 6, track_information=True)
    bounds = {}
    for name in ("greedy", "greedy_crlb"):
        policy = make_baseline(name, INERTIA_ENV_ID, {})
        _, info = _run_checking_masks(policy, env, seed=HELD_OUT)
        bounds[name] = np.median(info["final_info"]["crlb_I"])
        assert np.all(info["final_info"]["jet_seconds_used"] <= 30.0)
    assert bounds["greedy_crlb"] < bounds["greedy"]
    assert make_baseline("greedy_crlb", INERTIA_ENV_ID, {}).information == "fisher"
    with pytest.raises(ValueError, match="information='kalman'"):
        GreedyPolicy(information="kalman")


def test_greedy_posterior_plans_for_the_posterior_bound_of_the_flight_world():
    """The planner scoring the posterior bound under the flight world's priors ends below
    the Cramér–Rao planner's and the triple spin-up's posterior bound on the same plants,
    within the budget and the limit; it plans the same from the same seed."""
    from agents.rollout import ScriptedPolicy
    from massprops_env.config import error_preset

    flight = error_preset("flight")
    env = _env(INERTIA_ENV_ID, 4, track_information=True, **flight)
    results = {}
    for policy in (
        make_baseline("greedy_posterior", INERTIA_ENV_ID, flight),
        make_baseline("greedy_crlb", INERTIA_ENV_ID, flight),
        ScriptedPolicy("triple"),
    ):
        results[policy.name] = rollout(policy, env, seed=HELD_OUT)
    planned = results["greedy_posterior"]
    assert not planned.rate_violation.any() and planned.jet_seconds.max() <= 30.0
    for other in ("greedy_crlb", "triple"):
        assert np.median(planned.posterior_I) < 0.9 * np.median(results[other].posterior_I)
    again = rollout(make_baseline("greedy_posterior", INERTIA_ENV_ID, flight), env, HELD_OUT)
    np.testing.assert_array_equal(again.posterior_I, planned.posterior_I)
    # In the clean world it plans for the flight preset's priors, or for those it is given.
    clean = rollout(
        make_baseline("greedy_posterior", INERTIA_ENV_ID, {}),
        _env(INERTIA_ENV_ID, 2),
        seed=HELD_OUT,
    )
    assert clean.jet_seconds.min() > 0
    with pytest.raises(ValueError, match="only the posterior planner takes priors"):
        GreedyPolicy(priors="flight")
    with pytest.raises(ValueError, match="priors='clean': unknown error preset"):
        GreedyPolicy(information="posterior", priors="clean")
    with pytest.raises(ValueError, match="nonzero prior"):
        rollout(
            GreedyPolicy(information="posterior", priors="paper"),
            _env(INERTIA_ENV_ID, 1),
            seed=HELD_OUT,
        )


# ------------------------------------------------------------------ the crew population, shielded

SHIELDED_POPULATION = {
    "plant": "population",
    "rate_shield": True,
    "rate_limit_deg_s": 20.0,
    "jet_budget": 120.0,
}
"""A 20 deg/s limit: the shield coasts many commands on the population's lighter members."""


def test_oed_optimizes_on_shielded_population_plants_and_learns_the_shields_coasts():
    from agents.baselines import evaluate_sequences

    plan = make_baseline(
        "oed",
        INERTIA_ENV_ID,
        SHIELDED_POPULATION,
        n_plants=3,
        population=8,
        generations=3,
        elite=2,
        initial_coast_prob=0.3,
    ).plan
    assert plan.env_kwargs["plant"] == "population" and plan.env_kwargs["rate_shield"]
    # Replayed on its training plants: the same score, and no command the shield coasts on
    # every one of them is left in the plan (those became coasts), though some it coasts on
    # some plants: the plants differ, one plan serves them all.
    env = _env(INERTIA_ENV_ID, 3, track_information=True, **SHIELDED_POPULATION)
    shielded = np.zeros((3, env.config.max_episode_steps), dtype=bool)
    scores = evaluate_sequences(
        env, plan.plant_seeds, np.repeat(plan.actions[None], 3, axis=0), 0.95, "crlb", shielded
    )
    assert np.median(scores) == plan.objective
    assert not shielded.all(axis=0).any()
    assert (plan.actions > 0).any()
    held_out = rollout(
        OpenLoopPolicy(plan), _env(INERTIA_ENV_ID, 8, **SHIELDED_POPULATION), seed=HELD_OUT
    )
    assert not held_out.rate_violation.any() and held_out.peak_rate_deg_s.max() <= 20.0
    assert held_out.shielded_actions.sum() > 0  # other plants, other coasts


def test_greedy_crlb_keeps_to_the_shields_mask_on_population_plants():
    kwargs = {**SHIELDED_POPULATION, "episode_duration": 20.0}
    policy = GreedyPolicy(information="fisher", name="greedy_crlb", rate_margin=1.0)
    shielded = _env(INERTIA_ENV_ID, 6, **kwargs)
    _run_checking_masks(policy, shielded, seed=HELD_OUT)  # asserts every choice is allowed
    result = rollout(policy, shielded, seed=HELD_OUT)
    assert result.shielded_actions.sum() == 0 and not result.rate_violation.any()
    assert result.jet_seconds.max() > 0
    # Planning on the nominal model alone, the same planner passes the limit on some of them.
    plain = rollout(
        policy, _env(INERTIA_ENV_ID, 6, **{**kwargs, "rate_shield": False}), seed=HELD_OUT
    )
    assert plain.rate_violation.any()
