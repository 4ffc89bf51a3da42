"""Jet selection: from an env action to the jets that fire.

Two action modes:
- "discrete": one of the 13 elementary commands (`COMMAND_NAMES`).
- "multidiscrete": six choices in {0: none, 1: +, 2: -}, for roll, pitch, yaw, x, y, z.
  SAFER's jet-select rules then decide what fires: at most `MAX_JETS_PER_CYCLE` (4) jets,
  never an opposing pair. Rotation has priority: couples are admitted in the order roll,
  pitch, yaw while they fit in 4 jets (so at most two), then translations in the order x, y,
  z while they fit, except a translation along the axis an admitted couple's jets fire along
  (roll's jets fire along z, pitch's along x, yaw's along y), which would oppose one of them.

Either way the propellant budget then admits, in the same priority order, only the parts
whose jets fit in what is left; a part that does not fit is not fired (coast for it).
Everything is tabulated once per (action, jets the budget allows), so a step is a lookup.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from massprops_env.core.physics.safer import (
    COMMAND_NAMES,
    COUPLE_THRUST_AXIS,
    MAX_JETS_PER_CYCLE,
    ROTATION_AXES,
    TRANSLATION_AXES,
    SaferModel,
)

ACTION_MODES = ("discrete", "multidiscrete")
AXES = ROTATION_AXES + TRANSLATION_AXES
_SIGNS = {1: "+", 2: "-"}


def select_multidiscrete(choice) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The jet-select rules: (admitted commands in priority order, commands dropped)."""
    choice = [int(c) for c in choice]
    if len(choice) != 6 or any(c not in (0, 1, 2) for c in choice):
        raise ValueError(f"a multidiscrete action is six choices in {{0, 1, 2}}, got {choice}")
    admitted: list[str] = []
    dropped: list[str] = []
    jets = 0
    blocked: set[str] = set()
    for axis, c in zip(AXES, choice, strict=True):
        if c == 0:
            continue
        name = f"{_SIGNS[c]}{axis}"
        size = 2 if axis in ROTATION_AXES else 1
        if jets + size > MAX_JETS_PER_CYCLE or axis in blocked:
            dropped.append(name)
            continue
        admitted.append(name)
        jets += size
        if axis in COUPLE_THRUST_AXIS:
            blocked.add(COUPLE_THRUST_AXIS[axis])
    return tuple(admitted), tuple(dropped)


def multidiscrete_to_index(choice) -> int:
    return int(np.ravel_multi_index(tuple(int(c) for c in choice), (3,) * 6))


def command_to_multidiscrete(command: str) -> np.ndarray:
    """The multidiscrete action that fires one elementary command."""
    choice = np.zeros(6, dtype=np.int64)
    if command != "coast":
        choice[AXES.index(command[1:])] = 1 if command[0] == "+" else 2
    return choice


@dataclass(frozen=True, eq=False)
class ActionTable:
    """Tabulated jet selection for one action mode.

    Attributes:
        mode: "discrete" or "multidiscrete".
        moment_origin: moment about the body origin, N m (A, 5, 3), by [action, jets allowed].
        force: net force, N (A, 5, 3).
        n_jets: jets fired (A, 5).
        requested_jets: jets the action asks for after the jet-select rules (A,).
        rule_dropped: the jet-select rules dropped part of the action (A,).
        fired_parts: names of the elementary commands that fire, by [action, jets allowed]
            (A, 5) tuples, for display.
        jet_mask: which jets fire, by [action, jets allowed, jet] (A, 5, n_jets) 0/1, so that
            a table of other jets (a true plant's, `true_vectors`) is one product away.
    """

    mode: str
    moment_origin: np.ndarray
    force: np.ndarray
    n_jets: np.ndarray
    requested_jets: np.ndarray
    rule_dropped: np.ndarray
    fired_parts: np.ndarray
    jet_mask: np.ndarray

    @property
    def n_actions(self) -> int:
        return self.n_jets.shape[0]

    def flat_index(self, actions: np.ndarray) -> np.ndarray:
        """Row of the table for each action (B,) or (B, 6)."""
        if self.mode == "discrete":
            return np.asarray(actions, dtype=np.int64).reshape(-1)
        actions = np.asarray(actions, dtype=np.int64).reshape(-1, 6)
        return np.ravel_multi_index(tuple(actions.T), (3,) * 6)

    def true_vectors(
        self, jet_moments: np.ndarray, jet_forces: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(moment_origin, force) (A, 5, 3) of this table's jet sets for other jets, given
        each jet's moment about the origin and force (n_jets, 3)."""
        return self.jet_mask @ jet_moments, self.jet_mask @ jet_forces


def _object_array(items: list) -> np.ndarray:
    out = np.empty(len(items), dtype=object)
    for i, item in enumerate(items):
        out[i] = item
    return out


def build_action_table(mode: str, model: SaferModel) -> ActionTable:
    """Tabulate what fires for every action of ``mode`` and every budget allowance 0-4 jets."""
    if mode == "discrete":
        parts = [((name,) if name != "coast" else (), ()) for name in COMMAND_NAMES]
    elif mode == "multidiscrete":
        parts = [select_multidiscrete(c) for c in itertools.product(range(3), repeat=6)]
    else:
        raise ValueError(f"action_mode must be one of {ACTION_MODES}, got {mode!r}")
    jet_sets, requested, names = [], [], []
    for admitted, _ in parts:
        requested.append(sum(len(model.jets_of(p)) for p in admitted))
        for allowed in range(MAX_JETS_PER_CYCLE + 1):
            fired: list[int] = []
            fired_names: list[str] = []
            for part in admitted:  # the budget admits parts greedily, in priority order
                jets = model.jets_of(part)
                if len(fired) + len(jets) <= allowed:
                    fired.extend(jets)
                    fired_names.append(part)
            jet_sets.append(fired)
            names.append(tuple(fired_names))
    m_origin, force, n_jets = model.jet_set_vectors(jet_sets)
    shape = (len(parts), MAX_JETS_PER_CYCLE + 1)
    jet_mask = np.zeros((len(jet_sets), len(model.jets)))
    for row, jets in enumerate(jet_sets):
        jet_mask[row, sorted(set(jets))] = 1.0
    return ActionTable(
        mode=mode,
        moment_origin=m_origin.reshape(*shape, 3),
        force=force.reshape(*shape, 3),
        n_jets=n_jets.reshape(shape),
        requested_jets=np.array(requested),
        rule_dropped=np.array([bool(d) for _, d in parts]),
        fired_parts=_object_array(names).reshape(shape),
        jet_mask=jet_mask.reshape(*shape, len(model.jets)),
    )
