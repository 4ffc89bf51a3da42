"""``massprops robustness``: the run folder and its outputs, progress, resume (also after a
killed process), Ray, re-rendering a saved summary, errors."""

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from massprops.commands.robustness import main

REPO = Path(__file__).resolve().parents[3]
SMALL = [
    "triple",
    "--seeds",
    "100000:3",
    "--sources",
    "gyro_quantization",
    "--estimators",
    "lse,lse_bias",
]


def test_writes_its_folder_and_shows_progress_then_re_renders_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*SMALL, "--out", str(out), "--json", str(tmp_path / "rows.json")]) == 0
    captured = capsys.readouterr()
    assert "median ε(I) %" in captured.out
    assert "robustness: 0/2 jobs" in captured.err and "robustness: 2/2 jobs" in captured.err
    assert f"--resume {out}" in captured.err
    data = json.loads((out / "robustness.json").read_text())
    assert data == json.loads((tmp_path / "rows.json").read_text())
    assert {r["source"] for r in data["rows"]} == {"clean", "gyro_quantization"}
    assert (out / "heatmap.png").stat().st_size > 10_000
    assert "ε(shape)" in (out / "robustness.md").read_text()
    assert len(list((out / "jobs").glob("*.npz"))) == 2
    # the same seeds give the same numbers
    assert main([*SMALL, "--out", str(tmp_path / "again"), "--quiet"]) == 0
    assert json.loads((tmp_path / "again" / "robustness.json").read_text()) == data
    # a saved summary re-rendered, a few pairs only
    capsys.readouterr()
    assert main(["--from-json", str(out / "robustness.json"), "--pairs", "triple:lse_bias"]) == 0
    printed = capsys.readouterr().out
    assert "lse_bias" in printed and "triple  lse  " not in printed
    with pytest.raises(SystemExit):
        main(["--from-json", str(out / "robustness.json"), "--pairs", "triple:ml"])
    assert "no rows for triple:ml" in capsys.readouterr().err
    (tmp_path / "bad.json").write_text('{"rows": []}')
    with pytest.raises(SystemExit):
        main(["--from-json", str(tmp_path / "bad.json")])
    assert "not a robustness summary" in capsys.readouterr().err


