"""Run folders know which command wrote them."""

import pytest

from agents.run_folder import (
    check_folder_command,
    folder_command,
    portable_config_path,
    portable_path,
    read_manifest,
    write_manifest,
)


def test_the_manifest_names_the_command_and_keeps_the_settings(tmp_path):
    write_manifest(tmp_path / "run", "robustness", {"seeds": [0, 2]})
    manifest = read_manifest(tmp_path / "run")
    assert manifest == {"command": "robustness", "settings": {"seeds": [0, 2]}}
    assert folder_command(tmp_path / "run") == "robustness"
    check_folder_command(tmp_path / "run", "robustness")
    message = "a folder of 'massprops robustness', not of 'massprops sweep'"
    with pytest.raises(ValueError, match=message):
        check_folder_command(tmp_path / "run", "sweep")


def test_folders_without_a_manifest_are_recognised_by_their_files(tmp_path):
    train = tmp_path / "train"
    train.mkdir()
    (train / "config.yaml").write_text("")
    (train / "command.txt").write_text("")
    assert folder_command(train) == "train"
    sweep = tmp_path / "sweep"
    sweep.mkdir()
    (sweep / "tuner.pkl").write_bytes(b"")
    assert folder_command(sweep) == "sweep"
    assert folder_command(tmp_path / "nothing") is None
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "massprops.json").write_text("{")
    with pytest.raises(ValueError, match="cannot read it as JSON"):
        read_manifest(tmp_path / "bad")


def test_recorded_paths_are_relative_to_the_checkout(tmp_path, monkeypatch):
    from agents.sweep import load_sweep
    from massprops_env.config import CONFIG_DIR

    assert portable_config_path(CONFIG_DIR / "train" / "default.yaml") == (
        "configs/train/default.yaml"
    )
    assert load_sweep("seeds").base_path == "configs/train/small_batch.yaml"
    monkeypatch.chdir(tmp_path)
    assert portable_path(tmp_path / "runs" / "x") == "runs/x"
    assert portable_path("/elsewhere/x") == "/elsewhere/x"
    assert portable_path("relative/x") == "relative/x"
