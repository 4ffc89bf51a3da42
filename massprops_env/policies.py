"""Scripted policies: the paper's maneuvers acting through the env's own actions.

A `ManeuverPolicy` replays a `Maneuver` timeline: at each decision step it fires the command
the timeline holds over that interval. It reads the step from the observation's elapsed
fraction, so it needs no state and works on batches of observations (vector envs), with the
``predict`` signature of stable-baselines3 policies, so evaluation treats every policy alike.

A maneuver sends its commands whatever the env's action mask says. With the env's rate
shield on (``rate_shield=True``), a command the shield masks is flown as a coast by the env
itself, which reports it in ``info["shielded"]``: the maneuvers are shielded like any
policy, and the timeline goes on at the next interval.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from massprops_env.config import EnvConfig
from massprops_env.core.physics.jet_select import command_to_multidiscrete
from massprops_env.core.physics.maneuvers import MANEUVERS, Maneuver
from massprops_env.core.physics.safer import COMMAND_NAMES

ELAPSED_INDEX = 6
"""Index of the elapsed fraction in the observation."""


class ManeuverPolicy:
    """Replay ``maneuver`` in an env with ``config``.

    Args:
        maneuver: the timeline (boundaries on the env's decision grid).
        config: the env's config (decision interval, episode length, action mode).
    """

    def __init__(self, maneuver: Maneuver, config: EnvConfig):
        self.maneuver = maneuver
        self.config = config
        commands = maneuver.command_per_interval(config.decision_interval)
        steps = config.max_episode_steps
        # Past the maneuver's end (or the episode's), coast.
        padded = np.zeros(steps + 1, dtype=np.int64)
        padded[: min(steps, commands.size)] = commands[:steps]
        if config.action_mode == "discrete":
            self.actions = padded
        else:
            self.actions = np.stack([command_to_multidiscrete(COMMAND_NAMES[c]) for c in padded])

    def action_at(self, step: ArrayLike) -> np.ndarray:
        """Action(s) for decision step(s) ``step`` (0-based)."""
        step = np.clip(np.asarray(step, dtype=np.int64), 0, self.actions.shape[0] - 1)
        return self.actions[step]

    def predict(
        self,
        observation: ArrayLike,
        state: Any = None,
        episode_start: Any = None,
        deterministic: bool = True,
    ) -> tuple[np.ndarray, Any]:
        """SB3-style: (action(s), state) for one observation or a batch."""
        observation = np.asarray(observation)
        elapsed = observation[..., ELAPSED_INDEX].astype(np.float64)
        step = np.rint(elapsed * self.config.max_episode_steps).astype(np.int64)
        return self.action_at(step), state


def scripted_policy(name: str, config: EnvConfig) -> ManeuverPolicy:
    """The paper's maneuver ``name`` ("single", "triple" or "thrusting") as a policy."""
    if name not in MANEUVERS:
        raise ValueError(f"unknown maneuver {name!r}; known: {', '.join(sorted(MANEUVERS))}")
    return ManeuverPolicy(MANEUVERS[name], config)
