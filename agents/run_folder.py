"""Which command a run folder belongs to, so that ``--resume`` continues only its own kind.

Every command that writes a folder it can resume (``train``, ``robustness``, ``sweep``) puts
a manifest there, ``massprops.json``: ``{"command": NAME, "settings": {...}}``. A folder
written before manifests existed is recognised by its files (`folder_command`).
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

MANIFEST = "massprops.json"


def write_manifest(folder: Path, command: str, settings: dict[str, Any]) -> Path:
    """Write ``folder/massprops.json`` (atomically: a crash leaves the old one or the new)."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / MANIFEST
    text = json.dumps({"command": command, "settings": settings}, indent=2, allow_nan=False)
    write_text_atomically(path, text + "\n")
    return path


def read_manifest(folder: Path) -> dict[str, Any] | None:
    """The manifest of ``folder``, or None if it has none; ValueError if it is unreadable."""
    path = Path(folder) / MANIFEST
    if not path.is_file():
        return None
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"{str(path)!r}: cannot read it as JSON ({error})") from None
    if not (isinstance(data, dict) and isinstance(data.get("command"), str)):
        raise ValueError(f"{str(path)!r}: not a massprops manifest")
    return data


def folder_command(folder: Path) -> str | None:
    """The command that wrote ``folder``: its manifest's, else guessed from its files
    (a training run, a robustness summary, a Ray Tune sweep), else None."""
    folder = Path(folder)
    manifest = read_manifest(folder)
    if manifest is not None:
        return manifest["command"]
    if (folder / "config.yaml").is_file() and (folder / "command.txt").is_file():
        return "train"
    if (folder / "robustness.json").is_file():
        return "robustness"
    if list(folder.glob("experiment_state-*.json")) or (folder / "tuner.pkl").is_file():
        return "sweep"
    return None


def check_folder_command(folder: Path, command: str, flag: str = "--resume") -> None:
    """ValueError naming the folder unless it is one of ``command``'s (or unrecognised)."""
    found = folder_command(folder)
    if found is not None and found != command:
        raise ValueError(
            f"{flag} {str(folder)!r}: a folder of 'massprops {found}', not of 'massprops {command}'"
        )


def portable_path(path: str | Path, root: str | Path | None = None) -> str:
    """``path`` as a record should hold it: relative to ``root`` (default: the working
    directory, the repository when run from its top) if it lies inside, else as given. A run
    written from a checkout then reads the same on every clone."""
    path = Path(path)
    root = Path.cwd() if root is None else Path(root)
    if path.is_absolute():
        try:
            return str(path.resolve().relative_to(root.resolve()))
        except ValueError:
            return str(path)
    return str(path)


def portable_config_path(path: str | Path) -> str:
    """A config file's path for a record: a shipped config as ``configs/<kind>/<file>`` (the
    same in a checkout and in a wheel), any other as `portable_path` gives it."""
    from massprops_env.config import CONFIG_DIR

    try:
        inside = Path(path).resolve().relative_to(CONFIG_DIR.resolve())
    except ValueError:
        return portable_path(path)
    return str(Path("configs") / inside)


def write_text_atomically(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file and a rename."""
    temporary = path.with_name(f".{path.name}.tmp")
    temporary.write_text(text)
    os.replace(temporary, path)
