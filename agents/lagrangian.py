"""PPO-Lagrangian for stable-baselines3: constrained training on the env's cost signal.

The constrained problem is: maximize the expected return subject to the expected episode cost
staying at or below a limit d. Its Lagrangian relaxation is the saddle point

    max over the policy, min over lambda >= 0 of   E[return] - lambda * (E[episode cost] - d)

which PPO-Lagrangian solves by alternating a PPO update of the policy on the penalized
reward ``r - lambda * c`` with a dual (sub)gradient ascent step on lambda.

The cost follows Safety-Gymnasium's convention: every step's info carries ``info["cost"]``
(here 1.0 on the step whose peak body rate passed the rate limit, else 0.0; passing the
limit ends the episode, so an episode's cost is 0 or 1 and its mean over episodes is the
rate of violating episodes). The algorithm is the PPO-Lagrangian baseline of Ray, Achiam &
Amodei (2019), "Benchmarking Safe Exploration in Deep Reinforcement Learning", with one
simplification: the multiplier penalizes the reward, so PPO's one value function learns the
penalized return, instead of a separate cost critic whose cost advantages are weighted by
the multiplier in the policy loss.

Two pieces, sharing one multiplier:

- `LagrangianVecEnv`, a VecEnv wrapper, holds the multiplier, subtracts
  ``multiplier * info["cost"]`` from every step's reward, sums each env's running episode
  cost and keeps the costs of the episodes that finished.
- `LagrangianCallback` takes those finished episodes' costs at the end of every rollout and
  moves the wrapper's multiplier by `dual_ascent`.

``massprops train`` applies both when the training config has a ``lagrangian`` section
(`agents.config.LagrangianSettings`; `agents.train.build_training_env` puts the wrapper
above ``VecMonitor``, so the logged episode returns stay the unpenalized task's). A resumed
run starts again from the section's ``initial_multiplier``.
"""

from __future__ import annotations

import math

import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, unwrap_vec_wrapper
from stable_baselines3.common.vec_env.base_vec_env import VecEnvObs, VecEnvStepReturn

from agents.config import LagrangianSettings

__all__ = [
    "COST_KEY",
    "LagrangianCallback",
    "LagrangianSettings",
    "LagrangianVecEnv",
    "dual_ascent",
    "step_costs",
]

COST_KEY = "cost"
"""The info entry holding a step's cost (Safety-Gymnasium's name)."""


def step_costs(infos: list[dict]) -> np.ndarray:
    """The costs of one vector step, one per env, from each env's ``info["cost"]``; a
    ValueError if an info lacks the entry or a cost is negative or not finite."""
    try:
        costs = np.array([info[COST_KEY] for info in infos], dtype=float)
    except KeyError:
        raise ValueError(
            f"a step's info has no {COST_KEY!r} entry: PPO-Lagrangian needs the env's cost "
            f"every step (an SB3 env built with info_keys that include {COST_KEY!r})"
        ) from None
    if not (np.isfinite(costs).all() and (costs >= 0).all()):
        raise ValueError(f"info[{COST_KEY!r}] must be finite and >= 0, got {costs.tolist()}")
    return costs


def dual_ascent(multiplier: float, mean_episode_cost: float, settings: LagrangianSettings) -> float:
    """One dual step: ``max(0, multiplier + multiplier_lr * (mean_episode_cost -
    cost_limit))``. The multiplier grows while the episodes cost more than the limit and
    shrinks, down to 0 and never below, while they cost less."""
    step = settings.multiplier_lr * (float(mean_episode_cost) - settings.cost_limit)
    return max(0.0, float(multiplier) + step)


