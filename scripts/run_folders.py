"""The scripts' shared argument check: every named run folder holds the files a script reads."""

from __future__ import annotations

import argparse
from pathlib import Path


def require_files(parser: argparse.ArgumentParser, runs: list[Path], *names: str) -> None:
    """Exit through ``parser.error`` naming the first run folder that lacks one of ``names``."""
    for run in runs:
        missing = [name for name in names if not (run / name).exists()]
        if missing:
            parser.error(f"{str(run)!r}: no {' and '.join(missing)} (not a run folder?)")
