"""What an excitation maneuver is judged by: one vocabulary for the env's reward, the open-loop
and greedy planners and the baselines' names.

- ``lse``: the onboard least-squares estimator, its condition number and estimate error
  (the paper's criterion);
- ``crlb``: the Cramér–Rao bound of the data so far on the true plant (what any unbiased
  estimator could reach);
- ``posterior``: the posterior (Van Trees) bound under priors on the calibration (the flight
  world, where the jets and the gyro carry errors).

Spellings of earlier versions (the reward's ``"information"``, the greedy planner's
``"regressor"`` and ``"fisher"``) are accepted with a DeprecationWarning for one minor
version.
"""

from __future__ import annotations

import enum
import warnings


class Objective(str, enum.Enum):
    """The figure a maneuver is scored by (module docstring)."""

    LSE = "lse"
    CRLB = "crlb"
    POSTERIOR = "posterior"

    def __str__(self) -> str:
        return self.value


OBJECTIVES = tuple(o.value for o in Objective)
"""The objectives' names, in order: ``("lse", "crlb", "posterior")``."""

DEPRECATED_SPELLINGS = {"information": "crlb", "regressor": "lse", "fisher": "crlb"}
"""Earlier versions' names of the objectives and the name each became."""


def objective_name(value: object, field: str, renamed_to: str | None = None) -> str:
    """The objective ``value`` names, as one of `OBJECTIVES`.

    ``field`` names the argument in messages. An earlier version's spelling
    (`DEPRECATED_SPELLINGS`) gives its new name with a DeprecationWarning; anything else
    that is not an objective raises a ValueError naming ``field``, the value and the choices.
    ``renamed_to``: the argument's new name, when ``field`` itself is an earlier version's
    name (then any value warns).
    """
    if isinstance(value, Objective):
        name, old_spelling = value.value, False
    elif isinstance(value, str) and value in OBJECTIVES:
        name, old_spelling = value, False
    elif isinstance(value, str) and value in DEPRECATED_SPELLINGS:
        name, old_spelling = DEPRECATED_SPELLINGS[value], True
    else:
        raise ValueError(f"{field}={value!r}: must be one of {OBJECTIVES}")
    if old_spelling or renamed_to is not None:
        warnings.warn(
            f"{field}={value!r} is deprecated and will be removed in the next minor version: "
            f"use {renamed_to or field}={name!r}",
            DeprecationWarning,
            stacklevel=3,
        )
    return name
