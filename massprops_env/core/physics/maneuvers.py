"""Jet-firing maneuvers as data: timelines of elementary jet commands.

A maneuver is a list of segments (command, start, stop) in seconds; the time not covered by a
segment is coast. The simulator turns it into the command held over each gyro sample interval,
and the env's scripted policies into the command held over each decision interval, so every
segment boundary must fall on that grid.
"""

from __future__ import annotations

from dataclasses import dataclass
from itertools import pairwise

import numpy as np

from massprops_env.core.physics.safer import COMMAND_NAMES, SaferModel

_GRID_TOL = 1e-9


@dataclass(frozen=True)
class Segment:
    """One jet command held from ``start`` to ``stop`` (s)."""

    command: str
    start: float
    stop: float


@dataclass(frozen=True)
class Maneuver:
    """A named timeline of jet commands.

    Attributes:
        name: label.
        segments: non-overlapping segments, each naming one of `COMMAND_NAMES`.
        duration: total length including the final coast, s.
    """

    name: str
    segments: tuple[Segment, ...]
    duration: float

    def __post_init__(self) -> None:
        segments = tuple(s if isinstance(s, Segment) else Segment(*s) for s in self.segments)
        object.__setattr__(self, "segments", segments)
        if not (np.isfinite(self.duration) and self.duration > 0):
            raise ValueError(
                f"maneuver {self.name!r}: duration must be positive, got {self.duration!r}"
            )
        for s in segments:
            if s.command not in COMMAND_NAMES:
                raise ValueError(
                    f"maneuver {self.name!r}: unknown jet command {s.command!r}; "
                    f"known: {', '.join(COMMAND_NAMES)}"
                )
            if not (np.isfinite(s.start) and np.isfinite(s.stop)):
                raise ValueError(f"maneuver {self.name!r}: segment {s} has a non-finite time")
            if s.stop <= s.start:
                raise ValueError(
                    f"maneuver {self.name!r}: segment {s.command} {s.start}-{s.stop} s has "
                    "zero or negative duration"
                )
            if s.start < 0 or s.stop > self.duration + _GRID_TOL:
                raise ValueError(
                    f"maneuver {self.name!r}: segment {s.command} {s.start}-{s.stop} s lies "
                    f"outside 0-{self.duration} s"
                )
        ordered = sorted(segments, key=lambda s: s.start)
        for first, second in pairwise(ordered):
            if second.start < first.stop - _GRID_TOL:
                raise ValueError(
                    f"maneuver {self.name!r}: segments {first.command} "
                    f"{first.start}-{first.stop} s and {second.command} "
                    f"{second.start}-{second.stop} s overlap"
                )

    def command_per_interval(self, dt: float) -> np.ndarray:
        """Index into `COMMAND_NAMES` of the command held over each interval of length dt (s).

        Raises ValueError if a segment boundary is not a whole number of intervals.
        """
        n = self._steps(self.duration, dt, "duration")
        index = np.zeros(n, dtype=np.int64)
        for s in self.segments:
            start, stop = self._steps(s.start, dt, s.command), self._steps(s.stop, dt, s.command)
            index[start:stop] = COMMAND_NAMES.index(s.command)
        return index

    def _steps(self, t: float, dt: float, what: str) -> int:
        steps = round(t / dt)
        if abs(steps * dt - t) > _GRID_TOL * max(1.0, abs(t)):
            raise ValueError(
                f"maneuver {self.name!r}: {what} time {t} s is not a multiple of "
                f"the {dt} s interval"
            )
        return steps

    def jet_seconds(self, model: SaferModel | None = None) -> float:
        """Propellant used: jets firing x seconds (a couple counts two jets)."""
        model = model or SaferModel()
        return float(sum(len(model.jets_of(s.command)) * (s.stop - s.start) for s in self.segments))

    def coast_windows(self) -> tuple[float, float]:
        """(start, stop) of the coast after the last firing, s."""
        last = max((s.stop for s in self.segments), default=0.0)
        return (last, self.duration)


SINGLE_SPIN_UP = Maneuver("single spin-up", (Segment("+roll", 0.0, 5.0),), 60.0)
TRIPLE_SPIN_UP = Maneuver(
    "triple spin-up",
    (Segment("+roll", 0.0, 5.0), Segment("+pitch", 15.0, 20.0), Segment("+yaw", 30.0, 35.0)),
    60.0,
)
THRUSTING = Maneuver(
    "thrusting",
    tuple(
        Segment(c, a, b)
        for c, a, b in (
            ("+roll", 0, 2),
            ("+x", 2, 12),
            ("+y", 12, 22),
            ("+z", 22, 32),
            ("-roll", 32, 34),
            ("-x", 34, 44),
            ("-y", 44, 54),
            ("-z", 54, 64),
        )
    ),
    64.0,
)
MANEUVERS = {"single": SINGLE_SPIN_UP, "triple": TRIPLE_SPIN_UP, "thrusting": THRUSTING}
"""The paper's hand-designed maneuvers by short name."""
