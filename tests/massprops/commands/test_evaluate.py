"""``massprops evaluate``: outputs, progress, the Ray switch, the env flags, errors."""

import json

import pytest

from agents.evaluate import RESULT_KEYS
from massprops.commands.evaluate import main


def test_writes_json_csv_markdown_and_plots_and_shows_progress(tmp_path, capsys):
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
    header = (out / "evaluation.csv").read_text().splitlines()[0].split(",")
    assert header == ["policy", *RESULT_KEYS]
    assert "| triple |" in (out / "evaluation.md").read_text()
    for png in ("eps_box.png", "episode.png"):
        assert (out / png).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    captured = capsys.readouterr()
    assert "ε(I) / triple" in captured.out
    # Progress per policy on stderr (plain lines: the test's stderr is no terminal).
    assert "evaluate: 0/3 policies" in captured.err and "evaluate: 3/3 policies" in captured.err


def test_quiet_prints_no_progress_and_a_bare_count_means_from_zero(tmp_path, capsys):
    assert main(["single", "--seeds", "3", "--quiet", "--json", str(tmp_path / "a.json")]) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert json.loads((tmp_path / "a.json").read_text())["seeds"] == [0, 3]


def test_env_config_and_env_kwarg_set_the_env(tmp_path, capsys):
    preset = tmp_path / "env.yaml"
    preset.write_text("env_id: MassProps/SaferInertia-v0\nenv_kwargs:\n  jet_budget: 20.0\n")
    assert (
        main(
            [
                "single",
                "--seeds",
                "0:2",
                "--env-config",
                str(preset),
                "--quiet",
                "--json",
                str(tmp_path / "file.json"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "single",
                "--seeds",
                "0:2",
                "--env-kwarg",
                "jet_budget=20",
                "--quiet",
                "--json",
                str(tmp_path / "kwarg.json"),
            ]
        )
        == 0
    )
    assert main(["single", "--seeds", "0:2", "--quiet", "--json", str(tmp_path / "d.json")]) == 0
    by_file, by_kwarg, default = (
        json.loads((tmp_path / f"{name}.json").read_text()) for name in ("file", "kwarg", "d")
    )
    assert by_file == by_kwarg and by_file != default
    # a shipped name: Table 2's plant instead of randomized ones
    assert (
        main(
            [
                "single",
                "--seeds",
                "0:2",
                "--env-config",
                "nominal",
                "--quiet",
                "--json",
                str(tmp_path / "nominal.json"),
            ]
        )
        == 0
    )
    assert json.loads((tmp_path / "nominal.json").read_text()) != default


def test_ray_is_a_switch_so_the_next_word_is_a_policy(capsys):
    """``--ray triple coast`` names two policies; here Ray is refused with --processes before
    anything runs, which shows that "triple" was not taken for an address."""
    with pytest.raises(SystemExit) as exit_info:
        main(["--ray", "triple", "coast", "--processes", "2"])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--ray and --processes: choose one" in err and "deprecated" not in err


def test_the_old_ray_address_is_a_deprecated_alias_and_a_dead_address_fails_first(capsys):
    for argv in (
        ["single", "--seeds", "0:2", "--ray", "127.0.0.1:1"],
        ["single", "--seeds", "0:2", "--ray", "--address", "127.0.0.1:1"],
        ["single", "--seeds", "0:2", "--ray=127.0.0.1:1"],
    ):
        with pytest.raises(SystemExit) as exit_info:
            main(argv)
        assert exit_info.value.code == 2
        err = capsys.readouterr().err
        assert "Ray address '127.0.0.1:1': no Ray cluster answers there" in err
        assert ("deprecated; use --ray --address 127.0.0.1:1" in err) == ("--address" not in argv)


def test_priors_give_map_the_flight_bounds_in_the_clean_world(tmp_path):
    """``--priors flight``: map assumes the flight hardware's bounds in a world without
    errors; its posterior bound is then the flight world's, near the thrust prior, while
    plain map (the clean world's own bounds: none) has the clean bound."""
    common = ["triple", "--seeds", "100000:3", "--estimators", "map", "--quiet", "--json"]
    assert main([*common, str(tmp_path / "flight.json"), "--priors", "flight"]) == 0
    assert main([*common, str(tmp_path / "own.json")]) == 0
    flight, own = (
        json.loads((tmp_path / f"{name}.json").read_text())["policies"]["triple"]["estimators"]
        for name in ("flight", "own")
    )
    assert 0.8 < flight["map"]["posterior_I_median"] < 2.0
    assert own["map"]["posterior_I_median"] < 0.1 * flight["map"]["posterior_I_median"]


@pytest.mark.slow
def test_ray_tasks_give_the_numbers_of_processes_digit_for_digit(tmp_path, monkeypatch):
    import ray

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    common = [
        "results/inertia",
        "single",
        "greedy",
        "--seeds",
        "100000:6",
        "--estimators",
        "lse,ml",
        "--quiet",
    ]
    assert main([*common, "--processes", "2", "--json", str(tmp_path / "processes.json")]) == 0
    try:
        assert main([*common, "--ray", "--json", str(tmp_path / "ray.json")]) == 0
    finally:
        ray.shutdown()
    ours = (tmp_path / "ray.json").read_text()
    assert json.loads(ours)["policies"].keys() == {"inertia", "single", "greedy", "triple"}
    assert ours == (tmp_path / "processes.json").read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["runs/missing/model.zip"], "does not exist"),
        (["wizard"], "unknown policy 'wizard'"),
        (["triple", "--seeds", "10:0"], "START:COUNT"),
        (["triple", "--seeds", "-1:5"], "START:COUNT"),
        (["triple", "--seeds", "a:b"], "argument --seeds"),
        (["triple", "--env-kwarg", "jet_budjet=3"], "unknown env kwarg 'jet_budjet'"),
        (["triple", "--env-kwarg", "plant=big"], "plant='big'"),
        (["triple", "--env-config", "fligth"], "did you mean 'flight'"),
        (["triple", "--env-config", "no/such.yaml"], "does not exist"),
        (["triple", "--priors", "fligth"], "--priors: unknown error preset 'fligth' (did you"),
        (
            ["triple", "--env-config", "flight", "--env-id", "MassProps/SaferMassProps-v0"],
            "disagree",
        ),
        (["triple", "--processes", "0"], "--processes"),
        (["triple", "--address", "127.0.0.1:1"], "add --ray"),
        (["triple", "--ray", "--address", "nowhere"], "expected HOST:PORT"),
        (["triple", "--json", "."], "is a directory"),
    ],
)
def test_bad_arguments_are_argparse_errors_naming_them(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_two_policies_of_the_same_name_are_refused(tmp_path, capsys):
    for name in ("a", "b"):
        (tmp_path / name / "run").mkdir(parents=True)
        (tmp_path / name / "run" / "final_model.zip").write_bytes(b"")
    with pytest.raises(SystemExit):
        main([str(tmp_path / "a" / "run"), str(tmp_path / "b" / "run"), "--seeds", "0:2"])
    assert "two policies would be reported as 'run'" in capsys.readouterr().err


def test_plants_and_the_rate_shield_by_flag(tmp_path, capsys):
    plants = "configs/plants/example.yaml"
    assert (
        main(
            [
                "single",
                "--seeds",
                "0:3",
                "--plants",
                plants,
                "--rate-shield",
                "--quiet",
                "--json",
                str(tmp_path / "file.json"),
            ]
        )
        == 0
    )
    policies = json.loads((tmp_path / "file.json").read_text())["policies"]
    assert all(p["shielded_actions"] is not None for p in policies.values())
    assert "shielded" in capsys.readouterr().out
    assert (
        main(
            [
                "single",
                "--seeds",
                "0:3",
                "--plants",
                "population:1.5",
                "--quiet",
                "--json",
                str(tmp_path / "wide.json"),
            ]
        )
        == 0
    )
    assert (
        main(
            [
                "single",
                "--seeds",
                "0:3",
                "--plants",
                "population",
                "--quiet",
                "--json",
                str(tmp_path / "population.json"),
            ]
        )
        == 0
    )
    wide, population = (
        json.loads((tmp_path / f"{n}.json").read_text())["policies"] for n in ("wide", "population")
    )
    assert wide["single"]["shielded_actions"] is None
    assert wide["single"]["eps_I_median"] != population["single"]["eps_I_median"]


@pytest.mark.parametrize(
    ("plants", "message"),
    [
        ("asym.yaml", r"plant 0 \('crooked'\): inertia must be symmetric"),
        ("missing.yaml", "cannot be read"),
        ("population:0.5", "spread must be a number >= 1"),
        ("crew", "expected randomized, nominal, population"),
    ],
)
def test_a_bad_plants_flag_is_refused_before_any_work(tmp_path, capsys, plants, message):
    (tmp_path / "asym.yaml").write_text(
        "plants:\n  - name: crooked\n    inertia: [[50, 3, 0], [0, 52, 0], [0, 0, 20]]\n"
        "    com: [0, 0, 0]\n"
    )
    out = tmp_path / "out"
    path = str(tmp_path / plants) if plants.endswith(".yaml") else plants
    with pytest.raises(SystemExit) as exit_info:
        main(["single", "--plants", path, "--out", str(out)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "argument --plants" in err and err.count("error") == 1
    assert __import__("re").search(message, err)
    assert not out.exists()  # nothing ran
