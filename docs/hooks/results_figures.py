"""mkdocs hook: the committed figures of ``results/`` become files of the site.

A page links ``results/inertia/evaluation/eps_box.png`` as if ``results/`` lay in ``docs/``;
the site serves the committed file itself, so a rerun that rewrites a figure updates the docs
without a copy to keep in step.
"""

from __future__ import annotations

from pathlib import Path

from mkdocs.structure.files import File

ROOT = Path(__file__).resolve().parents[2]


def on_files(files, config):
    for path in sorted((ROOT / "results").rglob("*.png")):
        uri = path.relative_to(ROOT).as_posix()
        files.append(File.generated(config, uri, abs_src_path=str(path)))
    return files
