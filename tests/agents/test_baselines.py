"""Baselines: the greedy information planner, the OED plans and `make_baseline` (the open-loop
plan itself: tests/agents/test_openloop.py; the `tiny_plan` fixture: tests/conftest.py)."""

import numpy as np
import pytest

from agents.baselines import (
    BASELINES,
    GreedyPolicy,
    OpenLoopPolicy,
    make_baseline,
    optimize_openloop,
)
from agents.rollout import RandomPolicy, rollout
from massprops_env.config import FULL_ENV_ID, INERTIA_ENV_ID
from tests.helpers import HELD_OUT, TINY_OPENLOOP, evaluation_env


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


# ------------------------------------------------------------------ greedy


@pytest.fixture(scope="module")
def greedy_run():
    env = evaluation_env(INERTIA_ENV_ID, 4)
    return rollout(GreedyPolicy(), env, seed=HELD_OUT)


def test_greedy_is_deterministic_and_beats_random(greedy_run):
    env = evaluation_env(INERTIA_ENV_ID, 4)
    again = rollout(GreedyPolicy(), env, seed=HELD_OUT)
    np.testing.assert_array_equal(again.eps_I, greedy_run.eps_I)
    assert again.trace["fired"] == greedy_run.trace["fired"]
    random = rollout(RandomPolicy(0), env, seed=HELD_OUT)
    assert np.median(greedy_run.eps_I) < np.median(random.eps_I)
    assert (greedy_run.jet_seconds <= 30.0).all()
    assert not greedy_run.rate_violation.any()


def test_greedy_never_picks_a_masked_action_and_stays_in_budget():
    env = evaluation_env(INERTIA_ENV_ID, 3, jet_budget=7.0, episode_duration=20.0)
    policy = GreedyPolicy(wait_steps=0)
    actions, info = _run_checking_masks(policy, env, seed=HELD_OUT)
    assert (info["final_info"]["jet_seconds_used"] <= 7.0).all()
    # A 1-jet-second remainder only pays for a single jet: couples (1-6) are then masked.
    assert (actions > 0).any()


def test_greedy_keeps_its_predicted_rates_under_the_margin():
    env = evaluation_env(
        INERTIA_ENV_ID, 2, jet_budget=200.0, rate_limit_deg_s=20.0, episode_duration=20.0
    )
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
    env = evaluation_env(INERTIA_ENV_ID, 1)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="coast_dt"):
        GreedyPolicy(coast_dt=0.03).reset(env)


# ------------------------------------------------------------------ other envs and modes


@pytest.mark.slow
def test_full_env_smoke_both_baselines():
    plan = optimize_openloop(FULL_ENV_ID, {}, n_plants=2, population=4, generations=2, elite=2)
    assert plan.actions.shape == (64,)
    env = evaluation_env(FULL_ENV_ID, 3)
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
    env = evaluation_env(INERTIA_ENV_ID, 2, action_mode="multidiscrete", episode_duration=20.0)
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
    settings = {**TINY_OPENLOOP, "generations": 1}
    oed = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, objective="crlb", **settings)
    lse = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, **settings)
    assert oed.settings["objective"] == "crlb" and lse.settings["objective"] == "lse"
    env = evaluation_env(INERTIA_ENV_ID, 4, track_information=True)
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
        optimize_openloop(INERTIA_ENV_ID, {}, objective="eps", **TINY_OPENLOOP)


def test_oed_posterior_optimizes_the_posterior_bound_under_the_calibration_priors():
    """The CEM with the final posterior bound as its objective: in the clean world under
    the flight preset's bounds (the fallback priors), in the flight world under its own.
    With one generation the searches draw the same candidates, so its plan's posterior
    score on the training plants is the lowest of them, at most the Cramér–Rao plan's."""
    from agents.baselines import POSTERIOR_FALLBACK_PRIORS, evaluate_sequences
    from massprops_env.config import error_preset

    settings = {**TINY_OPENLOOP, "generations": 1}
    posterior = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, objective="posterior", **settings)
    crlb = optimize_openloop(INERTIA_ENV_ID, {}, seed=3, objective="crlb", **settings)
    assert posterior.settings["priors"] == POSTERIOR_FALLBACK_PRIORS == "flight"
    env = evaluation_env(INERTIA_ENV_ID, 4, track_information=True, priors="flight")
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
        optimize_openloop(INERTIA_ENV_ID, {}, objective="crlb", priors="flight", **TINY_OPENLOOP)
    with pytest.raises(ValueError, match="follows the posterior"):
        evaluate_sequences(
            evaluation_env(INERTIA_ENV_ID, 4, track_information=True),
            seeds,
            np.zeros((4, 60), dtype=np.int64),
            objective="posterior",
        )