class LagrangianVecEnv(VecEnvWrapper):
    """A VecEnv whose reward is the Lagrangian's: ``reward - multiplier * info["cost"]``.

    The wrapped env must report ``info["cost"]`` on every step (on an episode's last step,
    the info SB3 returns is that episode's final info, which carries the last step's cost).
    Each env's running episode cost is summed; when an episode ends, its cost joins the
    finished episodes' costs, which `pop_episode_costs` hands over (to `LagrangianCallback`
    at the end of each rollout). A ``reset`` drops the running sums of the episodes it cuts
    short, which never finished.

    Args:
        venv: the SB3 VecEnv to wrap.
        multiplier: the initial Lagrange multiplier lambda (>= 0, reward units per unit of
            cost).

    Attributes:
        multiplier: lambda, the penalty per unit of cost on the next steps; setting it to a
            negative or non-finite value is a ValueError.
        running_costs: each env's cost so far in its current episode, shape (num_envs,).
    """

    def __init__(self, venv: VecEnv, multiplier: float):
        super().__init__(venv)
        self.multiplier = multiplier
        self.running_costs = np.zeros(self.num_envs)
        self._finished: list[float] = []

    @property
    def multiplier(self) -> float:
        return self._multiplier

    @multiplier.setter
    def multiplier(self, value: float) -> None:
        value = float(value)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"multiplier={value!r}: must be finite and >= 0")
        self._multiplier = value

    def reset(self) -> VecEnvObs:
        self.running_costs[:] = 0.0
        return self.venv.reset()

    def step_wait(self) -> VecEnvStepReturn:
        obs, rewards, dones, infos = self.venv.step_wait()
        costs = step_costs(infos)
        self.running_costs += costs
        for i in np.flatnonzero(dones):
            self._finished.append(float(self.running_costs[i]))
            self.running_costs[i] = 0.0
        penalized = (rewards - self.multiplier * costs).astype(rewards.dtype, copy=False)
        return obs, penalized, dones, infos

    def episode_costs(self) -> list[float]:
        """The costs of the episodes that finished since the last `pop_episode_costs`."""
        return list(self._finished)

    def pop_episode_costs(self) -> list[float]:
        """`episode_costs`, then forget them."""
        finished, self._finished = self._finished, []
        return finished


class LagrangianCallback(BaseCallback):
    """Dual ascent on the multiplier of the model's `LagrangianVecEnv`, once per rollout.

    At the end of every rollout, the costs of the episodes that finished in it give their
    mean c, and the multiplier becomes ``max(0, multiplier + multiplier_lr * (c -
    cost_limit))`` (`dual_ascent`); a rollout in which no episode finished leaves it as it
    is. The callback logs ``lagrangian/multiplier`` (the value the next rollout is penalized
    with) and, when episodes finished, ``lagrangian/episode_cost`` (c) to the SB3 logger.

    Args:
        settings: cost limit and dual step (the initial multiplier is the wrapper's own).
        penalized: the wrapper whose multiplier to move; by default the `LagrangianVecEnv`
            found in the model's env when training starts (a ValueError if there is none).
        verbose: SB3's callback verbosity.

    Attributes:
        history: one (timesteps, multiplier after the update, mean episode cost or None)
            per rollout.
    """

    def __init__(
        self,
        settings: LagrangianSettings,
        penalized: LagrangianVecEnv | None = None,
        verbose: int = 0,
    ):
        super().__init__(verbose)
        if not isinstance(settings, LagrangianSettings):
            raise ValueError(f"settings={settings!r}: must be a LagrangianSettings")
        self.settings = settings
        self.penalized = penalized
        self.history: list[tuple[int, float, float | None]] = []

    @property
    def multiplier(self) -> float:
        """The multiplier now (the wrapper's)."""
        if self.penalized is None:
            raise ValueError("LagrangianCallback: no LagrangianVecEnv yet (training not started)")
        return self.penalized.multiplier

    def _init_callback(self) -> None:
        if self.penalized is None:
            found = unwrap_vec_wrapper(self.model.get_env(), LagrangianVecEnv)
            if found is None:
                raise ValueError(
                    "LagrangianCallback: the model's env has no LagrangianVecEnv to penalize "
                    "(wrap the training env in agents.lagrangian.LagrangianVecEnv)"
                )
            self.penalized = found  # type: ignore[assignment]

    def _on_step(self) -> bool:
        return True

    def _on_rollout_end(self) -> None:
        assert self.penalized is not None  # set by _init_callback
        costs = self.penalized.pop_episode_costs()
        mean_cost = float(np.mean(costs)) if costs else None
        if mean_cost is not None:
            self.penalized.multiplier = dual_ascent(
                self.penalized.multiplier, mean_cost, self.settings
            )
            self.logger.record("lagrangian/episode_cost", mean_cost)
        self.logger.record("lagrangian/multiplier", self.penalized.multiplier)
        self.history.append((int(self.num_timesteps), self.penalized.multiplier, mean_cost))
