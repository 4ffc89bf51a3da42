"""Evaluation: same plants and noise for every policy, the env's numbers, outputs, CLI errors."""

import gymnasium as gym
import numpy as np
import pytest

import massprops_env  # noqa: F401
from agents.evaluate import RESULT_KEYS, evaluate_policies, summarize
from massprops_env.config import ENV_DEFAULTS, FULL_ENV_ID, INERTIA_ENV_ID
from massprops_env.policies import scripted_policy

INERTIA = ENV_DEFAULTS[INERTIA_ENV_ID].as_kwargs()


def test_scripted_triple_reproduces_the_single_env_plant_by_plant():
    results = evaluate_policies(["triple"], INERTIA_ENV_ID, INERTIA, (100000, 12))["triple"].results
    env = gym.make(INERTIA_ENV_ID)
    policy = scripted_policy("triple", env.unwrapped.config)
    for i in range(12):
        obs, info = env.reset(seed=100000 + i)
        done = False
        while not done:
            obs, _, terminated, truncated, info = env.step(policy.predict(obs)[0])
            done = terminated or truncated
        assert results.eps_I[i] == pytest.approx(info["eps_I"], rel=1e-12)
        assert results.cond[i] == pytest.approx(info["cond"], rel=1e-12)
        assert results.jet_seconds[i] == info["jet_seconds_used"] == 30.0


def test_every_policy_meets_the_same_plants():
    results = evaluate_policies(["coast", "random", "single"], INERTIA_ENV_ID, INERTIA, (7, 6))
    # coast never fires, so it ends with the zero estimate of every plant: 100 %.
    np.testing.assert_allclose(results["coast"].results.eps_I, 100.0)
    assert list(results) == ["coast", "random", "single", "triple"]  # the reference joins
    again = evaluate_policies(["random"], INERTIA_ENV_ID, INERTIA, (7, 6))["random"].results
    np.testing.assert_array_equal(again.eps_I, results["random"].results.eps_I)


def test_summary_keys_and_ratio():
    results = evaluate_policies(
        ["thrusting", "single"], FULL_ENV_ID, ENV_DEFAULTS[FULL_ENV_ID].as_kwargs(), (100000, 8)
    )
    summary = summarize(results, FULL_ENV_ID, (100000, 8))
    assert summary["env_id"] == FULL_ENV_ID and summary["seeds"] == [100000, 8]
    for name, entry in summary["policies"].items():
        assert set(entry) == set(RESULT_KEYS), name
        assert entry["eps_R_median"] is not None
    assert summary["policies"]["triple"]["ratio_to_triple"] == 1.0
    single = summary["policies"]["single"]
    assert single["ratio_to_triple"] == pytest.approx(
        single["eps_I_median"] / summary["policies"]["triple"]["eps_I_median"]
    )


def test_parallel_processes_give_the_serial_numbers():
    serial = evaluate_policies(["single", "random"], INERTIA_ENV_ID, INERTIA, (3, 4))
    parallel = evaluate_policies(["single", "random"], INERTIA_ENV_ID, INERTIA, (3, 4), processes=2)
    for name in serial:
        np.testing.assert_array_equal(serial[name].results.eps_I, parallel[name].results.eps_I)


def test_two_policies_of_the_same_name_are_refused(tmp_path):
    for name in ("a", "b"):
        (tmp_path / name / "run").mkdir(parents=True)
        (tmp_path / name / "run" / "final_model.zip").write_bytes(b"")
    specs = [str(tmp_path / "a" / "run"), str(tmp_path / "b" / "run")]
    with pytest.raises(ValueError, match="two policies would be reported as 'run'"):
        evaluate_policies(specs, INERTIA_ENV_ID, INERTIA, (0, 2))


def test_progress_is_reported_per_policy_in_every_mode():
    calls = []
    results = evaluate_policies(
        ["single", "coast"], INERTIA_ENV_ID, INERTIA, (3, 2), progress=lambda *a: calls.append(a)
    )
    assert calls == [(0, 3, ""), (1, 3, "single"), (2, 3, "coast"), (3, 3, "triple")]
    calls.clear()
    parallel = evaluate_policies(
        ["single", "coast"],
        INERTIA_ENV_ID,
        INERTIA,
        (3, 2),
        processes=2,
        progress=lambda *a: calls.append(a),
    )
    assert [c[0] for c in calls] == [0, 1, 2, 3] and {c[2] for c in calls[1:]} == set(results)
    assert list(parallel) == list(results)  # in the order asked, whatever order they finish


