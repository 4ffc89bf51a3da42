"""CleanRL's PPO for discrete actions (``ppo.py``), trimmed to one file that imports only
gymnasium, numpy and torch (and the standard library): a third party's trainer, which meets
the envs by their Gymnasium ids alone.

The env comes through ``gym.make("massprops_env:" + env_id)``, which imports the package by
itself (an id that already names its module, ``"module:id"``, is made as it is). Episodes run
in a ``gym.vector.SyncVectorEnv`` of such envs with Gymnasium's SAME_STEP autoreset, the
convention CleanRL's loop is written for (the observation after an episode's end is the next
episode's first); as in CleanRL, a truncation is treated as an end (no bootstrap).

The API (stable; other tests import it as ``tests.cleanrl_ppo``):

- ``Agent(envs)``: CleanRL's actor-critic, two tanh MLPs of 64 and 64 units with orthogonal
  initialisation, for a ``Discrete`` action space on a flat ``Box`` observation; ``envs`` is
  any vector env (its ``single_observation_space`` and ``single_action_space`` are read).
  ``get_value(x)`` is the critic's value (n, 1), ``get_action_and_value(x, action=None)``
  returns (action, log-probability, entropy, value) with an action sampled when none is
  given, and ``greedy(x)`` the most probable action (n,), for a float32 tensor ``x``
  (n, observation size). ``log`` is a dict of the training run (below), empty before.
- ``train(env_id, total_timesteps, num_envs=4, num_steps=128, seed=1, *,
  hyperparameters=None) -> Agent``: trains a new agent for ``total_timesteps`` env steps (a
  whole number of batches of ``num_envs * num_steps``, rounded down, at least one), seeded
  by ``seed`` (Python, numpy and torch, and the envs' resets). ``hyperparameters`` is a
  `Hyperparameters` (CleanRL's defaults). The returned agent's ``log`` holds
  ``global_step``, ``updates``, ``episode_returns`` (every finished episode's return, in
  order), ``parameter_change`` (the L2 norm of the parameters' change over the training)
  and the last update's ``policy_loss``, ``value_loss``, ``entropy`` and ``approx_kl``.

From the command line, one JSON line per id (``{"env_id": ..., **agent.log}``) on stdout::

    python tests/cleanrl_ppo.py --env-id MassProps/SaferInertiaCrew-v0 --total-timesteps 2048
"""

from __future__ import annotations

import argparse
import json
import random
import sys
from dataclasses import dataclass, fields
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode
from torch import nn
from torch.distributions.categorical import Categorical


@dataclass(frozen=True)
class Hyperparameters:
    """PPO's settings, CleanRL's defaults (``ppo.py``)."""

    learning_rate: float = 2.5e-4
    anneal_lr: bool = True
    gamma: float = 0.99
    gae_lambda: float = 0.95
    num_minibatches: int = 4
    update_epochs: int = 4
    norm_adv: bool = True
    clip_coef: float = 0.2
    clip_vloss: bool = True
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    max_grad_norm: float = 0.5


def env_name(env_id: str) -> str:
    """The name ``gym.make`` gets: ``"massprops_env:" + env_id`` (an id with a module kept)."""
    return env_id if ":" in env_id else "massprops_env:" + env_id


