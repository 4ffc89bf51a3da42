"""``massprops dataset``: a dataset written and loaded back, its progress and summary, and the
errors named before any work."""

import json

import minari
import pytest

from agents.dataset import default_seeds
from massprops.commands.dataset import main
from massprops_env.worlds import INERTIA_ENV_ID


def test_writes_a_dataset_on_the_worlds_dataset_seeds(tmp_path, capsys, monkeypatch):
    out = tmp_path / "datasets"
    args = ["triple", "--world", INERTIA_ENV_ID, "--episodes", "2", "--ref-max", "single"]
    assert main([*args, "--out", str(out), "--json", str(tmp_path / "s.json")]) == 0
    captured = capsys.readouterr()
    dataset_id = "massprops/saferinertia/triple-v0"
    assert f"wrote {dataset_id}: 2 episodes" in captured.out
    # two rollouts (the triple is its own ref_min policy), progress on stderr
    assert "dataset: 0/2 rollouts" in captured.err and "dataset: 2/2 rollouts" in captured.err
    summary = json.loads((tmp_path / "s.json").read_text())
    first = default_seeds(INERTIA_ENV_ID)[0]
    assert summary["seeds"] == [first, 2] and summary["ref_max"] == "single"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    dataset = minari.load_dataset(dataset_id)
    assert dataset.total_episodes == 2 and dataset.total_steps == summary["total_steps"]
    seeds = [m["seed"] for m in dataset.storage.get_episode_metadata(dataset.episode_indices)]
    assert seeds == [first, first + 1]
    assert dataset.storage.metadata["ref_max_score"] == pytest.approx(summary["ref_max_score"])
    # the same dataset again is refused, and names where it is
    with pytest.raises(SystemExit) as exit_info:
        main([*args, "--out", str(out), "--quiet"])
    assert exit_info.value.code == 2
    assert "exists already" in capsys.readouterr().err


@pytest.mark.parametrize(
    "argv, message",
    [
        (["triple", "--world", "MassProps/SaferInertai-v0"], "did you mean"),
        (["tripel", "--world", INERTIA_ENV_ID], "unknown policy 'tripel'"),
        (["triple", "--world", INERTIA_ENV_ID, "--episodes", "0"], "positive integer"),
        (["triple", "--world", INERTIA_ENV_ID, "--seeds", "0:5", "--episodes", "6"], "more than"),
        (["triple", "--world", INERTIA_ENV_ID, "--ref-max", "triple"], "ref_min policy"),
        (["triple", "--world", INERTIA_ENV_ID, "--dataset-id", "x"], "NAMESPACE/NAME-vN"),
        (["triple"], "--world"),
    ],
)
def test_bad_input_is_an_error_before_any_work(argv, message, tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main([*argv, "--out", str(tmp_path / "datasets")])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "datasets").exists()