# ---------------------------------------------------------------- the rate shield


def test_the_shield_holds_every_policy_to_the_limit_and_the_tables_count_it():
    # A 30 deg/s limit: the triple spin-up (40 deg/s on Table 2) passes it unshielded.
    kwargs = {**INERTIA, "plant": "population", "rate_limit_deg_s": 30.0}
    seeds = (100000, 8)
    names = ["random", "thrusting"]
    plain = summarize(
        evaluate_policies(names, INERTIA_ENV_ID, kwargs, seeds), INERTIA_ENV_ID, seeds
    )["policies"]
    shielded = summarize(
        evaluate_policies(names, INERTIA_ENV_ID, {**kwargs, "rate_shield": True}, seeds),
        INERTIA_ENV_ID,
        seeds,
    )["policies"]
    assert plain["triple"]["rate_violations"] > 0 and plain["triple"]["shielded_actions"] is None
    for name, entry in shielded.items():
        assert entry["rate_violations"] == 0 and entry["peak_rate_deg_s"] <= 30.0, name
    assert shielded["triple"]["shielded_actions"] > 0
    from agents.evaluate import format_table

    table = format_table({"env_id": INERTIA_ENV_ID, "seeds": list(seeds), "policies": shielded})
    assert (
        "shielded" in table.splitlines()[0]
        and "shielded"
        not in format_table(
            {"env_id": INERTIA_ENV_ID, "seeds": list(seeds), "policies": plain}
        ).splitlines()[0]
    )


def test_a_policy_may_fly_other_plants_than_it_was_trained_on():
    from agents.evaluate import episode_config

    trained = {**INERTIA, "plant": "/nowhere/measured_crew.yaml", "rate_shield": True}
    flown = {**INERTIA, "plant": "population", "population_spread": 1.5}
    assert episode_config(trained) == episode_config(flown) == episode_config(INERTIA)
    # What the policy observes does matter.
    assert episode_config({**INERTIA, "observe_estimator": True}) != episode_config(INERTIA)


def test_evaluation_knows_every_baseline_by_name():
    from agents.baselines import BASELINES
    from agents.evaluate import PLANNERS

    assert sorted(PLANNERS) == sorted(BASELINES)


# ---------------------------------------------------------------- the oracle as a reference


def _episodes(eps_I):
    from agents.rollout import EpisodeResults

    n = len(eps_I)
    return EpisodeResults(
        eps_I=np.asarray(eps_I, dtype=float),
        eps_R=None,
        cond=np.ones(n),
        jet_seconds=np.full(n, 30.0),
        peak_rate_deg_s=np.full(n, 40.0),
        rate_violation=np.zeros(n, dtype=bool),
        steps=np.full(n, 60),
        trace={},
    )


def test_the_oracle_column_is_each_median_over_the_oracles():
    from agents.evaluate import PolicyResult, format_table

    medians = {"triple": 0.2, "oracle": 0.04, "openloop": 0.05, "oracle_crlb": 0.06}
    results = {
        name: PolicyResult(name, _episodes([0.5 * m, m, 3.0 * m])) for name, m in medians.items()
    }
    summary = summarize(results, INERTIA_ENV_ID, (100000, 3))
    policies = summary["policies"]
    for name, median in medians.items():
        assert policies[name]["ratio_to_oracle"] == pytest.approx(median / 0.04), name
        assert policies[name]["ratio_to_triple"] == pytest.approx(median / 0.2), name
    lines = format_table(summary).splitlines()
    assert lines[0].endswith("ε(I) / triple  ε(I) / oracle")
    row = {line.split()[0]: line.split() for line in lines[2:6]}
    assert row["openloop"][-2:] == ["0.250", "1.250"] and row["oracle"][-1] == "1.000"
    assert "ε(I) / oracle: each median over the LSE oracle's" in lines[-1]
    markdown = format_table(summary, markdown=True).splitlines()
    assert markdown[0].endswith("| ε(I) / triple | ε(I) / oracle |")
    # Without the LSE oracle (another oracle is no eps(I) reference): no column, None.
    del results["oracle"]
    without = summarize(results, INERTIA_ENV_ID, (100000, 3))
    assert all(p["ratio_to_oracle"] is None for p in without["policies"].values())
    assert "/ oracle" not in format_table(without).splitlines()[0]


