"""The flags every command shares: seeds, Ray addresses, deprecated aliases, env configs."""

import argparse
from pathlib import Path

import pytest

from massprops.arguments import (
    add_deprecated,
    add_deprecated_switch,
    add_env_arguments,
    add_plant_arguments,
    command_line,
    env_config,
    looks_like_ray_address,
    parse_seed_range,
    plants_choice,
    resolve_env,
    split_legacy_ray_address,
)


def test_seed_ranges_and_a_bare_count():
    assert parse_seed_range("100:200") == (100, 200)
    assert parse_seed_range("5") == (0, 5)
    assert parse_seed_range(" 7:1 ") == (7, 1)
    for bad in ("100:0", "0", "-1:3", "a:b", "1:2:3", "", "1.5"):
        with pytest.raises(ValueError, match="START:COUNT"):
            parse_seed_range(bad)


def test_ray_addresses_are_told_from_policy_names():
    for address in ("127.0.0.1:6379", "head:6379", "ray://head:10001", "auto", "local"):
        assert looks_like_ray_address(address), address
    for word in ("triple", "results/inertia", "runs/a:b", "head:", ":6379", "plan.json"):
        assert not looks_like_ray_address(word), word


def test_the_old_ray_address_form_becomes_the_new_one_with_a_warning(capsys):
    parser = argparse.ArgumentParser(prog="massprops evaluate")
    assert split_legacy_ray_address(parser, ["--ray", "triple", "coast"]) == [
        "--ray",
        "triple",
        "coast",
    ]
    assert capsys.readouterr().err == ""
    assert split_legacy_ray_address(parser, ["a", "--ray", "head:6379", "b"]) == [
        "a",
        "--ray",
        "--address",
        "head:6379",
        "b",
    ]
    assert split_legacy_ray_address(parser, ["--ray=auto"]) == ["--ray", "--address", "auto"]
    err = capsys.readouterr().err
    assert err.count("massprops evaluate: warning: --ray ADDRESS is deprecated") == 2


def test_a_deprecated_alias_stores_like_the_new_flag_and_names_it(capsys):
    parser = argparse.ArgumentParser(prog="demo")
    parser.add_argument("--out")
    parser.add_argument("--quiet", action="store_true")
    add_deprecated(parser, "--output", "--out", dest="out")
    add_deprecated_switch(parser, "--no-progress", "--quiet", dest="quiet")
    args = parser.parse_args(["--output", "x", "--no-progress"])
    assert (args.out, args.quiet) == ("x", True)
    err = capsys.readouterr().err
    assert "demo: warning: --output is deprecated and will be removed; use --out" in err
    assert "--no-progress is deprecated and will be removed; use --quiet" in err
    assert parser.parse_args([]).quiet is False and capsys.readouterr().err == ""
    assert "--output" not in parser.format_help()


def test_env_config_files_are_validated_and_laid_over_the_base(tmp_path, capsys):
    path = tmp_path / "world.yaml"
    path.write_text("env_id: MassProps/SaferInertia-v0\nenv_kwargs:\n  jet_budget: 12.0\n")
    overlay = env_config(str(path))
    assert overlay.env_id == "MassProps/SaferInertia-v0" and overlay.kwargs == {"jet_budget": 12.0}
    assert env_config("flight").kwargs["thrust_error"] == 0.05
    path.write_text("env_kwargs:\n  jet_budjet: 12.0\n")
    with pytest.raises(argparse.ArgumentTypeError, match="jet_budjet"):
        env_config(str(path))
    parser = argparse.ArgumentParser(prog="demo")
    add_env_arguments(parser, "the inertia env")
    args = parser.parse_args(["--env-config", "flight", "--env-kwarg", "thrust_error=0.01"])
    env_id, kwargs = resolve_env(
        parser, args, "MassProps/SaferInertia-v0", {"observe_estimator": True}
    )
    assert env_id == "MassProps/SaferInertia-v0"
    assert kwargs["observe_estimator"] is True  # the base's
    assert kwargs["jet_misalignment_deg"] == 1.0  # the file's
    assert kwargs["thrust_error"] == 0.01  # --env-kwarg over the file


def test_the_recorded_command_holds_paths_relative_to_the_working_directory(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    inside, outside = tmp_path / "runs" / "a", Path("/elsewhere/runs/b")
    text = command_line(
        "massprops train",
        ["default", "--out", str(inside), f"--json={inside}/s.json", "--resume", str(outside)],
    )
    assert text == (
        "massprops train default --out runs/a --json=runs/a/s.json --resume /elsewhere/runs/b"
    )


def test_the_plants_flag_sets_the_plant_and_the_spread_over_the_env_kwargs():
    assert plants_choice("population").kwargs() == {"plant": "population", "population_spread": 1.0}
    assert plants_choice("population:1.5").kwargs() == {
        "plant": "population",
        "population_spread": 1.5,
    }
    assert plants_choice("nominal").kwargs() == {"plant": "nominal"}
    assert plants_choice("configs/plants/example.yaml").plant == "configs/plants/example.yaml"
    for bad in ("population:x", "population:0.9", "populaton"):
        with pytest.raises(argparse.ArgumentTypeError):
            plants_choice(bad)
    parser = argparse.ArgumentParser(prog="demo")
    add_env_arguments(parser, "the inertia env")
    add_plant_arguments(parser)
    args = parser.parse_args(
        ["--env-kwarg", "plant=nominal", "--plants", "population:2", "--rate-shield"]
    )
    _, kwargs = resolve_env(parser, args, "MassProps/SaferInertia-v0", {"rate_shield": False})
    assert kwargs["plant"] == "population" and kwargs["population_spread"] == 2.0
    assert kwargs["rate_shield"] is True  # the flag over the base
    args = parser.parse_args(["--no-rate-shield"])
    _, kwargs = resolve_env(
        parser, args, "MassProps/SaferInertia-v0", {"rate_shield": True, "plant": "population"}
    )
    assert kwargs["rate_shield"] is False and kwargs["plant"] == "population"