def test_the_old_output_flags_still_write_and_warn(tmp_path, capsys):
    assert (
        main(
            [
                *SMALL,
                "--out",
                str(tmp_path / "run"),
                "--quiet",
                "--markdown",
                str(tmp_path / "r.md"),
                "--plot",
                str(tmp_path / "r.png"),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "--markdown is deprecated" in err and "--out DIR (DIR/robustness.md)" in err
    assert "--plot is deprecated" in err
    assert (tmp_path / "r.md").read_text() == (tmp_path / "run" / "robustness.md").read_text()
    assert (tmp_path / "r.png").stat().st_size > 10_000


def test_resume_takes_the_settings_of_the_run_and_refuses_others(tmp_path, capsys):
    out = tmp_path / "run"
    assert main([*SMALL, "--out", str(out), "--quiet"]) == 0
    first = json.loads((out / "robustness.json").read_text())
    (out / "robustness.json").unlink()
    assert main(["--resume", str(out)]) == 0  # nothing left to do but the outputs
    assert "2 of 2 jobs finished before: resuming" in capsys.readouterr().err
    assert json.loads((out / "robustness.json").read_text()) == first
    with pytest.raises(SystemExit) as exit_info:
        main(["--resume", str(out), "--seeds", "100000:4"])
    assert exit_info.value.code == 2
    assert "that run has seeds [100000, 3]" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*SMALL, "--out", str(out)])
    assert "holds a robustness run already" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: None, "no such folder"),
        (lambda d: d.mkdir(), "no manifest"),
        (
            lambda d: (d.mkdir(), (d / "massprops.json").write_text('{"command": "sweep"}')),
            "a folder of 'massprops sweep', not of 'massprops robustness'",
        ),
        (
            lambda d: (
                d.mkdir(),
                (d / "config.yaml").write_text(""),
                (d / "command.txt").write_text(""),
            ),
            "not a run folder of 'massprops robustness'",
        ),
    ],
    ids=["missing", "empty", "sweep", "training-run"],
)
def test_resume_of_a_folder_that_is_no_robustness_run_is_an_error(tmp_path, make, message, capsys):
    folder = tmp_path / "folder"
    make(folder)
    with pytest.raises(SystemExit) as exit_info:
        main(["--resume", str(folder)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--sources", "solar"], "unknown error source 'solar'"),
        (["--estimators", "ml,kalman"], "unknown estimator 'kalman'"),
        (["--seeds", "5:0"], "START:COUNT"),
        (["nonsense"], "unknown policy 'nonsense'"),
        (["--processes", "0"], "--processes"),
        (["--env-config", "fligth"], "did you mean 'flight'"),
        (["--env-kwarg", "jet_budjet=3"], "unknown env kwarg 'jet_budjet'"),
        (["--ray", "--address", "127.0.0.1:1"], "no Ray cluster answers there"),
        (["--ray", "--address", "somewhere"], "expected HOST:PORT"),
        (["--address", "127.0.0.1:1"], "add --ray"),
        (["triple", "--pairs", "triple:kalman"], "not a pair of this run"),
        (["triple", "--priors", "fligth"], "--priors: unknown error preset 'fligth' (did you"),
    ],
)
def test_bad_arguments_are_argparse_errors_naming_them(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--out", str(tmp_path / "run")])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert message in err and "robustness: 0/" not in err  # before any work


@pytest.mark.slow
def test_a_killed_run_talks_within_30_s_and_resumes_to_the_same_summary(tmp_path):
    """The command in a process of its own: progress on stderr at once, a job file as each
    job ends; killed after the first, it resumes to an uninterrupted run's summary."""
    argv = ["triple", "--seeds", "100000:4", "--estimators", "lse,ml", "--processes", "1"]
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}
    started = time.monotonic()
    process = subprocess.Popen(
        [sys.executable, "-m", "massprops", "robustness", *argv, "--out", str(out)],
        cwd=REPO,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        text=True,
    )
    lines: list[tuple[float, str]] = []
    reader = threading.Thread(
        target=lambda: lines.extend((time.monotonic() - started, line) for line in process.stderr),
        daemon=True,
    )
    reader.start()
    try:
        deadline = started + 240
        while not list((out / "jobs").glob("*.npz")):
            assert process.poll() is None, lines
            assert time.monotonic() < deadline, "no job finished in time"
            time.sleep(0.05)
        process.send_signal(signal.SIGKILL)
    finally:
        process.wait(timeout=60)
    reader.join(timeout=10)
    assert lines and lines[0][0] < 30, lines[:3]
    assert any("robustness: 0/12 jobs" in line for _, line in lines)
    finished = {p.name: p.stat().st_mtime_ns for p in (out / "jobs").glob("*.npz")}
    assert 1 <= len(finished) < 12
    assert main(["--resume", str(out), "--quiet"]) == 0
    assert {
        p.name: p.stat().st_mtime_ns for p in (out / "jobs").glob("*.npz") if p.name in finished
    } == finished
    assert len(list((out / "jobs").glob("*.npz"))) == 12
    assert main([*argv, "--out", str(tmp_path / "whole"), "--quiet"]) == 0
    resumed = json.loads((out / "robustness.json").read_text())
    assert resumed == json.loads((tmp_path / "whole" / "robustness.json").read_text())


@pytest.mark.slow
def test_ray_tasks_give_the_numbers_of_a_serial_run(tmp_path, monkeypatch, capsys):
    import ray

    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    argv = [
        "triple",
        "single",
        "--seeds",
        "100000:3",
        "--sources",
        "gyro_bias",
        "--estimators",
        "lse,ml",
        "--quiet",
    ]
    assert main([*argv, "--out", str(tmp_path / "serial")]) == 0
    try:
        assert main([*argv, "--ray", "--out", str(tmp_path / "ray")]) == 0
    finally:
        ray.shutdown()
    serial, on_ray = (
        (tmp_path / name / "robustness.json").read_text() for name in ("serial", "ray")
    )
    assert serial == on_ray and len(json.loads(on_ray)["rows"]) == 2 * 2 * 2


def test_plants_and_the_rate_shield_reach_every_world(tmp_path, capsys):
    plants = "configs/plants/example.yaml"
    out = tmp_path / "run"
    assert (
        main(
            [
                "triple",
                "--seeds",
                "0:3",
                "--sources",
                "aero_drag",
                "--estimators",
                "lse",
                "--plants",
                plants,
                "--rate-shield",
                "--out",
                str(out),
                "--quiet",
            ]
        )
        == 0
    )
    settings = json.loads((out / "massprops.json").read_text())["settings"]
    assert settings["env_kwargs"]["plant"] == plants and settings["env_kwargs"]["rate_shield"]
    bad = tmp_path / "bad.yaml"
    bad.write_text("plants:\n  - inertia: [[1, 0, 0], [0, 1, 0], [0, 0, 5]]\n    com: [0, 0, 0]\n")
    with pytest.raises(SystemExit) as exit_info:
        main(["triple", "--plants", str(bad), "--out", str(tmp_path / "never")])
    assert exit_info.value.code == 2
    assert "triangle inequality" in capsys.readouterr().err
    assert not (tmp_path / "never").exists()
