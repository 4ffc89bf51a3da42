"""`massprops.reproduce`: the paper's targets, the JSON contract, progress and the seeds (the
command line: tests/massprops/commands/test_reproduce.py)."""

import json
import math

import pytest

from massprops.commands.reproduce import main
from massprops.reproduce import (
    BIAS_CASES,
    CASE_NAMES,
    INFORMATION_CASES,
    REPRODUCTION_STEPS,
    format_table,
    run_reproduction,
)

NOISE_FREE_KEYS = {"eps_I": float, "eps_R": (float, type(None)), "cond": float}
NOISE_KEYS = {
    "eps_I_median": float,
    "eps_I_p10": float,
    "eps_I_p90": float,
    "eps_R_median": (float, type(None)),
    "cond_median": float,
    "n_seeds": int,
}

INFORMATION_KEYS = {
    "crlb_I": float,
    "crlb_R": (float, type(None)),
    "eps_I_lse_median": float,
    "eps_I_bc_median": float,
    "eps_I_ml_median": float,
    "eps_I_ml_rms": float,
    "eps_R_ml_median": (float, type(None)),
    "eps_R_ml_rms": (float, type(None)),
    "ml_converged_fraction": float,
}


@pytest.fixture(scope="module")
def results():
    return run_reproduction(n_seeds=200)


def _case(results, name):
    return results["cases"][name]


# -- the paper's targets ---------------------------------------------------------------------


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "paper_eps"), [("1d", 0.3), ("3d", 0.3), ("4d", 0.04), ("7d", 0.1)]
)
def test_noise_free_inertia_error_is_at_most_the_papers(results, name, paper_eps):
    assert _case(results, name)["eps_I"] <= paper_eps


@pytest.mark.slow
def test_noise_free_thrusting_recovers_the_com_at_least_as_well_as_the_paper(results):
    assert _case(results, "7d")["eps_R"] <= 0.04  # Table 5


@pytest.mark.slow
def test_coast_only_noise_free_case_is_reported_rank_deficient(results):
    case = _case(results, "2d")
    assert case["rank_deficient"]
    assert case["smallest_singular_value_ratio"] < 1e-7
    assert "meaningless (rank-deficient)" in format_table(results)
    for name in ("1d", "3d", "4d", "7d"):
        assert not _case(results, name)["rank_deficient"]


@pytest.mark.slow
@pytest.mark.parametrize(
    ("name", "key", "paper", "tolerance"),
    [
        ("1d", "cond", 6000.0, 0.25),  # the text: "from 6000 to 88e6"
        ("3d", "cond", 25.75, 0.10),
        ("1n", "cond_median", 112.04, 0.10),
    ],
)
def test_condition_numbers_are_near_the_papers(results, name, key, paper, tolerance):
    assert abs(_case(results, name)[key] / paper - 1.0) <= tolerance


@pytest.mark.slow
def test_noise_medians_meet_the_targets(results):
    for name in ("1n", "2n"):  # biased by the noise that supplies the excitation
        assert 20.0 <= _case(results, name)["eps_I_median"] <= 50.0
    assert _case(results, "3n")["eps_I_median"] <= 3.0
    assert _case(results, "4n")["eps_I_median"] <= 1.5
    assert _case(results, "7n")["eps_I_median"] <= 5.0
    assert _case(results, "7n")["eps_R_median"] <= 5.0


@pytest.mark.slow
def test_bias_compensation_cuts_thrusting_errors_fivefold_and_does_not_hurt_triple(results):
    bias = results["bias_compensated"]
    assert bias["7n"]["n_seeds"] >= 200 and bias["7n"]["trusted"] and bias["4n"]["trusted"]
    plain_7n = _case(results, "7n")
    assert bias["7n"]["eps_I_median"] * 5 <= plain_7n["eps_I_median"]
    assert bias["7n"]["eps_R_median"] * 5 <= plain_7n["eps_R_median"]
    assert bias["7n"]["ratio_eps_I"] >= 5 and bias["7n"]["ratio_eps_R"] >= 5
    assert bias["4n"]["eps_I_median"] <= _case(results, "4n")["eps_I_median"]
    assert bias["3n"]["trusted"] and bias["3n"]["ratio_eps_I"] > 1.0


@pytest.mark.slow
def test_single_spin_up_compensation_is_flagged_untrusted(results):
    one = results["bias_compensated"]["1n"]
    assert not one["trusted"] and one["compensated_fraction"] == 0.0
    assert one["information_retained_median"] < one["trust_threshold"]
    assert one["eps_I_median"] == _case(results, "1n")["eps_I_median"]  # plain LSE reported
    assert "untrusted: noise supplies the excitation, plain LSE reported" in format_table(results)


@pytest.mark.slow
@pytest.mark.slow
@pytest.mark.parametrize("name", INFORMATION_CASES)
def test_ml_is_efficient_on_the_reproduction_cases(results, name):
    """The information issue's target: ML's RMS eps within 1.25x the bound (one plant, 200
    seeds), converged on every seed, and far below the paper's LSE where the noise biases it."""
    info = results["information"][name]
    assert info["ml_converged_fraction"] == 1.0
    assert info["eps_I_ml_rms"] <= 1.25 * info["crlb_I"]
    if info["crlb_R"] is not None:
        assert info["eps_R_ml_rms"] <= 1.25 * info["crlb_R"]
    assert info["eps_I_ml_median"] < info["eps_I_lse_median"] / 5


