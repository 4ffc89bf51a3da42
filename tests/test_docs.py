"""The docs site builds with ``mkdocs build --strict`` (no broken link, anchor or reference),
and the build hooks put into it what they promise: every subcommand's help, every module of
the API packages, the committed figures and tables."""

import re
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def site(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("site")
    result = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(out)],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=600,
        env={**__import__("os").environ, "NO_MKDOCS_2_WARNING": "1"},
    )
    assert result.returncode == 0, f"mkdocs build --strict failed:\n{result.stderr[-6000:]}"
    assert "WARNING" not in result.stderr, result.stderr[-6000:]
    return out


def _page(site: Path, name: str) -> str:
    return (site / name / "index.html").read_text()


def test_every_docs_page_is_built(site):
    for page in sorted((ROOT / "docs").rglob("*.md")):
        relative = page.relative_to(ROOT / "docs").with_suffix("")
        built = site / ("index.html" if relative.name == "index" else relative / "index.html")
        assert built.is_file(), f"{page.relative_to(ROOT)} was not built"


def test_cli_page_holds_every_subcommands_help(site):
    from massprops.cli import SUBCOMMANDS

    html = _page(site, "cli")
    assert "cli-help" not in html  # every marker was replaced
    for name in SUBCOMMANDS:
        assert f"usage: massprops {name}" in html, name
    assert html.count("--quiet") >= len(SUBCOMMANDS)


def test_api_pages_document_every_module(site):
    for package, page in (
        ("massprops_env", "api/massprops_env"),
        ("massprops_env/core", "api/core"),
        ("agents", "api/agents"),
    ):
        html = _page(site, page)
        assert "<!-- api:" not in html
        for path in sorted((ROOT / package).glob("[!_]*.py")):
            module = f"{package.replace('/', '.')}.{path.stem}"
            assert f'id="{module}"' in html, f"{page} documents no {module}"
    # the env's specification comes from its docstring
    assert "Version History" in _page(site, "environment")


def test_committed_figures_and_tables_are_in_the_site(site):
    html = _page(site, "results")
    sources = re.findall(r'<img[^>]* src="([^"]+\.png)"', html)
    figures = {(site / "results" / src).resolve() for src in sources}
    for figure in figures:
        assert figure.is_file(), f"the results page shows {figure}, which the site lacks"
    assert (site / "results/inertia/evaluation/eps_box.png").resolve() in figures
    committed = (ROOT / "results/inertia/evaluation/evaluation.md").read_text()
    first_row = committed.splitlines()[2].split("|")[1].strip()  # the trained policy's name
    assert f"<td>{first_row}</td>" in html
    assert "--8&lt;--" not in html and "--8<--" not in html


def _python_blocks(page: str) -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "docs" / page).read_text(), re.S)


EXAMPLE_PAGES = sorted(p.name for p in (ROOT / "docs").glob("*.md") if _python_blocks(p.name))


def test_the_pages_with_examples_are_found():
    assert {"environment.md", "results.md"} <= set(EXAMPLE_PAGES)


@pytest.mark.parametrize("page", EXAMPLE_PAGES)
def test_docs_python_examples_run(page, monkeypatch, capsys):
    """Every Python block of a page runs, in order, in one namespace (as a reader pastes
    them), from the checkout; a block that trains (``.learn(``) is left out for time."""
    monkeypatch.chdir(ROOT)
    blocks = _python_blocks(page)
    namespace: dict = {}
    for i, block in enumerate(blocks):
        if ".learn(" not in block:
            exec(compile(block, f"docs/{page} python block {i + 1}", "exec"), namespace)
