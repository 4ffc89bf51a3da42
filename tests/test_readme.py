"""The README's examples run and print what the README says they print, its commands are
CI's, and it stays a short page that points to the docs."""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
TEXT = README.read_text()
BLOCKS = re.findall(r"```python\n(.*?)```", TEXT, re.S)


def _run_blocks(blocks, capsys):
    """Run ``blocks`` in order in one namespace; each block's printed lines must be its own
    ``# ...`` comments, in order."""
    namespace: dict = {}
    for i, block in enumerate(blocks):
        exec(compile(block, f"README python block {i + 1}", "exec"), namespace)
        printed = capsys.readouterr().out.splitlines()
        said = [line[2:] for line in block.splitlines() if line.startswith("# ")]
        assert printed == said, f"block {i + 1} printed {printed}, the README says {said}"
    return namespace


def test_readme_has_the_quickstart_blocks():
    assert len(BLOCKS) >= 2
    assert "results/inertia_information" in BLOCKS[1] and '"ml"' in BLOCKS[1]


def test_readme_env_example_runs(capsys):
    namespace = _run_blocks(BLOCKS[:1], capsys)
    assert namespace["frame"].shape == (400, 640, 3)


@pytest.mark.slow
def test_readme_examples_run(capsys, monkeypatch):
    monkeypatch.chdir(ROOT)  # the examples open results/ relative to the checkout
    _run_blocks(BLOCKS, capsys)


def test_readme_commands_match_ci():
    ci = (ROOT / ".ci" / "run").read_text().splitlines()
    install_and_test = re.search(r"```bash\n(python -m pip install .*?)\n```", TEXT).group(1)
    assert "[test,docs]" in install_and_test and "pytest" in install_and_test
    for part in install_and_test.split(" && "):
        assert part in ci, part  # .ci/run runs each part of the README's command


def test_readme_main_job_installs_what_train_needs():
    try:
        import tomllib
    except ModuleNotFoundError:  # Python 3.10
        tomllib = pytest.importorskip("tomli")

    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    main_job = re.search(r"```bash\n(python -m pip install [^\n]*&& massprops train)\n```", TEXT)
    assert main_job, "the README's main-job command"
    extra = re.search(r'"\.\[(\w+)\]"', main_job.group(1)).group(1)
    assert any(r.startswith("stable-baselines3") for r in extras["optional-dependencies"][extra])


def test_readme_is_short_and_lists_every_subcommand_and_docs_page():
    from massprops.cli import SUBCOMMANDS

    assert len(TEXT.splitlines()) <= 250
    for name in SUBCOMMANDS:
        assert f"| `massprops {name}` |" in TEXT, name
    for page in sorted((ROOT / "docs").glob("*.md")):
        assert f"](docs/{page.name})" in TEXT, f"the README links no docs/{page.name}"
    for target in re.findall(r"\]\(((?:docs/)?[\w./-]+)\)", TEXT):
        assert (ROOT / target).exists(), f"the README links {target}, which does not exist"


def test_readme_leaderboard_rows_name_each_worlds_best_card_with_its_score():
    from agents.benchmark import load_cards
    from massprops_env.worlds import WORLDS

    section = TEXT[TEXT.index("## The leaderboard") :]
    rows = {
        match[0]: match[1]
        for match in re.findall(r"^\| `(Safer[A-Za-z]+-v\d+)` \| [A-Z]+ \| (.*)$", section, re.M)
    }
    cards = load_cards(ROOT / "results" / "benchmark")
    for env_id in WORLDS:
        held = [c for c in cards if c["world"]["env_id"] == env_id and c["score"] is not None]
        best = max(held, key=lambda c: c["score"])
        row = rows[env_id.split("/")[-1]]
        low, high = best["score_interval"]
        assert row.startswith(f"`{best['policy']['name']}`"), (env_id, row)
        assert f"{best['score']:.2f} [{low:.2f}, {high:.2f}]" in row, (env_id, row)
