"""The benchmark suite: the quick run's JSON and report (its command line:
tests/massprops/commands/test_bench.py)."""

import json
import math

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
