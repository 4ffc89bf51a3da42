"""``massprops robustness``: policies x estimators in each error world, same plants."""

import json

import numpy as np
import pytest

from agents.robustness import (
    ROW_KEYS,
    SOURCES,
    format_tables,
    main,
    parse_sources,
    run_robustness,
    target_lines,
)
from massprops_env.config import INERTIA_ENV_ID, SINGLE_SOURCE_PRESETS

SEEDS = (100000, 6)


@pytest.fixture(scope="module")
def summary():
    return run_robustness(
        ["triple", "single"],
        INERTIA_ENV_ID,
        ("clean", "gyro_bias", "bias_and_torques", "thrust_error"),
        ("lse", "ml", "ml_bias", "lse_commands"),
        SEEDS,
    )


def _row(summary, policy, estimator, source):
    (row,) = [
        r
        for r in summary["rows"]
        if (r["policy"], r["estimator"], r["source"]) == (policy, estimator, source)
    ]
    return row


def test_rows_follow_the_schema_and_carry_the_clean_values(summary):
    assert set(summary) == {"env_id", "seeds", "rows"}
    assert summary["seeds"] == list(SEEDS)
    assert len(summary["rows"]) == 2 * 4 * 4
    for row in summary["rows"]:
        assert tuple(row) == ROW_KEYS
        clean = _row(summary, row["policy"], row["estimator"], "clean")
        assert row["clean_eps_I_median"] == clean["eps_I_median"]
        assert row["clean_eps_shape_median"] == clean["eps_shape_median"]
        assert row["eps_R_median"] is None  # the inertia env
    json.dumps(summary, allow_nan=False)


def test_an_unmodelled_bias_hurts_the_ml_and_a_modelled_one_does_not(summary):
    """The same plants and noise with a gyro bias and Table 6's torques: plain ML degrades
    several times over; the ML that estimates both fits the same data as exactly as
    without them, so its estimate barely moves."""
    plain = _row(summary, "triple", "ml", "bias_and_torques")
    assert plain["eps_I_median"] > 3 * plain["clean_eps_I_median"]
    augmented = _row(summary, "triple", "ml_bias", "bias_and_torques")
    assert augmented["eps_I_median"] == pytest.approx(augmented["clean_eps_I_median"], rel=0.05)


def test_thrust_errors_leave_the_shape_to_the_command_estimator(summary):
    """A thrust error scales what the LSE is told the jets did: eps(I) grows by about the
    error, while the estimator of every command's moment keeps its shape and I^-1 m."""
    lse = _row(summary, "triple", "lse", "thrust_error")
    assert lse["eps_I_median"] > 3 * lse["clean_eps_I_median"]
    commands = _row(summary, "triple", "lse_commands", "thrust_error")
    assert commands["eps_shape_median"] < 2 * commands["clean_eps_shape_median"]
    assert commands["eps_Iinv_m_median"] < 2 * commands["clean_eps_Iinv_m_median"]
    assert commands["eps_Iinv_m_median"] < lse["eps_Iinv_m_median"]


def test_tables_and_targets_render(summary):
    text = format_tables(summary)
    for label in ("ε(I)", "ε(shape)", "ε(I⁻¹m)", "bias_and_torques", "lse_commands"):
        assert label in text
    markdown = format_tables(summary, markdown=True)
    assert markdown.count("| policy | estimator |") == 3
    lines = target_lines(summary)
    assert any("ml_bias" in line and "bias_and_torques" in line for line in lines)


def test_parse_sources_orders_them_and_always_has_clean():
    assert parse_sources("flight,gyro_bias") == ("clean", "gyro_bias", "flight")
    assert parse_sources("paper") == ("clean",)
    assert set(SOURCES) >= set(SINGLE_SOURCE_PRESETS) | {"flight", "bias_and_torques"}
    with pytest.raises(ValueError, match="unknown error source 'gyro_drift'"):
        parse_sources("clean,gyro_drift")


def test_cli_writes_json_markdown_and_heat_map(tmp_path, capsys):
    out = tmp_path / "robustness.json"
    code = main(
        [
            "triple", "--seeds", "100000:3", "--sources", "gyro_quantization",
            "--estimators", "lse,lse_bias", "--json", str(out),
            "--markdown", str(tmp_path / "r.md"), "--plot", str(tmp_path / "r.png"),
        ]
    )  # fmt: skip
    assert code == 0
    data = json.loads(out.read_text())
    assert {r["source"] for r in data["rows"]} == {"clean", "gyro_quantization"}
    assert (tmp_path / "r.png").stat().st_size > 10_000
    assert "ε(shape)" in (tmp_path / "r.md").read_text()
    assert "median ε(I) %" in capsys.readouterr().out
    # the same seeds give the same numbers
    main(["triple", "--seeds", "100000:3", "--sources", "gyro_quantization",
          "--estimators", "lse,lse_bias", "--json", str(tmp_path / "again.json")])  # fmt: skip
    assert json.loads((tmp_path / "again.json").read_text()) == data
    # a saved summary re-rendered, a few pairs only
    capsys.readouterr()
    assert main(["--from-json", str(out), "--pairs", "triple:lse_bias"]) == 0
    printed = capsys.readouterr().out
    assert "lse_bias" in printed and "triple  lse  " not in printed
    with pytest.raises(SystemExit):
        main(["--from-json", str(out), "--pairs", "triple:ml"])
    assert "no rows for triple:ml" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text('{"rows": []}')
    with pytest.raises(SystemExit):
        main(["--from-json", str(tmp_path / "bad.json")])
    assert "not a robustness summary" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--sources", "solar"], "unknown error source 'solar'"),
        (["--estimators", "ml,kalman"], "unknown estimator 'kalman'"),
        (["--seeds", "5"], "START:COUNT"),
        (["nonsense"], "unknown policy 'nonsense'"),
        (["--processes", "0"], "--processes 0"),
    ],
)
def test_bad_arguments_are_argparse_errors_naming_them(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_the_command_estimator_refuses_the_full_env():
    with pytest.raises(ValueError, match="lse_commands"):
        run_robustness(
            ["thrusting"], "MassProps/SaferMassProps-v0", ("clean",), ("lse_commands",), (0, 2)
        )


def test_same_plants_in_every_world():
    """Every world flies the same plants (the errors come after the plant in the draw)."""
    from agents.robustness import world_kwargs
    from massprops_env.vector_env import SaferVectorEnv

    base = SaferVectorEnv(num_envs=2, **world_kwargs({}, "clean"))
    flight = SaferVectorEnv(num_envs=2, **world_kwargs({}, "flight"))
    base.reset(seed=7)
    flight.reset(seed=7)
    np.testing.assert_array_equal(base.engine.inertia, flight.engine.inertia)
    assert flight.engine.errors[0] is not None and base.engine.errors[0] is None
