"""Evaluation: same plants and noise for every policy, the env's numbers, outputs, CLI errors."""

import json

import gymnasium as gym
import numpy as np
import pytest

import massprops_env  # noqa: F401
from agents.evaluate import RESULT_KEYS, evaluate_policies, main, parse_seeds, summarize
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


@pytest.mark.slow
def test_ray_tasks_give_the_numbers_of_processes_digit_for_digit(tmp_path, monkeypatch):
    import ray

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    common = ["results/inertia", "single", "greedy", "--seeds", "100000:6",
              "--estimators", "lse,ml"]  # fmt: skip
    assert main([*common, "--processes", "2", "--json", str(tmp_path / "processes.json")]) == 0
    try:
        assert main([*common, "--ray", "--json", str(tmp_path / "ray.json")]) == 0
    finally:
        ray.shutdown()
    ours = (tmp_path / "ray.json").read_text()
    assert json.loads(ours)["policies"].keys() == {"inertia", "single", "greedy", "triple"}
    assert ours == (tmp_path / "processes.json").read_text()


def test_two_policies_of_the_same_name_are_refused(tmp_path, capsys):
    for name in ("a", "b"):
        (tmp_path / name / "run").mkdir(parents=True)
        (tmp_path / name / "run" / "final_model.zip").write_bytes(b"")
    with pytest.raises(SystemExit):
        main([str(tmp_path / "a" / "run"), str(tmp_path / "b" / "run"), "--seeds", "0:2"])
    assert "two policies would be reported as 'run'" in capsys.readouterr().err


def test_ray_and_processes_together_or_a_dead_address_fail_cleanly(capsys):
    with pytest.raises(SystemExit):
        main(["single", "--ray", "--processes", "2"])
    assert "--ray and --processes: choose one" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["single", "--seeds", "0:2", "--ray", "127.0.0.1:1"])
    assert "Ray address '127.0.0.1:1': no Ray cluster answers there" in capsys.readouterr().err


def test_cli_writes_json_csv_markdown_and_plots(tmp_path, capsys):
    out = tmp_path / "eval"
    code = main(
        [
            "single",
            "coast",
            "--seeds",
            "100000:6",
            "--json",
            str(tmp_path / "r.json"),
            "--out",
            str(out),
        ]
    )
    assert code == 0
    data = json.loads((tmp_path / "r.json").read_text())
    assert set(data) == {"env_id", "seeds", "policies"}
    assert set(data["policies"]) == {"single", "coast", "triple"}
    assert data == json.loads((out / "evaluation.json").read_text())
    assert (out / "evaluation.csv").read_text().splitlines()[0].split(",") == [
        "policy",
        *RESULT_KEYS,
    ]
    assert "| triple |" in (out / "evaluation.md").read_text()
    for png in ("eps_box.png", "episode.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "ε(I) / triple" in capsys.readouterr().out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["runs/missing/model.zip"], "does not exist"),
        (["wizard"], "unknown policy 'wizard'"),
        (["triple", "--seeds", "10"], "START:COUNT"),
        (["triple", "--seeds", "-1:5"], "START:COUNT"),
        (["triple", "--seeds", "a:b"], "START:COUNT"),
        (["triple", "--env-kwarg", "jet_budjet=3"], "unknown env kwarg 'jet_budjet'"),
        (["triple", "--env-kwarg", "plant=big"], "plant='big'"),
        (["triple", "--processes", "0"], "--processes"),
    ],
)
def test_cli_errors_name_the_problem(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_seed_ranges():
    assert parse_seeds("100:200") == (100, 200)
    with pytest.raises(ValueError):
        parse_seeds("100:0")
