"""Policies of every kind behind one interface, and the batched rollout that evaluates them.

Every policy evaluated here acts on a `SaferVectorEnv`: ``reset(env)`` at the start of the
episodes, then ``act(obs, env)`` each step, returning one action per env. Most policies look
only at ``obs``; model-based ones (the greedy planner) may read the env's estimator state.
All policies in one evaluation see the same plants and the same gyro noise, because the
vector env is reset with the same seeds for each (env i gets seed start + i). With a plant
file (the env's ``plant``), env i flies the file's plant i mod K instead of a drawn one.

With the rate shield on, a policy's action that the shield masks is flown as a coast (the
scripted maneuvers and the open-loop plans send theirs regardless); `rollout` counts them.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from massprops_env.policies import scripted_policy
from massprops_env.vector_env import SaferVectorEnv


class Policy(Protocol):
    """What `rollout` needs of a policy."""

    name: str

    def reset(self, env: SaferVectorEnv) -> None: ...

    def act(self, obs: np.ndarray, env: SaferVectorEnv) -> np.ndarray: ...


class ScriptedPolicy:
    """The paper's maneuver ``maneuver`` ("single", "triple", "thrusting") through env actions
    (in a shielded env the shield coasts what it masks, and `rollout` counts it)."""

    def __init__(self, maneuver: str, name: str | None = None):
        self.maneuver = maneuver
        self.name = name or maneuver
        self._policy = None

    def reset(self, env: SaferVectorEnv) -> None:
        self._policy = scripted_policy(self.maneuver, env.config)

    def act(self, obs, env):
        return self._policy.predict(obs)[0]


class CoastPolicy:
    """Never fires (the body stays at rest: Phi stays rank-deficient)."""

    name = "coast"

    def reset(self, env):
        pass

    def act(self, obs, env):
        return np.zeros(env.action_space.shape, dtype=np.int64)


class RandomPolicy:
    """Uniformly random actions from a generator seeded per evaluation."""

    name = "random"

    def __init__(self, seed: int = 0):
        self.seed = seed

    def reset(self, env):
        env.action_space.seed(self.seed)

    def act(self, obs, env):
        return env.action_space.sample()


class SB3Policy:
    """A trained stable-baselines3 model or policy (anything with SB3's ``predict``;
    deterministic actions), with its VecNormalize observation statistics (``obs_rms``: mean
    and var; ``clip_obs``, ``epsilon`` as VecNormalize's) if it was trained with them."""

    def __init__(
        self,
        model: Any,
        name: str = "ppo",
        obs_rms: Any = None,
        clip_obs: float = 10.0,
        epsilon: float = 1e-8,
    ):
        self.model = model
        self.name = name
        self.obs_rms = obs_rms
        self.clip_obs = clip_obs
        self.epsilon = epsilon

    def reset(self, env):
        pass

    def act(self, obs, env):
        if self.obs_rms is not None:
            obs = np.clip(
                (obs - self.obs_rms.mean) / np.sqrt(self.obs_rms.var + self.epsilon),
                -self.clip_obs,
                self.clip_obs,
            ).astype(np.float32)
        action, _ = self.model.predict(obs, deterministic=True)
        return action


@dataclass(frozen=True, eq=False)
class EpisodeResults:
    """Per-env outcome of the first episode of each env (arrays of length N).

    Attributes:
        eps_I, eps_R: final relative errors, percent (eps_R None in the inertia env).
        cond: final cond(Phi).
        jet_seconds: propellant used.
        peak_rate_deg_s: largest |w| of the episode.
        rate_violation: the episode ended on the rate limit.
        steps: decision steps taken.
        trace: env ``trace_env``'s episode step by step (for plots): end time of each
            interval (s), its gyro samples (rad/s), the commands fired, cond and eps_I after it.
        crlb_I, crlb_R: final Cramér–Rao bounds, percent (None unless the env tracks the
            information; crlb_R also None in the inertia env).
        posterior_I, posterior_shape, posterior_R: final posterior (Van Trees) bounds under
            the env's calibration priors, percent (None unless the env follows them;
            posterior_R also None in the inertia env).
        recordings: each env's first episode (`EpisodeRecording`), if the env records them.
        shielded_actions: how many of the episode's actions the rate shield replaced by a
            coast (None without the shield).
    """

    eps_I: np.ndarray
    eps_R: np.ndarray | None
    cond: np.ndarray
    jet_seconds: np.ndarray
    peak_rate_deg_s: np.ndarray
    rate_violation: np.ndarray
    steps: np.ndarray
    trace: dict[str, list]
    crlb_I: np.ndarray | None = None
    crlb_R: np.ndarray | None = None
    posterior_I: np.ndarray | None = None
    posterior_shape: np.ndarray | None = None
    posterior_R: np.ndarray | None = None
    recordings: list | None = None
    shielded_actions: np.ndarray | None = None


def evaluation_plants(env: SaferVectorEnv) -> list | None:
    """The reset option ``plant`` of an evaluation: with a plant file (K plants) env i flies
    plant i mod K; None otherwise (each env draws its plant from its seed)."""
    plants = env.engine.plant_list
    if not plants:
        return None
    return [plants[i % len(plants)] for i in range(env.num_envs)]


def rollout(policy: Policy, env: SaferVectorEnv, seed: int, trace_env: int = 0) -> EpisodeResults:
    """Run one episode in every env of ``env`` (reset with ``seed``; a plant file's plants
    by `evaluation_plants`) under ``policy``."""
    n = env.num_envs
    plants = evaluation_plants(env)
    obs, info = env.reset(seed=seed, options=None if plants is None else {"plant": plants})
    policy.reset(env)
    shielded = np.zeros(n, dtype=np.int64) if "shielded" in info else None
    finished = np.zeros(n, dtype=bool)
    final: dict[str, np.ndarray] = {}
    steps = np.zeros(n, dtype=np.int64)
    trace: dict[str, list] = {"t": [], "samples": [], "fired": [], "cond": [], "eps_I": []}
    interval = env.config.decision_interval
    while not finished.all():
        actions = np.asarray(policy.act(obs, env))
        table = env.engine.table
        row = table.flat_index(actions)[trace_env]
        fired = table.fired_parts[row, env.engine.jets_allowed()[trace_env]]
        obs, _, terminated, truncated, info = env.step(actions)
        ended = terminated | truncated
        live = ~finished
        steps[live] += 1
        # SAME_STEP puts an ending episode's last info in final_info, NEXT_STEP in info itself
        source = info["final_info"] if ended.any() and "final_info" in info else info
        if not finished[trace_env]:
            record = source if ended[trace_env] else info
            trace["t"].append(float(steps[trace_env] * interval))
            trace["samples"].append(env.engine.samples[trace_env].copy())
            trace["fired"].append(tuple(fired))
            trace["cond"].append(float(record["cond"][trace_env]))
            trace["eps_I"].append(float(record["eps_I"][trace_env]))
        if shielded is not None:  # an ending step's flag is in its last info
            shielded += live & np.where(ended, source["shielded"], info["shielded"])
        new = ended & live
        for key in (
            "eps_I",
            "eps_R",
            "cond",
            "jet_seconds_used",
            "peak_rate_deg_s",
            "rate_limit_exceeded",
            "crlb_I",
            "crlb_R",
            "posterior_I",
            "posterior_shape",
            "posterior_R",
            "recording",
        ):
            if key in source:
                final.setdefault(key, np.empty(n, dtype=source[key].dtype))
                final[key][new] = source[key][new]
        finished |= ended
    return EpisodeResults(
        eps_I=final["eps_I"],
        eps_R=final.get("eps_R"),
        cond=final["cond"],
        jet_seconds=final["jet_seconds_used"],
        peak_rate_deg_s=final["peak_rate_deg_s"],
        rate_violation=final["rate_limit_exceeded"],
        steps=steps,
        trace=trace,
        crlb_I=final.get("crlb_I"),
        crlb_R=final.get("crlb_R"),
        posterior_I=final.get("posterior_I"),
        posterior_shape=final.get("posterior_shape"),
        posterior_R=final.get("posterior_R"),
        recordings=list(final["recording"]) if "recording" in final else None,
        shielded_actions=shielded,
    )
