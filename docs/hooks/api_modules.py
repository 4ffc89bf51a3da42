"""mkdocs hook: an API page lists every module of a package, found in the source tree.

A line ``<!-- api: PACKAGE -->`` becomes one mkdocstrings block (``::: PACKAGE.module``) per
public module of ``PACKAGE``, sorted by name, so a new
module appears in the API pages without editing them. ``<!-- api: PACKAGE only -->`` documents
the package's ``__init__`` alone.
"""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MARKER = re.compile(r"^<!-- api: (?P<package>[\w.]+)(?P<only> only)? -->$", re.M)


def modules(package: str) -> list[str]:
    """``package``'s public modules (no leading underscore, no ``__main__``), sorted."""
    folder = ROOT.joinpath(*package.split("."))
    if not (folder / "__init__.py").exists():
        raise ValueError(f"API page names {package!r}, which is not a package under {ROOT}")
    return [
        f"{package}.{path.stem}"
        for path in sorted(folder.glob("*.py"))
        if not path.stem.startswith("_")
    ]


def on_page_markdown(markdown: str, page, config, files) -> str:
    def block(match: re.Match) -> str:
        names = [match["package"]] if match["only"] else modules(match["package"])
        return "\n\n".join(f"::: {name}" for name in names)

    return MARKER.sub(block, markdown)
