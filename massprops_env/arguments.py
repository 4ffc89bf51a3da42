"""Command-line helpers that several commands share (``reproduce``, ``bench``, ``train``,
``evaluate``): argparse types and the check of an output path before a long run."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import yaml


def check_output_file(parser: argparse.ArgumentParser, path: Path | None, flag: str) -> None:
    """Before a long run: ``path`` must be a file path whose folder exists or can be made;
    otherwise an argparse error naming ``flag`` (exit code 2)."""
    if path is None:
        return
    if path.is_dir():
        parser.error(f"{flag} {path}: is a directory, expected a file path")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        parser.error(f"{flag} {path}: cannot create its directory: {error}")


def _int(text: str, minimum: int, what: str) -> int:
    """An integer >= ``minimum``, also written as a whole float (``1e6``)."""
    try:
        number = float(text)
        value = int(number) if number.is_integer() else int(text)
    except (ValueError, OverflowError):
        value = None
    if value is None or value < minimum:
        raise argparse.ArgumentTypeError(f"must be {what}, got {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    return _int(text, 1, "a positive integer")


def non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    return _int(text, 0, "a non-negative integer")


def parse_env_kwarg(text: str) -> tuple[str, Any]:
    """``KEY=VALUE`` with VALUE read as YAML (numbers, booleans, lists)."""
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"--env-kwarg {text!r}: expected KEY=VALUE")
    key, value = text.split("=", 1)
    try:
        return key.strip(), yaml.safe_load(value)
    except yaml.YAMLError as error:
        raise argparse.ArgumentTypeError(f"--env-kwarg {text!r}: bad value ({error})") from None