def test_the_information_table_gives_the_mls_error_over_the_oracles():
    from dataclasses import replace

    from agents.estimators import EstimatorEpisodes
    from agents.evaluate import PolicyResult, format_information_table

    def result(name, lse, ml):
        episodes = replace(_episodes([lse] * 3), crlb_I=np.full(3, 0.01))
        estimates = {"ml": EstimatorEpisodes(np.full(3, ml), None, np.ones(3, dtype=bool))}
        return PolicyResult(name, episodes, estimates)

    results = {
        "triple": result("triple", 0.2, 0.02),
        "oracle": result("oracle", 0.04, 0.008),
        "greedy": result("greedy", 0.09, 0.012),
    }
    summary = summarize(results, INERTIA_ENV_ID, (100000, 3))
    assert summary["policies"]["greedy"]["ml_ratio_to_oracle"] == pytest.approx(1.5)
    assert summary["policies"]["greedy"]["ml_ratio_to_triple"] == pytest.approx(0.6)
    lines = format_information_table(summary).splitlines()
    assert lines[0].endswith("ML ε(I) / triple's  ML ε(I) / oracle's")
    assert next(line for line in lines if line.startswith("greedy")).split()[-2:] == [
        "0.600",
        "1.500",
    ]
    del results["oracle"]
    assert "oracle" not in format_information_table(
        summarize(results, INERTIA_ENV_ID, (100000, 3))).splitlines()[0]  # fmt: skip


def test_evaluating_the_oracle_reports_every_policy_over_it(monkeypatch, tmp_path):
    """The oracle flies the same plants and noise as the others: through `evaluate_policies`
    with a small search (its default settings are the ones measured for 200 plants)."""
    import functools
    import json

    import agents.oracle as oracle
    from agents.evaluate import format_table, write_outputs
    from agents.openloop import optimize_openloop
    from massprops_env.config import EnvConfig

    small = oracle.OracleSettings(population=3, generations=1, elite=1, draws=2)
    monkeypatch.setitem(oracle.ORACLE_DEFAULTS, "lse", small)
    monkeypatch.setattr(
        oracle,
        "optimize_openloop",
        functools.partial(optimize_openloop, n_plants=2, population=6, generations=2, elite=2),
    )
    seeds = (100000, 4)
    results = evaluate_policies(["oracle", "single"], INERTIA_ENV_ID, INERTIA, seeds)
    summary = summarize(results, INERTIA_ENV_ID, seeds)
    policies = summary["policies"]
    assert policies["oracle"]["ratio_to_oracle"] == 1.0
    for name in ("single", "triple"):
        assert policies[name]["ratio_to_oracle"] == pytest.approx(
            np.median(results[name].results.eps_I) / np.median(results["oracle"].results.eps_I)
        )
    assert "ε(I) / oracle" in format_table(summary).splitlines()[0]
    write_outputs(summary, results, tmp_path, EnvConfig(**INERTIA))
    written = json.loads((tmp_path / "evaluation.json").read_text())
    assert written["policies"]["single"]["ratio_to_oracle"] == policies["single"]["ratio_to_oracle"]
    assert "ratio_to_oracle" in (tmp_path / "evaluation.csv").read_text().splitlines()[0]


def test_a_world_the_oracle_cannot_fly_is_named_before_any_policy_flies():
    calls = []
    with pytest.raises(ValueError, match=r"thrust_error=0.02: the oracle cannot optimize"):
        evaluate_policies(
            ["single", "oracle"],
            INERTIA_ENV_ID,
            {**INERTIA, "thrust_error": 0.02},
            (100000, 2),
            progress=lambda *a: calls.append(a),
        )
    assert calls == []
