"""``massprops sweep``: errors before any trial, the smoke sweep end to end on local Ray, and
an interrupted sweep whose trial continues from its last checkpoint."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from agents.config import load_train_config
from agents.train import train
from massprops.commands.sweep import main

REPO = Path(__file__).resolve().parents[3]
TINY = {
    "total_timesteps": 2048,
    "n_envs": 4,
    "checkpoint_freq": 0,
    "ppo": {"n_steps": 256, "batch_size": 256, "n_epochs": 2},
    "eval": {"freq": 1024, "n_episodes": 4},
}


def test_unreachable_address_fails_before_any_trial(tmp_path, capsys):
    out = tmp_path / "sweeps" / "smoke"
    with pytest.raises(SystemExit) as exit_info:
        main(["smoke", "--address", "127.0.0.1:1", "--out", str(out)])
    assert exit_info.value.code == 2
    assert "Ray address '127.0.0.1:1': no Ray cluster answers there" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["smoke", "--cpus-per-trial", "0"], "--cpus-per-trial 0"),
        (["no_such_sweep"], "no_such_sweep"),
        (["smoke", "--address", "here"], "expected HOST:PORT"),
        ([], "name a sweep file"),
        (["--resume", "no_such_folder"], "no such folder"),
    ],
)
def test_bad_arguments_are_argparse_errors_naming_them(argv, message, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err


def test_resume_of_a_folder_of_another_command_is_refused(tmp_path, capsys):
    folder = tmp_path / "run"
    folder.mkdir()
    (folder / "config.yaml").write_text("")
    (folder / "command.txt").write_text("massprops train\n")
    with pytest.raises(SystemExit) as exit_info:
        main(["smoke", "--resume", str(folder)])
    assert exit_info.value.code == 2
    assert "a folder of 'massprops train', not of 'massprops sweep'" in capsys.readouterr().err


@pytest.fixture(scope="module")
def local_ray():
    from agents.ray_cluster import connect

    connect(None, num_cpus=2)
    yield
    import ray

    ray.shutdown()


@pytest.mark.slow
def test_smoke_sweep_end_to_end(local_ray, tmp_path, capsys):
    # The old --storage (the parent of the sweep folder) still works, with a warning.
    assert main(["smoke", "--storage", str(tmp_path)]) == 0
    captured = capsys.readouterr()
    printed = captured.out
    assert "ppo.learning_rate=0.0003" in printed and "ppo.learning_rate=0.001" in printed
    assert "Ray overhead" in printed
    assert "--storage is deprecated" in captured.err
    assert "sweep: 0/2 trials" in captured.err and "sweep: 2/2 trials" in captured.err
    folder = tmp_path / "smoke"
    summary = json.loads((folder / "results.json").read_text())
    assert [p["seeds_done"] for p in summary["points"]] == [1, 1]
    assert all(t["done"] and t["error"] is None for t in summary["trials"])
    for point in summary["points"]:
        assert 0 < point["eps_I_mean"] < 100 and point["eps_I_sd"] == 0.0
        assert point["ratio_to_triple_mean"] == pytest.approx(
            point["eps_I_mean"] / point["triple_eps_I_median"]
        )
    assert 0 < summary["ray_overhead_fraction"] < 1
    for name in ("results.csv", "results.md", "curves.png", "massprops.json"):
        assert (folder / name).stat().st_size > 0
    # Every trial checkpoints what it needs to continue, its best model among it.
    for trial in summary["trials"]:
        run_dir = Path(trial["run_dir"])
        assert list(run_dir.parent.glob("checkpoint_*/best_model.zip"))
        assert list(run_dir.parent.glob("checkpoint_*/model.zip"))
        assert trial["resumed_from_timesteps"] == 0
    # best.yaml is the best point as a training config, and a trial is the same run as
    # massprops train with that config.
    best = load_train_config(folder / "best.yaml")
    chosen = summary["points"][summary["best_point"]]
    assert best.ppo.learning_rate == chosen["params"]["ppo.learning_rate"]
    assert chosen["ratio_to_triple_mean"] == min(
        p["ratio_to_triple_mean"] for p in summary["points"]
    )
    alone = tmp_path / "alone"
    train(best, alone)
    eps = float(np.load(alone / "evaluations.npz")["eps_I_median"][-1])
    assert eps == chosen["eps_I_mean"]
    # A finished sweep's folder is not overwritten by a new one.
    with pytest.raises(SystemExit):
        main(["smoke", "--out", str(folder)])
    assert "holds a sweep already" in capsys.readouterr().err


@pytest.mark.slow
def test_an_interrupted_trial_continues_from_its_last_checkpoint(local_ray, tmp_path):
    sweep = tmp_path / "interrupted.yaml"
    overrides = {**TINY, "total_timesteps": 8192, "eval": {"freq": 2048, "n_episodes": 4}}
    data = {"name": "interrupted", "base": "default", "seeds": 2, "max_concurrent": 1}
    sweep.write_text(yaml.safe_dump({**data, "overrides": overrides}))
    folder = tmp_path / "sweeps" / "interrupted"
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "PYTHONPATH": str(REPO)}
    env.pop("RAY_ADDRESS", None)
    process = subprocess.Popen(
        [sys.executable, "-m", "massprops", "sweep", str(sweep), "--out", str(folder)],
        cwd=REPO,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
    )
    deadline = time.monotonic() + 240

    # Ctrl-C once the second trial has reported a checkpoint (after 2048 of its 8192 steps)
    # and Tune's driver has taken the report in (its progress.csv has a row): the trial
    # writes the checkpoint's files before the driver registers them, and on a loaded
    # machine an interrupt between the two would leave nothing to resume from.
    def reported_checkpoint() -> bool:
        progress = list(folder.glob("point0_seed1_*/progress.csv"))
        return (
            bool(list(folder.glob("point0_seed1_*/checkpoint_*/model.zip")))
            and bool(progress)
            and len(progress[0].read_text().splitlines()) >= 2
        )

    while not reported_checkpoint():
        assert process.poll() is None, process.stdout.read()
        assert time.monotonic() < deadline, "the second trial did not checkpoint in time"
        time.sleep(0.2)
    process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=120)
    first = json.loads((folder / "results.json").read_text())
    assert sum(t["done"] for t in first["trials"]) == 1, output
    assert f"did not finish; continue with --resume {folder}" in output
    assert main(["--resume", str(folder), "--quiet"]) == 0  # the sweep from its folder
    resumed = json.loads((folder / "results.json").read_text())
    assert [t["done"] for t in resumed["trials"]] == [True, True]
    assert resumed["points"][0]["seeds_done"] == 2
    by_seed = {t["seed"]: t for t in resumed["trials"]}
    assert by_seed[0]["resumed_from_timesteps"] == 0  # finished before: not run again
    continued = by_seed[1]
    assert 2048 <= continued["resumed_from_timesteps"] < 8192 and continued["timesteps"] == 8192
    history = np.load(Path(continued["run_dir"]) / "evaluations.npz")
    assert history["timesteps"][0] == 2048  # the validations before the interruption stay
    assert history["timesteps"][-1] == 8192