def make_envs(env_id: str, num_envs: int) -> gym.vector.SyncVectorEnv:
    """``num_envs`` envs of ``env_id`` in a SAME_STEP ``SyncVectorEnv``; ValueError unless
    their actions are ``Discrete`` and their observations a ``Box``."""
    envs = gym.vector.SyncVectorEnv(
        [lambda: gym.make(env_name(env_id)) for _ in range(num_envs)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    if not isinstance(envs.single_action_space, gym.spaces.Discrete):
        raise ValueError(
            f"{env_id}: PPO here needs Discrete actions, not {envs.single_action_space}"
        )
    if not isinstance(envs.single_observation_space, gym.spaces.Box):
        raise ValueError(f"{env_id}: PPO here needs a Box observation space")
    return envs


def layer_init(layer: nn.Linear, std: float = float(np.sqrt(2)), bias_const: float = 0.0):
    """CleanRL's initialisation: orthogonal weights of gain ``std``, constant biases."""
    nn.init.orthogonal_(layer.weight, std)
    nn.init.constant_(layer.bias, bias_const)
    return layer


class Agent(nn.Module):
    """CleanRL's actor-critic for a Discrete action space (module docstring)."""

    def __init__(self, envs: Any):
        super().__init__()
        obs_size = int(np.prod(envs.single_observation_space.shape))
        n_actions = int(envs.single_action_space.n)
        self.critic = nn.Sequential(
            layer_init(nn.Linear(obs_size, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 1), std=1.0),
        )
        self.actor = nn.Sequential(
            layer_init(nn.Linear(obs_size, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, 64)),
            nn.Tanh(),
            layer_init(nn.Linear(64, n_actions), std=0.01),
        )
        self.log: dict[str, Any] = {}

    def get_value(self, x: torch.Tensor) -> torch.Tensor:
        return self.critic(x)

    def get_action_and_value(self, x: torch.Tensor, action: torch.Tensor | None = None):
        probs = Categorical(logits=self.actor(x))
        if action is None:
            action = probs.sample()
        return action, probs.log_prob(action), probs.entropy(), self.critic(x)

    def greedy(self, x: torch.Tensor) -> torch.Tensor:
        """The most probable action of each observation (n,)."""
        return self.actor(x).argmax(dim=-1)


@dataclass
class Rollout:
    """One batch of experience, (num_steps, num_envs) per entry (CleanRL's storage)."""

    obs: torch.Tensor
    actions: torch.Tensor
    logprobs: torch.Tensor
    rewards: torch.Tensor
    dones: torch.Tensor
    values: torch.Tensor

    @classmethod
    def empty(cls, num_steps: int, envs: gym.vector.SyncVectorEnv) -> Rollout:
        shape = (num_steps, envs.num_envs)
        obs = torch.zeros(shape + envs.single_observation_space.shape)
        return cls(obs, *(torch.zeros(shape) for _ in range(5)))


def _parameters(agent: Agent) -> torch.Tensor:
    return torch.cat([p.detach().reshape(-1).clone() for p in agent.parameters()])


def collect(agent: Agent, envs, rollout: Rollout, state: dict[str, Any]) -> None:
    """Fill ``rollout`` with the next steps from ``state`` (its ``obs``, ``done``, the running
    ``returns`` of each env's episode and the finished ``episode_returns``)."""
    for step in range(rollout.obs.shape[0]):
        rollout.obs[step], rollout.dones[step] = state["obs"], state["done"]
        with torch.no_grad():
            action, logprob, _, value = agent.get_action_and_value(state["obs"])
        rollout.values[step] = value.flatten()
        rollout.actions[step], rollout.logprobs[step] = action, logprob
        obs, reward, terminations, truncations, _ = envs.step(action.numpy())
        done = np.logical_or(terminations, truncations)
        rollout.rewards[step] = torch.tensor(reward, dtype=torch.float32)
        state["returns"] += reward
        state["episode_returns"] += [float(r) for r in state["returns"][done]]
        state["returns"][done] = 0.0
        state["obs"] = torch.tensor(obs, dtype=torch.float32)
        state["done"] = torch.tensor(done, dtype=torch.float32)


def advantages(
    agent: Agent, rollout: Rollout, state: dict[str, Any], hp: Hyperparameters
) -> tuple[torch.Tensor, torch.Tensor]:
    """GAE advantages and the returns (advantages + values) of ``rollout``."""
    num_steps = rollout.obs.shape[0]
    with torch.no_grad():
        next_value = agent.get_value(state["obs"]).reshape(1, -1)
        adv = torch.zeros_like(rollout.rewards)
        lastgaelam = torch.zeros(rollout.rewards.shape[1])
        for t in reversed(range(num_steps)):
            if t == num_steps - 1:
                nextnonterminal, nextvalues = 1.0 - state["done"], next_value
            else:
                nextnonterminal, nextvalues = 1.0 - rollout.dones[t + 1], rollout.values[t + 1]
            delta = rollout.rewards[t] + hp.gamma * nextvalues * nextnonterminal - rollout.values[t]
            lastgaelam = delta + hp.gamma * hp.gae_lambda * nextnonterminal * lastgaelam
            adv[t] = lastgaelam
    return adv, adv + rollout.values


def _minibatch_loss(agent: Agent, batch: dict[str, torch.Tensor], hp: Hyperparameters):
    """(loss, its parts) of one minibatch: the clipped surrogate, the (clipped) value loss
    and the entropy bonus."""
    _, newlogprob, entropy, newvalue = agent.get_action_and_value(
        batch["obs"], batch["actions"].long()
    )
    logratio = newlogprob - batch["logprobs"]
    ratio = logratio.exp()
    with torch.no_grad():
        approx_kl = ((ratio - 1) - logratio).mean()
    mb_adv = batch["advantages"]
    if hp.norm_adv:
        mb_adv = (mb_adv - mb_adv.mean()) / (mb_adv.std() + 1e-8)
    pg_loss = torch.max(
        -mb_adv * ratio, -mb_adv * torch.clamp(ratio, 1 - hp.clip_coef, 1 + hp.clip_coef)
    ).mean()
    newvalue = newvalue.view(-1)
    v_loss_unclipped = (newvalue - batch["returns"]) ** 2
    if hp.clip_vloss:
        v_clipped = batch["values"] + torch.clamp(
            newvalue - batch["values"], -hp.clip_coef, hp.clip_coef
        )
        v_loss = 0.5 * torch.max(v_loss_unclipped, (v_clipped - batch["returns"]) ** 2).mean()
    else:
        v_loss = 0.5 * v_loss_unclipped.mean()
    entropy_loss = entropy.mean()
    loss = pg_loss - hp.ent_coef * entropy_loss + v_loss * hp.vf_coef
    parts = {
        "policy_loss": pg_loss.item(),
        "value_loss": v_loss.item(),
        "entropy": entropy_loss.item(),
        "approx_kl": approx_kl.item(),
    }
    return loss, parts


def update(
    agent: Agent,
    optimizer: torch.optim.Optimizer,
    batch: dict[str, torch.Tensor],
    hp: Hyperparameters,
    rng: np.random.Generator,
) -> dict[str, float]:
    """``hp.update_epochs`` epochs of minibatch steps on the flattened ``batch``; the last
    minibatch's loss parts."""
    batch_size = batch["obs"].shape[0]
    minibatch_size = max(batch_size // hp.num_minibatches, 1)
    indices = np.arange(batch_size)
    parts: dict[str, float] = {}
    for _ in range(hp.update_epochs):
        rng.shuffle(indices)
        for start in range(0, batch_size, minibatch_size):
            chosen = torch.as_tensor(indices[start : start + minibatch_size])
            loss, parts = _minibatch_loss(agent, {k: v[chosen] for k, v in batch.items()}, hp)
            optimizer.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(agent.parameters(), hp.max_grad_norm)
            optimizer.step()
    return parts


def _flat_batch(rollout: Rollout, adv: torch.Tensor, returns: torch.Tensor) -> dict:
    obs_shape = rollout.obs.shape[2:]
    return {
        "obs": rollout.obs.reshape((-1, *obs_shape)),
        "actions": rollout.actions.reshape(-1),
        "logprobs": rollout.logprobs.reshape(-1),
        "advantages": adv.reshape(-1),
        "returns": returns.reshape(-1),
        "values": rollout.values.reshape(-1),
    }


def train(
    env_id: str,
    total_timesteps: int,
    num_envs: int = 4,
    num_steps: int = 128,
    seed: int = 1,
    *,
    hyperparameters: Hyperparameters | None = None,
) -> Agent:
    """A new `Agent` trained by PPO on ``env_id`` (module docstring)."""
    hp = hyperparameters or Hyperparameters()
    random.seed(seed)
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    envs = make_envs(env_id, num_envs)
    agent = Agent(envs)
    start = _parameters(agent)
    optimizer = torch.optim.Adam(agent.parameters(), lr=hp.learning_rate, eps=1e-5)
    iterations = max(total_timesteps // (num_envs * num_steps), 1)
    obs, _ = envs.reset(seed=seed)
    envs.action_space.seed(seed)
    state: dict[str, Any] = {
        "obs": torch.tensor(obs, dtype=torch.float32),
        "done": torch.zeros(num_envs),
        "returns": np.zeros(num_envs),
        "episode_returns": [],
    }
    rollout = Rollout.empty(num_steps, envs)
    parts: dict[str, float] = {}
    for iteration in range(iterations):
        if hp.anneal_lr:
            optimizer.param_groups[0]["lr"] = (1.0 - iteration / iterations) * hp.learning_rate
        collect(agent, envs, rollout, state)
        adv, returns = advantages(agent, rollout, state, hp)
        parts = update(agent, optimizer, _flat_batch(rollout, adv, returns), hp, rng)
    envs.close()
    agent.log = {
        "global_step": iterations * num_envs * num_steps,
        "updates": iterations,
        "episode_returns": state["episode_returns"],
        "parameter_change": float(torch.linalg.norm(_parameters(agent) - start)),
        **parts,
    }
    return agent


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n", 1)[0])
    parser.add_argument("--env-id", nargs="+", required=True, help="one or more env ids")
    parser.add_argument("--total-timesteps", type=int, default=500_000)
    parser.add_argument("--num-envs", type=int, default=4)
    parser.add_argument("--num-steps", type=int, default=128)
    parser.add_argument("--seed", type=int, default=1)
    defaults = Hyperparameters()
    for f in fields(Hyperparameters):
        if f.type in ("int", "float"):
            kind = int if f.type == "int" else float
            parser.add_argument(
                f"--{f.name.replace('_', '-')}", type=kind, default=getattr(defaults, f.name)
            )
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    torch.set_num_threads(1)
    given = {
        f.name: getattr(args, f.name) for f in fields(Hyperparameters) if hasattr(args, f.name)
    }
    hp = Hyperparameters(**given)
    for env_id in args.env_id:
        agent = train(
            env_id,
            args.total_timesteps,
            args.num_envs,
            args.num_steps,
            args.seed,
            hyperparameters=hp,
        )
        print(json.dumps({"env_id": env_id, **agent.log}), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
