"""mkdocs hook: put every subcommand's ``--help`` text into the pages.

A line ``<!-- cli-help: NAME -->`` becomes ``massprops NAME --help``'s text (``NAME`` may be
``massprops`` for the top-level help), taken from the parsers themselves, so the page cannot
drift from the command. The width is fixed (``COLUMNS``) so the text does not depend on the
terminal that builds the site.
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
MARKER = re.compile(r"^<!-- cli-help: (?P<name>[\w-]+) -->$", re.M)
WIDTH = "80"


def help_text(name: str) -> str:
    """``massprops --help`` (``name == "massprops"``) or ``massprops NAME --help``."""
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    previous = os.environ.get("COLUMNS")
    os.environ["COLUMNS"] = WIDTH
    try:
        if name == "massprops":
            from massprops.cli import build_parser

            return build_parser().format_help()
        module = importlib.import_module(f"massprops.commands.{name}")
        return module.build_parser(f"massprops {name}").format_help()
    finally:
        if previous is None:
            os.environ.pop("COLUMNS", None)
        else:
            os.environ["COLUMNS"] = previous


def on_page_markdown(markdown: str, page, config, files) -> str:
    def block(match: re.Match) -> str:
        return f"```text\n{help_text(match['name']).rstrip()}\n```"

    return MARKER.sub(block, markdown)
