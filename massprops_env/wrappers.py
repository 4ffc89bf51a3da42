"""Gymnasium wrappers for learners that need the episode's end said another way.

`TerminalTimeLimit`: the time limit as the episode's terminal end. The env truncates an
episode when its time runs out (Gymnasium's convention), and a learner then bootstraps the
return with the value of the last observation. The horizon is fixed and the observation
carries the time, so the time limit is part of the task, and a bootstrap from a state the
critic never trains on is a bias (docs/training.md). This is the single-env counterpart of
`massprops_env.sb3.SaferSB3VecEnv`'s ``time_limit_terminal``, for code that builds its envs
with ``gym.make`` (rl-zoo3's ``env_wrapper``, for one).
"""

from __future__ import annotations

from typing import Any, SupportsFloat

import gymnasium as gym


class TerminalTimeLimit(gym.Wrapper):
    """Reports a truncated step as terminated (``terminated or truncated``, ``truncated``
    False); observations, rewards and infos pass unchanged. Wrap outside the ``TimeLimit``
    that ``gym.make`` adds."""

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, bool(terminated or truncated), False, info
