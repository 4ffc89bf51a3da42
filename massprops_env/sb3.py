"""stable-baselines3's `VecEnv` over a Gymnasium vector env with SAME_STEP autoreset.

SB3 (2.x) has no adapter for Gymnasium's `VectorEnv`: its VecEnv API differs (``reset``
returns observations only, ``step`` returns ``dones`` and a list of per-env info dicts, the
last observation of an episode goes in ``info["terminal_observation"]`` and a time-limit end
is ``info["TimeLimit.truncated"]``). `SaferSB3VecEnv` translates, so PPO trains on the native
`SaferVectorEnv` (one compiled step for all envs) instead of N Python envs.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import (
    VecEnv,
    VecEnvIndices,
    VecEnvObs,
    VecEnvStepReturn,
)


class SaferSB3VecEnv(VecEnv):
    """An SB3 ``VecEnv`` backed by a Gymnasium vector env (SAME_STEP autoreset).

    Seeding follows SB3: ``seed(s)`` makes the next ``reset`` seed env i with s + i;
    ``seed_each(seeds)`` gives every env a seed of its own instead (independent streams for
    runs whose seeds are close, as ``massprops train`` asks), and ``set_options`` passes reset
    options once. ``get_attr`` and ``env_method`` reach the
    vector env: an attribute or method result with a leading axis of ``num_envs`` is split
    per env (``env_method("action_masks")`` gives each env's mask, as
    ``sb3_contrib.MaskablePPO`` asks), anything else is the same for every env. ``set_attr``
    is refused: all envs share one engine and its config is frozen.

    Args:
        vector_env: e.g. ``gym.make_vec(env_id, num_envs=N,
            vectorization_mode="vector_entry_point", autoreset_mode="SameStep")``.
        info_keys: info entries copied into each env's info dict (all by default; a short
            list saves time at large N).
        time_limit_terminal: report an episode that reaches its time limit as a plain end
            (``TimeLimit.truncated`` False), so that SB3 does not bootstrap its return with
            the value of the last observation. Right for a fixed-horizon task whose
            observation carries the time (the env's elapsed fraction): there the time limit
            is part of the task, and a bootstrap from a state the value function never
            trains on is a bias that gamma = 1 lets grow without bound. False (SB3's
            convention): a time limit is a truncation, bootstrapped.
    """

    def __init__(
        self,
        vector_env: gym.vector.VectorEnv,
        info_keys: Sequence[str] | None = None,
        time_limit_terminal: bool = False,
    ):
        mode = vector_env.metadata.get("autoreset_mode")
        if mode != AutoresetMode.SAME_STEP:
            raise ValueError(f"the vector env must autoreset in SAME_STEP mode, it is {mode!r}")
        self.vector_env = vector_env
        self.info_keys = None if info_keys is None else tuple(info_keys)
        self.time_limit_terminal = bool(time_limit_terminal)
        self._actions: np.ndarray | None = None
        super().__init__(
            vector_env.num_envs, vector_env.single_observation_space, vector_env.single_action_space
        )

    # ------------------------------------------------------------------ VecEnv API
    def reset(self) -> VecEnvObs:
        seeds = self._seeds if any(s is not None for s in self._seeds) else None
        options = self._options[0] if self._options[0] else None
        if any(o != self._options[0] for o in self._options):
            raise ValueError("per-env reset options differ; the vector env takes one set")
        obs, info = self.vector_env.reset(seed=seeds, options=options)  # type: ignore[arg-type]
        self.reset_infos = self._split_info(info)
        self._reset_seeds()
        self._reset_options()
        return obs

    def seed_each(self, seeds: Sequence[int]) -> list[int]:
        """Make the next ``reset`` seed env i with ``seeds[i]`` (one non-negative int per env)."""
        seeds = [int(s) for s in seeds]
        if len(seeds) != self.num_envs or any(s < 0 for s in seeds):
            raise ValueError(f"seed_each needs {self.num_envs} non-negative seeds, got {seeds}")
        self._seeds = seeds  # type: ignore[assignment]
        return list(seeds)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        obs, rewards, terminated, truncated, info = self.vector_env.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        infos = self._split_info(info)
        if dones.any():
            final_info = self._split_info(info["final_info"])
            for i in np.flatnonzero(dones):
                # SB3 wants the finished episode's last info; the reset info is kept apart.
                self.reset_infos[i] = infos[i]
                infos[i] = final_info[i]
                infos[i]["terminal_observation"] = info["final_obs"][i]
        bootstrapped = truncated & ~terminated & (not self.time_limit_terminal)
        for i in range(self.num_envs):
            infos[i]["TimeLimit.truncated"] = bool(bootstrapped[i])
        return obs, np.asarray(rewards, dtype=np.float32), dones, infos

    def close(self) -> None:
        self.vector_env.close()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        return self._per_env(getattr(self.vector_env, attr_name), indices)

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(
            f"cannot set {attr_name!r}: the envs share one engine with a frozen config; "
            "make a new vector env instead"
        )

    def env_method(
        self,
        method_name: str,
        *method_args: Any,
        indices: VecEnvIndices = None,
        **method_kwargs: Any,
    ) -> list[Any]:
        method = getattr(self.vector_env, method_name)
        return self._per_env(method(*method_args, **method_kwargs), indices)

    def env_is_wrapped(
        self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None
    ) -> list[bool]:
        return [False] * len(list(self._get_indices(indices)))

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None] * self.num_envs

    # ------------------------------------------------------------------ helpers
    def _per_env(self, value: Any, indices: VecEnvIndices) -> list[Any]:
        split = (
            isinstance(value, np.ndarray) and value.ndim >= 1 and value.shape[0] == self.num_envs
        )
        return [value[i] if split else value for i in self._get_indices(indices)]

    def _split_info(self, info: dict[str, Any]) -> list[dict[str, Any]]:
        if self.info_keys == ():  # what training asks for: nothing to copy
            return [{} for _ in range(self.num_envs)]
        keys = [k for k in info if not k.startswith("_") and k not in ("final_obs", "final_info")]
        if self.info_keys is not None:
            keys = [k for k in keys if k in self.info_keys]
        columns = {k: info[k] for k in keys}
        out = []
        for i in range(self.num_envs):
            out.append(
                {
                    k: (v[i].copy() if v.ndim > 1 else v[i] if v.dtype == object else v[i].item())
                    for k, v in columns.items()
                    if info[f"_{k}"][i]
                }
            )
        return out


def make_sb3_vec_env(
    env_id: str,
    num_envs: int,
    seed: int | None = None,
    info_keys: Sequence[str] | None = None,
    time_limit_terminal: bool = False,
    **env_kwargs: Any,
) -> SaferSB3VecEnv:
    """The native vector env of ``env_id`` with ``num_envs`` envs in SAME_STEP autoreset
    (SB3's convention), as an SB3 VecEnv (``info_keys``, ``time_limit_terminal``: see
    `SaferSB3VecEnv`)."""
    vector_env = gym.make_vec(
        env_id,
        num_envs=num_envs,
        vectorization_mode="vector_entry_point",
        autoreset_mode=AutoresetMode.SAME_STEP,
        **({"info_keys": tuple(info_keys)} if info_keys is not None else {}),  # type: ignore[arg-type]
        **env_kwargs,
    )
    venv = SaferSB3VecEnv(vector_env, info_keys=info_keys, time_limit_terminal=time_limit_terminal)
    if seed is not None:
        venv.seed(seed)
    return venv
