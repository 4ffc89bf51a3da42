"""mkdocs hook: a list may start right under a paragraph line, as docstrings write it.

Python-Markdown starts a list only after a blank line, so a docstring's ``Two modes:`` followed
by ``- "lse": ...`` on the next line renders as one run-on paragraph. This hook adds a
preprocessor to the site's Markdown (pages and, through mkdocstrings, which shares the
extension list, every docstring) that inserts that blank line: before a list item (``-``,
``*``, ``+`` or ``1.``, indented less than a code block) whose previous line is text of a
block that is not already a list. Fenced code and displayed math (``$$`` blocks, where a
line may start with ``- x`` or ``+ y``) are left as they are.
"""

from __future__ import annotations

import re

from markdown import Extension
from markdown.preprocessors import Preprocessor
from mkdocs.plugins import event_priority

ITEM = re.compile(r"^ {0,3}(?:[-*+]|\d+\.) +\S")  # what Python-Markdown takes for an item


def _opening(line: str) -> str | None:
    """The fence a line opens (```, ~~~ or $$), None if it opens none or ends where it
    opens (``$$ x $$`` on one line)."""
    text = line.strip()
    for fence in ("```", "~~~"):
        if text.startswith(fence):
            return fence
    if text.startswith("$$") and not (len(text) > 2 and text.endswith("$$")):
        return "$$"
    return None


def _closes(line: str, fence: str) -> bool:
    text = line.strip()
    return text.endswith("$$") if fence == "$$" else text.startswith(fence)


def separate_lists(lines: list[str]) -> list[str]:
    """``lines`` with a blank line before every list item that directly follows a
    paragraph line (outside fenced code and displayed math)."""
    out: list[str] = []
    fence = None
    in_list = False  # the current block (since the last blank line) holds a list item
    for line in lines:
        if fence is not None:
            fence = None if _closes(line, fence) else fence
        elif _opening(line):
            fence = _opening(line)
            in_list = False
        elif not line.strip():
            in_list = False
        elif ITEM.match(line):
            if out and out[-1].strip() and not in_list:
                out.append("")
            in_list = True
        out.append(line)
    return out


class _ListsAfterParagraphs(Preprocessor):
    def run(self, lines: list[str]) -> list[str]:
        return separate_lists(lines)


class BreaklessLists(Extension):
    """The preprocessor above, run before Python-Markdown's block parser."""

    def extendMarkdown(self, md) -> None:  # Python-Markdown's name
        md.preprocessors.register(_ListsAfterParagraphs(md), "breakless_lists", 25)


@event_priority(100)  # before mkdocstrings takes the extension list
def on_config(config):
    if not any(isinstance(ext, BreaklessLists) for ext in config.markdown_extensions):
        config.markdown_extensions.append(BreaklessLists())
    return config
