"""Plant files: a user's own list of plants (measured crew, say) in YAML.

Format (SI units)::

    plants:
      - name: table2                 # optional
        inertia: [[50.07, 3.5, -7.4], [3.5, 52.66, 2.1], [-7.4, 2.1, 20.07]]   # kg m^2
        com: [0.0486, 0.3034, 0.4346]                                          # m

``inertia`` is the inertia matrix about the c.m. in body axes (it holds -Ixy etc. off the
diagonal), ``com`` the c.m. from the body-frame origin. The top level may also be the bare
list. Every plant is validated (`core.params.check_physical_inertia`: symmetric, positive
definite, the triangle inequality); a bad one raises a ValueError naming the file, the plant
(index and name) and the problem.
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from massprops_env.core.physics.params import MassProperties, check_physical_inertia

PLANT_KEYS = ("name", "inertia", "com")
_REQUIRED = ("inertia", "com")


def _numbers(value: object, shape: tuple[int, ...], where: str, key: str) -> np.ndarray:
    """``value`` as a float array of ``shape``; booleans and strings are not numbers."""

    def check(item: object) -> float | list[Any]:
        if isinstance(item, list):
            return [check(x) for x in item]
        if isinstance(item, bool) or not isinstance(item, numbers.Real):
            hint = ""
            if isinstance(item, str):
                try:
                    float(item)
                    hint = " (YAML reads a number like 1e-2 as text: write 1.0e-2)"
                except ValueError:
                    pass
            raise ValueError(f"{where}: {key} must hold numbers, got {item!r}{hint}")
        if not math.isfinite(item):
            raise ValueError(f"{where}: {key} must be finite, got {item!r}")
        return float(item)

    if not isinstance(value, list):
        raise ValueError(f"{where}: {key} must be a list of shape {shape}, got {value!r}")
    nested = check(value)
    try:
        array = np.array(nested, dtype=float)
    except ValueError:  # ragged
        raise ValueError(f"{where}: {key} must have shape {shape}, got {value!r}") from None
    if array.shape != shape:
        raise ValueError(f"{where}: {key} must have shape {shape}, got shape {array.shape}")
    return array


def _plant(entry: object, index: int, source: str) -> tuple[str, MassProperties]:
    name = entry.get("name") if isinstance(entry, dict) else None
    where = f"{source}: plant {index}" + (f" ({name!r})" if name is not None else "")
    if not isinstance(entry, dict):
        raise ValueError(
            f"{where} must be a mapping with keys {', '.join(PLANT_KEYS)}, got {entry!r}"
        )
    unknown = sorted(str(k) for k in entry if k not in PLANT_KEYS)
    if unknown:
        raise ValueError(
            f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(PLANT_KEYS)}"
        )
    missing = [k for k in _REQUIRED if k not in entry]
    if missing:
        raise ValueError(f"{where}: missing key(s) {', '.join(missing)}")
    if name is not None and not isinstance(name, str):
        raise ValueError(f"{where}: name must be a string, got {name!r}")
    inertia = _numbers(entry["inertia"], (3, 3), where, "inertia")
    com = _numbers(entry["com"], (3,), where, "com")
    check_physical_inertia(inertia, f"{where}: inertia")
    return (name if name is not None else f"plant {index}"), MassProperties(inertia, com)


def load_named_plants(path: str | Path) -> tuple[tuple[str, MassProperties], ...]:
    """The plants of a YAML plant file as (name, plant) pairs, in file order (a plant
    without a name is called "plant <index>"). ValueError naming the file, the plant and the
    problem for a bad file."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text()
    except OSError as error:
        raise ValueError(f"plant file {source!r} cannot be read: {error}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"plant file {source!r} is not valid YAML: {error}") from None
    if isinstance(data, dict):
        unknown = sorted(str(k) for k in data if k != "plants")
        if unknown:
            raise ValueError(
                f"{source}: unknown top-level key(s) {', '.join(unknown)}; "
                "a plant file holds 'plants', a list"
            )
        if "plants" not in data:
            raise ValueError(f"{source}: missing the top-level key 'plants'")
        data = data["plants"]
    if not isinstance(data, list):
        raise ValueError(f"{source}: a plant file holds a list of plants, got {data!r}")
    if not data:
        raise ValueError(f"{source}: the list of plants is empty")
    return tuple(_plant(entry, i, source) for i, entry in enumerate(data))


def load_plants(path: str | Path) -> tuple[MassProperties, ...]:
    """The plants of a YAML plant file, in file order (see `load_named_plants`)."""
    return tuple(plant for _, plant in load_named_plants(path))
