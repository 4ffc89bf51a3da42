"""``massprops benchmark``: its help, the errors it names before any work, a tiny run's cards,
and the references and leaderboard from a folder of cards."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from massprops.commands.benchmark import main
from massprops_env.worlds import INERTIA_ENV_ID

ROOT = Path(__file__).resolve().parents[3]


def _error(argv: list[str], capsys) -> str:
    with pytest.raises(SystemExit) as exit_info:
        main(argv)
    assert exit_info.value.code == 2
    return capsys.readouterr().err


def test_help_names_the_modes(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["--help"])
    assert exit_info.value.code == 0
    out = capsys.readouterr().out
    for flag in ("--world", "--episodes", "--references", "--leaderboard", "--quiet", "--force"):
        assert flag in out, flag


def test_bad_input_is_named_before_any_work(tmp_path, capsys):
    assert "unknown world id 'MassProps/Nowhere-v0'" in _error(
        ["triple", "--world", "MassProps/Nowhere-v0"], capsys
    )
    assert "unknown policy 'tripel'" in _error(["tripel"], capsys)
    assert "name a POLICY" in _error([], capsys)
    assert "--references-file" in _error(
        ["triple", "--references-file", str(tmp_path / "none.json")], capsys
    )
    existing = tmp_path / "cards"
    existing.mkdir()
    (existing / "triple__SaferInertia-v0.json").write_text("{}")
    err = _error(
        ["triple", "--world", INERTIA_ENV_ID, "--episodes", "2", "--out", str(existing)], capsys
    )
    assert "triple__SaferInertia-v0.json exists already" in err and "--force" in err
    (tmp_path / "cards.json").write_text("{}")
    err = _error(["triple", "--episodes", "2", "--json", str(tmp_path / "cards.json")], capsys)
    assert "exists already" in err


def test_a_tiny_run_writes_json_and_markdown_cards_and_shows_progress(tmp_path, capsys):
    out = tmp_path / "cards"
    argv = ["triple", "coast", "--world", INERTIA_ENV_ID, "--episodes", "3", "--out", str(out)]
    assert main([*argv, "--json", str(tmp_path / "all.json")]) == 0
    captured = capsys.readouterr()
    assert "benchmark: 0/2 cards" in captured.err and "benchmark: 2/2 cards" in captured.err
    cards = json.loads((tmp_path / "all.json").read_text())["cards"]
    assert [c["policy"]["name"] for c in cards] == ["triple", "coast"]
    triple = json.loads((out / "triple__SaferInertia-v0.json").read_text())
    assert triple == cards[0]
    assert triple["seeds"][1] == 3 and triple["held_out"] is False
    assert len(triple["episodes"]["eps_I"]) == 3
    assert cards[1]["propellant_median_jet_s"] == 0.0  # the coast fires nothing
    md = (out / "triple__SaferInertia-v0.md").read_text()
    assert md.startswith(f"# triple in {INERTIA_ENV_ID}") and "median ε(I)" in md
    assert "median ε(I)" in captured.out
    # the same run again is refused without --force, and reproduces the card with it
    assert "exists already" in _error(argv, capsys)
    assert main([*argv, "--force", "--quiet"]) == 0
    assert json.loads((out / "triple__SaferInertia-v0.json").read_text()) == triple
    assert capsys.readouterr().err == ""


def test_a_name_reports_a_policy_and_a_card_of_another_policy_is_never_replaced(tmp_path, capsys):
    out = tmp_path / "cards"
    argv = ["triple", "--world", INERTIA_ENV_ID, "--episodes", "2", "--out", str(out)]
    assert main([*argv, "--name", "paper_triple", "--quiet"]) == 0
    card = json.loads((out / "paper_triple__SaferInertia-v0.json").read_text())
    assert card["policy"] == {"name": "paper_triple", "spec": "triple"}
    # another policy under that name would replace the card: refused, --force or not
    other = ["single", *argv[1:], "--name", "paper_triple", "--force"]
    err = _error(other, capsys)
    assert "holds the card of 'triple', not of 'single'" in err and "--name" in err
    assert "one name per policy" in _error([*argv, "--name", "a", "--name", "b"], capsys)
    assert "letters, digits" in _error([*argv, "--name", "my triple"], capsys)
    assert "built-in policy" in _error(["single", *argv[1:], "--name", "triple"], capsys)


def test_references_and_leaderboard_from_a_folder_of_the_committed_cards(tmp_path, capsys):
    cards = tmp_path / "cards"
    shutil.copytree(ROOT / "results" / "benchmark", cards)
    (cards / "references.json").unlink()
    page = tmp_path / "leaderboard.md"
    assert main(["--references", "--leaderboard", str(page), "--out", str(cards)]) == 0
    committed = ROOT / "results" / "benchmark" / "references.json"
    assert json.loads((cards / "references.json").read_text()) == json.loads(committed.read_text())
    assert page.read_text() == (ROOT / "docs" / "leaderboard.md").read_text()
    assert f"{INERTIA_ENV_ID}: e_triple" in capsys.readouterr().out