def test_table_prints_every_case_beside_the_paper(results):
    table = format_table(results)
    lines = table.splitlines()
    for name in CASE_NAMES:
        assert any(line.startswith(f"{name} ") for line in lines), name
    for paper_value in ("~6000", "112.04", "88e6", "112.16", "25.75", "26.05", "3623.2"):
        assert paper_value in table
    assert "matches Table 1 exactly" in table
    assert "about the origin it\ndiffers" in table
    assert "The information limit" in table and "untrusted (= LSE)" in table
    rows = [row for row in results["table1"] if row["origin_paper"] is not None]
    assert rows and all(row["cm_model"] == pytest.approx(row["cm_paper"]) for row in rows)
    assert any(row["origin_model"] != pytest.approx(row["origin_paper"], abs=1e-3) for row in rows)


# -- JSON and CLI ----------------------------------------------------------------------------


def _assert_finite(value, where="json"):
    if isinstance(value, dict):
        for key, item in value.items():
            _assert_finite(item, f"{where}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _assert_finite(item, f"{where}[{i}]")
    elif isinstance(value, float):
        assert math.isfinite(value), where


def _assert_types(entry, keys, where):
    for key, kind in keys.items():
        assert key in entry, f"{where} lacks {key}"
        assert isinstance(entry[key], kind) and not isinstance(entry[key], bool), (where, key)


@pytest.mark.slow
def test_json_has_the_required_structure_and_the_same_numbers(tmp_path, results, capsys):
    path = tmp_path / "not" / "yet" / "there" / "results.json"
    assert main(["--json", str(path)]) == 0
    printed = capsys.readouterr().out
    assert "1d " in printed and "gyro perfect" in printed  # the flight world's table
    text = path.read_text()
    assert "NaN" not in text and "Infinity" not in text
    data = json.loads(text)
    assert set(data["cases"]) == set(CASE_NAMES)
    for name in CASE_NAMES:
        keys = NOISE_FREE_KEYS if name.endswith("d") else NOISE_KEYS
        _assert_types(data["cases"][name], keys, name)
    assert {"4n", "7n"} <= set(data["bias_compensated"]) == set(BIAS_CASES)
    for name in BIAS_CASES:
        _assert_types(data["bias_compensated"][name], NOISE_KEYS, f"bias {name}")
    assert isinstance(data["cases"]["7d"]["eps_R"], float)
    assert isinstance(data["cases"]["7n"]["eps_R_median"], float)
    assert data["cases"]["1d"]["eps_R"] is None and data["cases"]["1n"]["eps_R_median"] is None
    assert data["cases"]["1n"]["n_seeds"] == 200
    assert set(data["information"]) == set(INFORMATION_CASES)
    for name in INFORMATION_CASES:
        _assert_types(data["information"][name], INFORMATION_KEYS, f"information {name}")
    assert isinstance(data["information"]["7n"]["crlb_R"], float)
    assert data["information"]["4n"]["crlb_R"] is None
    assert data["information"]["4n"]["eps_R_ml_median"] is None
    assert set(data["flight"]) == {"triple", "thrusting"}
    for row in data["flight"].values():
        assert set(row) == {"crlb_I", "jets_fired", "flight", "gyro perfect", "jets perfect"}
    _assert_finite(data)
    assert data == results  # the JSON holds exactly the numbers run_reproduction returns


def test_same_seeds_give_the_same_numbers():
    assert run_reproduction(n_seeds=5) == run_reproduction(n_seeds=5)


def test_progress_names_every_maneuver_and_case_and_other_seeds_give_other_numbers():
    calls = []
    first = run_reproduction(n_seeds=3, progress=lambda *a: calls.append(a))
    assert calls[0] == (0, REPRODUCTION_STEPS, "")
    assert [c[0] for c in calls] == list(range(REPRODUCTION_STEPS + 1))
    labels = " ".join(c[2] for c in calls)
    assert all(f"case {n}" in labels for n in ("1", "2", "3", "4", "7"))
    assert "triple maneuver flown" in labels
    assert run_reproduction(n_seeds=3, first_seed=0) == first
    later = run_reproduction(n_seeds=3, first_seed=3)
    assert later["cases"]["4n"] != first["cases"]["4n"]  # other noise
    assert later["cases"]["4d"] == first["cases"]["4d"]  # the same noise-free case
    with pytest.raises(ValueError, match="first_seed"):
        run_reproduction(n_seeds=3, first_seed=-1)


def test_a_plain_import_leaves_matplotlib_out():
    import subprocess
    import sys

    check = "import sys, massprops.reproduce; print('matplotlib' in sys.modules)"
    imported = subprocess.run(
        [sys.executable, "-c", check], capture_output=True, text=True, timeout=120
    )
    assert imported.stdout.strip() == "False", imported.stderr


def test_the_flight_world_bounds_say_what_a_calibration_buys():
    """Known gyro calibration lowers the shape bound, known jets the inertia bound; a maneuver
    whose impulse spreads over more jets (thrusting: 10) averages more of the thrust prior
    than the triple spin-up (6 jets); every bound is far above the clean one."""
    from massprops.reproduce import flight_world_bounds

    triple, thrusting = flight_world_bounds("triple"), flight_world_bounds("thrusting")
    assert triple["flight"]["posterior_I"] == pytest.approx(1.26, rel=0.15)  # the note's
    assert triple["flight"]["posterior_shape"] == pytest.approx(0.142, rel=0.15)
    for row in (triple, thrusting):
        flight = row["flight"]
        assert row["gyro perfect"]["posterior_shape"] < 0.5 * flight["posterior_shape"]
        assert row["jets perfect"]["posterior_I"] < 0.5 * flight["posterior_I"]
        assert flight["posterior_I"] > 10 * row["crlb_I"]
    assert thrusting["jets_fired"] > triple["jets_fired"] == 6
    assert thrusting["flight"]["posterior_I"] < 0.9 * triple["flight"]["posterior_I"]