def test_greedy_crlb_plans_for_the_fisher_information_and_gets_a_lower_bound():
    """The planner scoring the rates' Fisher information ends with a lower bound than the
    one scoring the LSE's regressor, on the same plants, within the budget and the limit."""
    env = evaluation_env(INERTIA_ENV_ID, 6, track_information=True)
    bounds = {}
    for name in ("greedy", "greedy_crlb"):
        policy = make_baseline(name, INERTIA_ENV_ID, {})
        _, info = _run_checking_masks(policy, env, seed=HELD_OUT)
        bounds[name] = np.median(info["final_info"]["crlb_I"])
        assert np.all(info["final_info"]["jet_seconds_used"] <= 30.0)
    assert bounds["greedy_crlb"] < bounds["greedy"]
    assert make_baseline("greedy_crlb", INERTIA_ENV_ID, {}).objective == "crlb"
    with pytest.raises(ValueError, match="objective='kalman'"):
        GreedyPolicy(objective="kalman")


def test_greedy_posterior_plans_for_the_posterior_bound_of_the_flight_world():
    """The planner scoring the posterior bound under the flight world's priors ends below
    the Cramér–Rao planner's and the triple spin-up's posterior bound on the same plants,
    within the budget and the limit; it plans the same from the same seed."""
    from agents.rollout import ScriptedPolicy
    from massprops_env.config import error_preset

    flight = error_preset("flight")
    env = evaluation_env(INERTIA_ENV_ID, 4, track_information=True, **flight)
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
        evaluation_env(INERTIA_ENV_ID, 2),
        seed=HELD_OUT,
    )
    assert clean.jet_seconds.min() > 0
    with pytest.raises(ValueError, match="only the posterior planner takes priors"):
        GreedyPolicy(priors="flight")
    with pytest.raises(ValueError, match="priors='clean': unknown error preset"):
        GreedyPolicy(objective="posterior", priors="clean")
    with pytest.raises(ValueError, match="nonzero prior"):
        rollout(
            GreedyPolicy(objective="posterior", priors="paper"),
            evaluation_env(INERTIA_ENV_ID, 1),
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
    env = evaluation_env(INERTIA_ENV_ID, 3, track_information=True, **SHIELDED_POPULATION)
    shielded = np.zeros((3, env.config.max_episode_steps), dtype=bool)
    scores = evaluate_sequences(
        env, plan.plant_seeds, np.repeat(plan.actions[None], 3, axis=0), 0.95, "crlb", shielded
    )
    assert np.median(scores) == plan.objective
    assert not shielded.all(axis=0).any()
    assert (plan.actions > 0).any()
    held_out = rollout(
        OpenLoopPolicy(plan),
        evaluation_env(INERTIA_ENV_ID, 8, **SHIELDED_POPULATION),
        seed=HELD_OUT,
    )
    assert not held_out.rate_violation.any() and held_out.peak_rate_deg_s.max() <= 20.0
    assert held_out.shielded_actions.sum() > 0  # other plants, other coasts


def test_greedy_crlb_keeps_to_the_shields_mask_on_population_plants():
    kwargs = {**SHIELDED_POPULATION, "episode_duration": 20.0}
    policy = GreedyPolicy(objective="crlb", name="greedy_crlb", rate_margin=1.0)
    shielded = evaluation_env(INERTIA_ENV_ID, 6, **kwargs)
    _run_checking_masks(policy, shielded, seed=HELD_OUT)  # asserts every choice is allowed
    result = rollout(policy, shielded, seed=HELD_OUT)
    assert result.shielded_actions.sum() == 0 and not result.rate_violation.any()
    assert result.jet_seconds.max() > 0
    # Planning on the nominal model alone, the same planner passes the limit on some of them.
    plain = rollout(
        policy, evaluation_env(INERTIA_ENV_ID, 6, **{**kwargs, "rate_shield": False}), seed=HELD_OUT
    )
    assert plain.rate_violation.any()
