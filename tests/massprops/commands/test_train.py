"""``massprops train``: a tiny run end to end, the shared flags and their old spellings,
``--resume`` checks, errors."""

import json

import pytest
import yaml

from massprops.commands.train import main

TINY = ["--total-timesteps", "1024", "--n-envs", "4"]


def test_end_to_end_prints_the_comparison_and_reports_progress(tmp_path, capsys):
    out = tmp_path / "cli_run"
    code = main(
        [
            *TINY,
            "--out",
            str(out),
            "--evaluate",
            "triple,coast",
            "--eval-seeds",
            "100000:8",
            "--env-kwarg",
            "jet_budget=20",
            "--json",
            str(tmp_path / "s.json"),
        ]
    )
    assert code == 0
    captured = capsys.readouterr()
    assert "triple" in captured.out and "coast" in captured.out
    assert "ε(I) / triple" in captured.out
    summary = json.loads((out / "evaluation" / "evaluation.json").read_text())
    assert set(summary["policies"]) == {"cli_run", "triple", "coast"}
    assert yaml.safe_load((out / "config.yaml").read_text())["env_kwargs"]["jet_budget"] == 20.0
    assert (out / "command.txt").read_text().startswith("massprops train --total-timesteps 1024")
    both = json.loads((tmp_path / "s.json").read_text())
    assert both["training"]["timesteps"] == 1024 and both["evaluation"] == summary
    # Training and the final evaluation talk on stderr.
    assert "train: 1,024/1,024 steps" in captured.err
    assert "evaluate: 3/3 policies" in captured.err


def test_old_spellings_still_work_and_warn(tmp_path, capsys):
    out = tmp_path / "old"
    assert main([*TINY, "--output", str(out), "--no-progress", "--evaluate", ""]) == 0
    err = capsys.readouterr().err
    assert "--output is deprecated and will be removed; use --out" in err
    assert "--no-progress is deprecated and will be removed; use --quiet" in err
    assert "steps" not in err  # --no-progress is --quiet
    assert (out / "final_model.zip").exists()


def test_env_config_sets_the_env_and_env_kwarg_goes_over_it(tmp_path):
    out = tmp_path / "flight"
    assert (
        main(
            [
                *TINY,
                "--out",
                str(out),
                "--env-config",
                "flight",
                "--env-kwarg",
                "thrust_error=0.02",
                "--evaluate",
                "",
                "--quiet",
            ]
        )
        == 0
    )
    kwargs = yaml.safe_load((out / "config.yaml").read_text())["env_kwargs"]
    assert kwargs["thrust_error"] == 0.02 and kwargs["jet_misalignment_deg"] == 1.0
    assert kwargs["observe_estimator"] is True  # the training config's env, with the file over it


def test_resume_refuses_a_folder_of_another_command(tmp_path, capsys):
    folder = tmp_path / "robustness-run"
    folder.mkdir()
    (folder / "massprops.json").write_text('{"command": "robustness", "settings": {}}')
    with pytest.raises(SystemExit) as exit_info:
        main([*TINY, "--resume", str(folder)])
    assert exit_info.value.code == 2
    assert "a folder of 'massprops robustness', not of 'massprops train'" in (
        capsys.readouterr().err
    )


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["nope.yaml"], "does not exist"),
        (["defualt"], "did you mean 'default'"),
        (["--n-envs", "0"], "must be a positive integer"),
        (["--env-kwarg", "jet_budjet=3"], "unknown env kwarg 'jet_budjet'"),
        (["--env-kwarg", "plant"], "expected KEY=VALUE"),
        (["--env-config", "no_such_world"], "unknown env config 'no_such_world'"),
        (["--evaluate", "triple,wizard"], "unknown policy 'wizard'"),
        (
            ["--env-kwarg", "thrust_error=0.02", "--evaluate", "oracle"],
            "--evaluate: env_kwargs thrust_error=0.02: the oracle cannot optimize this world",
        ),
        (["--eval-seeds", "5:-1"], "START:COUNT"),
        (["--resume", "/nonexistent/run"], "does not exist"),
        (["--resume", "README.md"], "no model zip there"),
        (["--env-id", "MassProps/Nope-v0"], "invalid choice"),
        (["--address", "127.0.0.1:1"], "RLlib options"),
    ],
)
def test_bad_arguments_are_argparse_errors_naming_them(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_the_default_comparison_leaves_out_an_oracle_that_cannot_fly_the_world(capsys):
    import argparse

    from massprops.commands.train import DEFAULT_COMPARISON, _comparison, build_parser

    class Config:
        env_id = "MassProps/SaferInertia-v0"
        env_kwargs = {"thrust_error": 0.02}

    args = argparse.Namespace(evaluate=DEFAULT_COMPARISON)
    compare = _comparison(build_parser("massprops train"), args, Config)
    assert "oracle" in DEFAULT_COMPARISON.split(",") and "oracle" not in compare
    assert compare == [s for s in DEFAULT_COMPARISON.split(",") if s != "oracle"]
    assert "the comparison leaves out the oracle: env_kwargs thrust_error=0.02" in (
        capsys.readouterr().err
    )
    Config.env_kwargs = {}
    assert _comparison(build_parser("massprops train"), args, Config) == (
        DEFAULT_COMPARISON.split(",")
    )
