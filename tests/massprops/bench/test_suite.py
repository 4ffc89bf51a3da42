"""``massprops bench``: the quick run's JSON and the command line."""

import json
import math
import subprocess
import sys

import pytest

from massprops.commands import bench

REQUIRED = (
    "single_steps_per_s",
    "vector_env_steps_per_s",
    "reference_steps_per_s",
    "single_over_reference",
    "compiled_floor_steps_per_s",
    "estimator_update_us",
    "ppo_env_time_fraction",
    "vector_env_4096_memory_mib",
    "information_step_cost_ratio",
    "posterior_step_cost_ratio",
    "ml_fit_ms",
    "map_fit_ms",
)


@pytest.mark.slow
def test_quick_run_writes_every_required_key_as_a_finite_positive_number(tmp_path, capsys):
    path = tmp_path / "new" / "bench.json"  # the directory is created
    assert bench.main(["--quick", "--json", str(path)]) == 0
    data = json.loads(path.read_text())
    assert set(REQUIRED) <= set(data)
    assert set(data["vector_env_steps_per_s"]) == {"1", "16", "256", "1024"}
    values = [data[k] for k in REQUIRED if k != "vector_env_steps_per_s"]
    values += list(data["vector_env_steps_per_s"].values())
    values += [data["estimator_update_python_us"], data["ppo_steps_per_s"]]
    for value in values:
        assert isinstance(value, float) and math.isfinite(value) and value > 0, value
    assert 0 < data["ppo_env_time_fraction"] < 1
    assert data["single_over_reference"] == pytest.approx(
        data["single_steps_per_s"] / data["reference_steps_per_s"]
    )
    assert data["machine"]["cpu_count"] >= 1 and data["machine"]["versions"]["numba"]
    assert set(data["targets"]) >= {"single_over_reference", "ppo_env_time_fraction"}
    out = capsys.readouterr().out
    assert "single env / reference" in out and "Where the time goes" in out
    assert ("PASS" in out or "MISS" in out) and "numba threading layer" in out


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--fast"], "unrecognized arguments: --fast"),
        (["--seed", "x"], "argument --seed: invalid int value: 'x'"),
        (["--train-config", "defualt"], "--train-config: unknown train config 'defualt'"),
    ],
)
def test_bad_arguments_are_argparse_errors(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        bench.main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_json_path_whose_directory_cannot_be_created_is_an_argparse_error(tmp_path, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--quick", "--json", str(blocker / "sub" / "bench.json")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--json" in err and "cannot create its directory" in err
    with pytest.raises(SystemExit) as exit_info:
        bench.main(["--json", str(tmp_path)])
    assert exit_info.value.code == 2
    assert "is a directory" in capsys.readouterr().err


def test_module_help_runs():
    done = subprocess.run(
        [sys.executable, "-m", "massprops.bench", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "--quick" in done.stdout and "--json" in done.stdout and "--skip-ppo" in done.stdout


def test_massprops_bench_help_goes_through_the_cli(capsys):
    from massprops.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "--help"])
    assert exit_info.value.code == 0
    assert "usage: massprops bench" in capsys.readouterr().out
