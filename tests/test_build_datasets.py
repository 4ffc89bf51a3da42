"""``scripts/build_datasets.py``: the learned policy of each world is the leaderboard's best
learned one, and every dataset it plans flies the world's dataset seeds."""

from __future__ import annotations

import importlib.util
import json
import shutil
from pathlib import Path

from agents.benchmark import load_cards
from agents.dataset import default_seeds
from massprops_env.worlds import INERTIA_CREW_ID, INERTIA_ENV_ID, WORLDS

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location(
        "build_datasets", ROOT / "scripts" / "build_datasets.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_learned_policy_is_the_best_scored_run_folder_of_the_committed_cards():
    script = _script()
    for env_id in WORLDS:
        best = script.best_learned(env_id)
        learned = [
            c
            for c in load_cards(ROOT / "results" / "benchmark")
            if c["world"]["env_id"] == env_id and (ROOT / c["policy"]["spec"]).is_dir()
        ]
        if not learned:
            assert best is None
            continue
        top = max(c["score"] for c in learned)
        assert [c["score"] for c in learned if c["policy"]["spec"] == best] == [top]
        assert all(c["score"] <= top for c in learned)


def test_a_better_card_changes_the_choice_and_the_plan_flies_the_dataset_seeds(tmp_path):
    script = _script()
    cards = tmp_path / "cards"
    shutil.copytree(ROOT / "results" / "benchmark", cards)
    before = script.best_learned(INERTIA_CREW_ID, cards)
    other = next(
        path
        for path in sorted(cards.glob("*__SaferInertiaCrew-v0.json"))
        if (ROOT / json.loads(path.read_text())["policy"]["spec"]).is_dir()
        and json.loads(path.read_text())["policy"]["spec"] != before
    )
    card = json.loads(other.read_text())
    card["score"] = 99.0
    other.write_text(json.dumps(card))
    assert script.best_learned(INERTIA_CREW_ID, cards) == card["policy"]["spec"] != before
    planned = script.requests(tmp_path / "datasets", [INERTIA_ENV_ID], episodes=3)
    first = default_seeds(INERTIA_ENV_ID)[0]
    assert [r.seeds for r in planned] == [(first, 3)] * 3  # triple, the design, the learned
