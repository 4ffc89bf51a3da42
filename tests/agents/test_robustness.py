"""``massprops robustness``: policies x estimators in each error world, same plants."""

import json

import numpy as np
import pytest

from agents.robustness import (
    POSTERIOR_ROW_KEYS,
    ROW_KEYS,
    SOURCES,
    format_tables,
    load_job,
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
        assert tuple(row) == ROW_KEYS + POSTERIOR_ROW_KEYS
        assert 0 <= row["converged_fraction"] <= 1
        assert row["posterior_I_median"] is None  # no estimator here has priors
        clean = _row(summary, row["policy"], row["estimator"], "clean")
        assert row["clean_eps_I_median"] == clean["eps_I_median"]
        assert row["clean_eps_shape_median"] == clean["eps_shape_median"]
        assert row["eps_R_median"] is None  # the inertia env
    json.dumps(summary, allow_nan=False)


def test_map_rows_carry_the_posterior_and_priors_set_apart_from_the_world():
    """``map``'s rows hold its posterior bounds, its errors over them, and its converged and
    white fractions. Its priors are the world's bounds by default (none in the clean world);
    ``priors="flight"`` gives it the flight preset's in every world, the clean one included,
    where the bound is then far above what it reaches (the calibration is in fact perfect)."""
    seeds = (100000, 4)
    worlds = ("clean", "flight")
    own = run_robustness(["triple"], INERTIA_ENV_ID, worlds, ("ml", "map"), seeds)
    flight = run_robustness(
        ["triple"], INERTIA_ENV_ID, worlds, ("ml", "map"), seeds, priors="flight"
    )
    for result in (own, flight):
        assert _row(result, "triple", "ml", "flight")["posterior_I_median"] is None
        row = _row(result, "triple", "map", "flight")
        assert 0.8 < row["posterior_I_median"] < 2.0 and 0.05 < row["posterior_shape_median"] < 1
        assert 0.3 < row["eps_I_over_posterior_rms"] < 3
        assert 0 <= row["white_fraction"] <= 1 and row["converged_fraction"] >= 0.75
        json.dumps(result, allow_nan=False)
    # In the flight world the world's bounds are the flight preset's: the same numbers there
    # (the clean columns differ: they are the clean world's, with its own priors).
    same = [k for k in ROW_KEYS + POSTERIOR_ROW_KEYS if not k.startswith("clean_")]
    a, b = _row(own, "triple", "map", "flight"), _row(flight, "triple", "map", "flight")
    assert {k: a[k] for k in same} == {k: b[k] for k in same}
    clean_own = _row(own, "triple", "map", "clean")
    clean_flight = _row(flight, "triple", "map", "clean")
    assert clean_flight["posterior_I_median"] > 20 * clean_own["posterior_I_median"]
    assert clean_flight["eps_I_over_posterior_rms"] < 0.2
    # the tables end with the bound beside the error, one line per map row
    lines = format_tables(own).splitlines()
    assert "RMS ε(I)/bound" in lines[-3]
    assert lines[-2].split()[:3] == ["triple", "map", "clean"]
    assert lines[-1].split()[:3] == ["triple", "map", "flight"]
    assert float(lines[-1].split()[3]) == pytest.approx(row["posterior_I_median"], rel=1e-2)
    with pytest.raises(ValueError, match="unknown error preset 'flihgt'"):
        run_robustness(["triple"], INERTIA_ENV_ID, worlds, ("map",), seeds, priors="flihgt")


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
    assert markdown.count("| policy | estimator |") == 3  # no estimator with priors: no bound
    assert "bound_I" not in text
    lines = target_lines(summary)
    assert any("ml_bias" in line and "bias_and_torques" in line for line in lines)


def test_parse_sources_orders_them_and_always_has_clean():
    assert parse_sources("flight,gyro_bias") == ("clean", "gyro_bias", "flight")
    assert parse_sources("paper") == ("clean",)
    assert set(SOURCES) >= set(SINGLE_SOURCE_PRESETS) | {"flight", "bias_and_torques"}
    with pytest.raises(ValueError, match="unknown error source 'gyro_drift'"):
        parse_sources("clean,gyro_drift")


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


ARGS = (
    ["triple", "single"],
    INERTIA_ENV_ID,
    ("clean", "gyro_bias"),
    ("lse", "ml_bias"),
    (100000, 3),
)


def test_an_interrupted_run_resumes_without_redoing_finished_jobs(tmp_path, monkeypatch):
    """A job that raises stops the run; the jobs finished before it are on disk, a resumed run
    computes only the others, and its summary is an uninterrupted run's, digit for digit."""
    import agents.robustness as robustness

    whole = run_robustness(*ARGS, out_dir=tmp_path / "whole")
    real, calls = robustness._run_world, []

    def crashing_on_the_third_job(spec, name, source, *rest):
        calls.append((name, source))
        if len(calls) == 3:
            raise RuntimeError("the machine went down")
        return real(spec, name, source, *rest)

    monkeypatch.setattr(robustness, "_run_world", crashing_on_the_third_job)
    folder = tmp_path / "interrupted"
    with pytest.raises(RuntimeError, match="went down"):
        run_robustness(*ARGS, out_dir=folder)
    finished = sorted((folder / "jobs").glob("*.npz"))
    assert [p.name for p in finished] == ["000-triple-clean.npz", "001-triple-gyro_bias.npz"]
    stamps = [p.stat().st_mtime_ns for p in finished]
    np.testing.assert_array_equal(
        load_job(finished[0], "triple", "clean")["lse"]["eps_I"],
        load_job(tmp_path / "whole" / "jobs" / finished[0].name, "triple", "clean")["lse"]["eps_I"],
    )
    calls.clear()
    with pytest.raises(ValueError, match="holds a robustness run already"):
        run_robustness(*ARGS, out_dir=folder)  # a second run into it must say --resume
    reported = []
    resumed = run_robustness(
        *ARGS, out_dir=folder, resume=True, progress=lambda *a: reported.append(a)
    )
    assert calls == [("single", "clean"), ("single", "gyro_bias")]  # only the unfinished ones
    assert [p.stat().st_mtime_ns for p in finished] == stamps
    assert resumed == whole
    assert reported[0] == (2, 4, "") and reported[-1][:2] == (4, 4)


def test_resume_refuses_other_settings_and_other_folders(tmp_path):
    folder = tmp_path / "run"
    run_robustness(["triple"], INERTIA_ENV_ID, ("clean",), ("lse",), (0, 2), out_dir=folder)
    with pytest.raises(ValueError, match="that run has seeds"):
        run_robustness(
            ["triple"], INERTIA_ENV_ID, ("clean",), ("lse",), (0, 3), out_dir=folder, resume=True
        )
    with pytest.raises(ValueError, match="no robustness run there to resume"):
        run_robustness(
            ["triple"],
            INERTIA_ENV_ID,
            ("clean",),
            ("lse",),
            (0, 2),
            out_dir=tmp_path / "empty",
            resume=True,
        )
    other = tmp_path / "sweep"
    other.mkdir()
    (other / "massprops.json").write_text('{"command": "sweep", "settings": {}}')
    with pytest.raises(ValueError, match="a folder of 'massprops sweep'"):
        run_robustness(
            ["triple"], INERTIA_ENV_ID, ("clean",), ("lse",), (0, 2), out_dir=other, resume=True
        )


def test_a_posterior_trained_policy_flies_the_clean_world_with_the_same_observation():
    from agents.robustness import world_kwargs
    from massprops_env.config import error_preset

    base = {**error_preset("flight"), "reward_mode": "posterior", "observe_estimator": True}
    clean, flight = world_kwargs(base, "clean"), world_kwargs(base, "flight")
    assert clean["reward_mode"] == "crlb" and flight["reward_mode"] == "posterior"
    # explicit priors keep the posterior reward in any world
    kept = world_kwargs({**base, "priors": "flight"}, "clean")
    assert kept["reward_mode"] == "posterior"


def test_the_reward_mode_leaves_the_observation_alone():
    from agents.robustness import world_kwargs
    from massprops_env.config import error_preset
    from massprops_env.vector_env import SaferVectorEnv

    base = {**error_preset("flight"), "reward_mode": "posterior", "observe_estimator": True}
    kwargs = world_kwargs(base, "flight")
    envs = [
        SaferVectorEnv(num_envs=2, **{**kwargs, "reward_mode": mode})
        for mode in ("posterior", "crlb")
    ]
    observations = [env.reset(seed=3)[0] for env in envs]
    actions = np.random.default_rng(0).integers(0, envs[0].single_action_space.n, (8, 2))
    for action in actions:
        np.testing.assert_array_equal(observations[0], observations[1])
        observations = [env.step(action)[0] for env in envs]
    np.testing.assert_array_equal(observations[0], observations[1])
