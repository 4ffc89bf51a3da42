"""Booby-trapped policy files, shared by the policy-file tests: each carries a pickle that
writes a marker file when unpickled, what a crafted file could do instead."""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import zipfile
from pathlib import Path

RUN = Path(__file__).resolve().parents[1] / "results" / "population_large_batch"
"""The committed run the traps are made from."""


class WriteMarker:
    """Unpickled, this writes ``marker``: what a crafted file's pickle could do instead."""

    def __init__(self, marker: Path):
        self.marker = marker

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "unpickled"))


def _trap(marker: Path) -> str:
    return base64.b64encode(pickle.dumps(WriteMarker(marker))).decode()


def crafted_zip(path: Path, marker: Path, readable_class: bool = False) -> Path:
    """The committed model with its policy class and kwargs replaced by pickles that write
    ``marker`` when unpickled (``readable_class``: SB3's readable fields of the class kept)."""
    with zipfile.ZipFile(RUN / "best_model.zip") as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    data = json.loads(entries["data"])
    policy_class = {":type:": "<class 'abc.ABCMeta'>", ":serialized:": _trap(marker)}
    if readable_class:
        policy_class.update({k: v for k, v in data["policy_class"].items() if k[0] != ":"})
    else:
        policy_class["__module__"] = "booby.trap"
    data["policy_class"] = policy_class
    data["policy_kwargs"] = {":type:": "<class 'dict'>", ":serialized:": _trap(marker)}
    entries["data"] = json.dumps(data).encode()
    path.parent.mkdir(parents=True, exist_ok=True)
    with zipfile.ZipFile(path, "w") as archive:
        for name, content in entries.items():
            archive.writestr(name, content)
    return path


def run_with_pickled_statistics(folder: Path, marker: Path) -> Path:
    """A copy of the committed run whose best model's VecNormalize pickle writes ``marker``."""
    folder.mkdir(parents=True)
    for name in ("config.yaml", "best_model.zip"):
        shutil.copyfile(RUN / name, folder / name)
    (folder / "best_vecnormalize.pkl").write_bytes(pickle.dumps(WriteMarker(marker)))
    return folder
