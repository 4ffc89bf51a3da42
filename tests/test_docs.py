"""The docs site builds with ``mkdocs build --strict`` (no broken link, anchor or reference),
and the build hooks put into it what they promise: every subcommand's help, every module of
the API packages, the committed figures and tables. The home page's quick start runs, the
math renders from the site's own KaTeX (no network), and the docs write one notation."""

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
    for package, page, pattern in (
        ("massprops_env", "api/massprops_env", "[!_]*.py"),
        ("massprops_env/core", "api/core", "*/[!_]*.py"),  # the core's rooms
        ("agents", "api/agents", "[!_]*.py"),
    ):
        html = _page(site, page)
        assert "<!-- api:" not in html
        paths = sorted((ROOT / package).glob(pattern))
        assert paths, f"{package} holds no module"
        for path in paths:
            module = ".".join(path.relative_to(ROOT).with_suffix("").parts)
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
    assert {"index.md", "environment.md", "results.md"} <= set(EXAMPLE_PAGES)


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


def _quick_start() -> str:
    home = (ROOT / "docs/index.md").read_text()
    section = home.split("## Quick start", 1)[1]
    return re.search(r"```python\n(.*?)```", section, re.S).group(1)


def test_home_page_starts_with_the_readmes_install_and_a_five_line_quick_start():
    home = (ROOT / "docs/index.md").read_text()
    headings = re.findall(r"^## (.+)$", home, re.M)
    assert headings[:2] == ["Install", "Quick start"], headings
    install = re.search(r"## Install\n.*?```bash\n(.*?)```", home, re.S).group(1).strip()
    assert install in (ROOT / "README.md").read_text()  # the README's own command
    assert "<repository URL>" not in home
    code = [line for line in _quick_start().splitlines() if line.strip()]
    assert len(code) == 5, code
    assert 'gym.make("MassProps/SaferInertia-v0")' in _quick_start()


def test_home_page_quick_start_runs():
    namespace: dict = {}
    exec(compile(_quick_start(), "docs/index.md quick start", "exec"), namespace)
    env, obs, info = namespace["env"], namespace["obs"], namespace["info"]
    assert env.spec.id == "MassProps/SaferInertia-v0"
    assert env.observation_space.contains(obs)
    assert isinstance(namespace["reward"], float)
    assert {"eps_I", "cond", "jet_seconds_used"} <= set(info)
    assert not namespace["terminated"] and not namespace["truncated"]
    env.close()


def test_math_is_rendered_by_the_sites_own_katex(site):
    katex = site / "javascripts/katex"
    css = (katex / "katex.min.css").read_text()
    fonts = set(re.findall(r"url\((fonts/[^)]+\.woff2)\)", css))
    assert fonts and all((katex / font).is_file() for font in fonts)
    assert (katex / "katex.min.js").is_file() and (site / "javascripts/katex-init.js").is_file()
    for page in sorted(site.rglob("*.html")):
        html = page.read_text()
        # every script, stylesheet and font comes from the site: the pages render offline
        for url in re.findall(r'<(?:script|link)[^>]* (?:src|href)="([^"]+)"', html):
            assert not re.match(r"(https?:)?//", url), f"{page.relative_to(site)} loads {url}"
        assert "fonts.googleapis" not in html
    for name in ("environment", "reproduction", "realism", "training"):
        html = _page(site, name)
        assert 'class="arithmatex"' in html, name
        assert "katex.min.js" in html and "katex.min.css" in html, name
    # wide tables and pasted outputs scroll sideways instead of being cut at the column
    assert "stylesheets/extra.css" in _page(site, "realism")
    css = (site / "stylesheets/extra.css").read_text()
    assert ".md-typeset__scrollwrap" in css and "pre > code" in css and "overflow-x: auto" in css


def test_the_env_specification_renders_its_lists_and_sections(site):
    html = _page(site, "environment")
    rewards = html.split('id="massprops_env.env.SaferEnv--rewards"', 1)[1]
    rewards = rewards.split('id="massprops_env.env.SaferEnv--starting-state"', 1)[0]
    assert rewards.count("<li>") == 3  # the three reward modes
    assert rewards.count('<div class="arithmatex">') == 2  # the two reward formulas
    for section in (
        "description",
        "action-space",
        "observation-space",
        "episode-end",
        "arguments",
        "version-history",
    ):
        assert f'id="massprops_env.env.SaferEnv--{section}"' in html, section
    for section in ("autoreset-autoreset_mode", "seeding", "arguments", "version-history"):
        assert f'id="massprops_env.vector_env.SaferVectorEnv--{section}"' in html, section


def test_no_list_renders_as_a_run_on_paragraph(site):
    """A list right under a paragraph line (as docstrings write it) is a list on every page."""
    for page in sorted(site.rglob("*.html")):
        for paragraph in re.findall(r"<p>(.*?)</p>", page.read_text(), re.S):
            found = re.search(r"\n {0,3}(- |\* |\d+\. )", paragraph)
            assert not found, f"{page.relative_to(site)}: {paragraph[:300]}"


def _prose(text: str) -> str:
    """``text`` without fenced blocks, inline code and math: what a reader reads as words."""
    text = re.sub(r"```.*?```", "", text, flags=re.S)
    text = re.sub(r"`[^`]*`", "", text)
    text = re.sub(r"\$\$.*?\$\$", "", text, flags=re.S)
    return re.sub(r"\$[^$\n]+\$", "", text)


def test_docs_write_one_notation():
    """ε(I) and Φ in words (as the tables' headers do), LaTeX in formulas; the printed outputs
    keep the programs' own ``eps(I)``."""
    for page in sorted((ROOT / "docs").rglob("*.md")):
        prose = _prose(page.read_text())
        for ascii_name in (r"\beps\b", r"\bPhi\b", r"\bsqrt\(", r"\blog10 ", r"\^-1\b"):
            found = re.search(ascii_name, prose)
            assert not found, (
                f"{page.relative_to(ROOT)}: {prose[found.start() - 60 : found.end() + 20]!r}"
            )
