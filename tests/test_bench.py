"""``massprops bench``: the quick run's JSON, the reference and the compiled loops against
the core, and the command line."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from massprops_env import bench
from massprops_env.config import EnvConfig
from massprops_env.core.episodes import EpisodeBatch
from massprops_env.core.estimator import relative_error
from massprops_env.core.maneuvers import MANEUVERS
from massprops_env.core.params import inertia_to_theta
from massprops_env.core.safer import TABLE2_INERTIA

REQUIRED = (
    "single_steps_per_s",
    "vector_env_steps_per_s",
    "reference_steps_per_s",
    "single_over_reference",
    "compiled_floor_steps_per_s",
    "estimator_update_us",
    "ppo_env_time_fraction",
    "vector_env_4096_memory_mib",
)
TABLE2_THETA = inertia_to_theta(TABLE2_INERTIA)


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


def test_reference_agrees_with_the_core_on_a_noise_free_triple_spin_up():
    """Apples to apples: at the tolerances the bench uses, the plain reference's estimate,
    observations and return equal the core's, and both recover Table 2's inertia."""
    run = bench.triple_spin_up_estimates()
    assert len(run["core_rewards"]) == len(MANEUVERS["triple"].command_per_interval(1.0))
    diff = np.linalg.norm(run["reference"] - run["core"]) / np.linalg.norm(run["core"])
    assert diff < 1e-6
    np.testing.assert_allclose(run["true"], TABLE2_THETA)
    for name in ("core", "reference"):
        assert relative_error(run[name], TABLE2_THETA) < 1e-3  # percent
    np.testing.assert_allclose(run["reference_obs"], run["core_obs"], atol=1e-6)
    assert run["reference_rewards"].sum() == pytest.approx(run["core_rewards"].sum(), abs=1e-4)


def test_compiled_floor_loop_steps_exactly_as_the_engine():
    """The floor does the engine's per-step work: the same state after the same actions."""
    config = EnvConfig()
    engines = [EpisodeBatch(config, 1) for _ in range(2)]
    for engine in engines:
        engine.reset([0], [np.random.default_rng(3)])
    rows = MANEUVERS["triple"].command_per_interval(1.0)[:40]
    for row in rows:
        engines[0].step(np.array([row]))
    w_start = engines[1].estimator.w_prev[0].copy()
    assert bench._floor_loop(*bench._kernel_args(engines[1], rows), w_start) == 0
    for name in ("w_true", "theta_hat", "theta_sd", "cond", "score", "jet_seconds", "rates_obs"):
        np.testing.assert_array_equal(getattr(engines[1], name), getattr(engines[0], name))
    # Past the episode's end the loop resets the body and goes on.
    more = np.zeros(config.max_episode_steps - rows.size + 5, dtype=np.int64)
    assert bench._floor_loop(*bench._kernel_args(engines[1], more), w_start) == 1
    assert engines[1].steps[0] == 5


def test_compiled_estimator_loop_recovers_table_2():
    measured, start, moment = bench._triple_record(None, EnvConfig())
    args = bench._estimator_args(measured, start, moment, measured.shape[0], True, 0.02)
    bench._estimator_loop(*args)
    theta = args[-4]
    assert relative_error(theta, TABLE2_THETA) < 1e-3


def test_timing_restores_what_it_wraps():
    engine = EpisodeBatch(EnvConfig(), 1)
    totals: dict[str, float] = {}
    kernel = bench.episodes._step_serial
    with (
        bench._timing(engine, "reset", totals, "reset"),
        bench._timing(bench.episodes, "_step_serial", totals, "kernel"),
    ):
        engine.reset([0], [np.random.default_rng(0)])
        engine.step(np.array([1]))
    assert totals["reset"] > 0 and totals["kernel"] > 0
    assert "reset" not in vars(engine) and bench.episodes._step_serial is kernel


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--fast"], "unrecognized arguments: --fast"),
        (["--seed", "x"], "argument --seed: invalid int value: 'x'"),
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
        [sys.executable, "-m", "massprops_env.bench", "--help"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert "--quick" in done.stdout and "--json" in done.stdout and "--skip-ppo" in done.stdout


def test_massprops_bench_help_goes_through_the_cli(capsys):
    from massprops_env.cli import main

    with pytest.raises(SystemExit) as exit_info:
        main(["bench", "--help"])
    assert exit_info.value.code == 0
    assert "usage: massprops bench" in capsys.readouterr().out
