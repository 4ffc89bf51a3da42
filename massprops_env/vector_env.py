"""A natively vectorized SAFER env: N plants stepped at once by the shared episode engine."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from massprops_env.config import EnvConfig, check_keys
from massprops_env.core.engine.batch import EpisodeBatch
from massprops_env.core.engine.observation import observation_names
from massprops_env.env import RESET_OPTIONS, check_plant_option, make_spaces


class SaferVectorEnv(VectorEnv):
    """N SAFER envs in one: the same spaces, dynamics, estimator and rewards as `SaferEnv`.

    The ids' ``vector_entry_point``: ``gym.make_vec("MassProps/SaferInertia-v0", num_envs=N,
    vectorization_mode="vector_entry_point")`` builds it. One `EpisodeBatch` of N bodies
    steps every env through the compiled core (on all cores from 16 envs up), so under the
    same seeds it gives the same observations, rewards, terminations, truncations and infos
    as N single envs in a ``SyncVectorEnv`` with the same autoreset mode.

    ## Autoreset (``autoreset_mode``)
    NEXT_STEP by default, as Gymnasium's own vector envs, so
    that Gymnasium's vector wrappers (``NormalizeObservation``, ``RecordEpisodeStatistics``,
    ...) compose with it; this is also what RLlib's env runner expects. The ending step
    returns the episode's last observation and info (and ``info["recording"]`` if recorded);
    the next ``step`` ignores that env's action, resets it and returns the new episode's
    observation and info with reward 0, not terminated, not truncated. SAME_STEP
    (stable-baselines3's convention, which `massprops_env.sb3.make_sb3_vec_env` and the
    evaluation ask for): an env that terminates or truncates is reset inside the same
    ``step``; the returned observation and info are the new episode's, and the last step's
    are in ``info["final_obs"]`` (an object array, None for envs that did not end) and
    ``info["final_info"]`` (a dict of arrays), each with its ``_final_obs``/``_final_info``
    mask, as Gymnasium's vector envs do. Either way every env draws the same episodes from
    its seed, and an episode's ``episode_cost`` (`SaferEnv`'s Info) is in its last info,
    masked by ``_episode_cost`` to the envs whose episode the env itself ended.

    ## Seeding
    ``reset(seed=s)`` seeds env i with s + i (a list seeds each env); every env draws
    its plant and gyro noise from its own generator, also on autoreset.

    ## Reset options
    ``options={"plant": p}`` as for `SaferEnv` (a plant name or a
    ``MassProperties``, for every env), or a list of N ``MassProperties``: env i then flies
    the i-th (its gyro noise still drawn from its own generator; with the rate shield on, each
    must lie in the shield's plants). An autoreset draws from the configured plants again.

    ## Arguments

    Args:
        num_envs: N.
        max_episode_steps: truncate after this many steps (as Gymnasium's TimeLimit would);
            the env's own ``episode_duration`` still applies.
        render_mode: not supported (None).
        autoreset_mode: ``AutoresetMode.NEXT_STEP`` (default) or ``SAME_STEP``, or their
            values "NextStep" / "SameStep"; ``metadata["autoreset_mode"]`` says which.
        info_keys: the info entries built every step (all by default; ``"episode_cost"`` names
            the finished episodes' costs); an empty tuple builds none (the final
            observations and recordings still come), which is what training
            through `massprops_env.sb3` asks for: the info arrays of N envs cost more than
            the compiled step of 16.
        **kwargs: `EnvConfig` fields, as for the single env.

    ## Version History
    - v0: the default autoreset mode is NEXT_STEP, Gymnasium's (it was SAME_STEP before
      version 0.2.0 of the package; pass ``autoreset_mode="SameStep"`` for that).
    """

    metadata = {"autoreset_mode": AutoresetMode.NEXT_STEP, "render_modes": []}

    def __init__(
        self,
        num_envs: int = 1,
        max_episode_steps: int | None = None,
        render_mode: str | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        info_keys: tuple[str, ...] | None = None,
        **kwargs: Any,
    ):
        if not isinstance(num_envs, (int, np.integer)) or num_envs < 1:
            raise ValueError(f"num_envs={num_envs!r}: must be a positive integer")
        if render_mode is not None:
            raise ValueError(f"render_mode={render_mode!r}: the vector env does not render")
        modes = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP)
        if autoreset_mode not in modes and autoreset_mode not in [m.value for m in modes]:
            raise ValueError(
                f"autoreset_mode={autoreset_mode!r}: must be one of "
                f"{', '.join(repr(m.value) for m in modes)}"
            )
        self.autoreset_mode = AutoresetMode(autoreset_mode)
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.config = EnvConfig.from_kwargs(**kwargs)
        if max_episode_steps is not None and (
            not isinstance(max_episode_steps, (int, np.integer)) or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps={max_episode_steps!r}: must be a positive integer")
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.render_mode = None
        self.engine = EpisodeBatch(self.config.episode_params(), self.num_envs)
        self.single_action_space, self.single_observation_space = make_spaces(self.engine.params)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.observation_names = observation_names(self.engine.params)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs
        self._started = False
        self._everyone = np.arange(self.num_envs)
        self._ended = np.zeros(self.num_envs, dtype=bool)  # NEXT_STEP: reset on the next step
        self._mask_keys: dict[str, str] = {}  # info key -> its "_key" mask's key
        if info_keys is not None and (
            isinstance(info_keys, str) or not all(isinstance(k, str) for k in info_keys)
        ):
            raise ValueError(f"info_keys={info_keys!r}: must be a tuple of info entry names")
        self.info_keys = None if info_keys is None else tuple(info_keys)

    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        options = dict(options or {})
        check_keys(options, RESET_OPTIONS, "reset option")
        plants = check_plant_option(options.get("plant"), self.num_envs)
        if isinstance(seed, (int, np.integer)):
            seeds = [int(seed) + i for i in range(self.num_envs)]
        elif seed is None:
            seeds = [None] * self.num_envs
        else:
            seeds = list(seed)
            if len(seeds) != self.num_envs:
                raise ValueError(f"reset needs {self.num_envs} seeds, got {len(seeds)}")
        for i, s in enumerate(seeds):
            if s is not None or self._rngs[i] is None:
                self._rngs[i], _ = seeding.np_random(s)
        out = self.engine.reset(self._everyone, self._rngs, plants)  # type: ignore[arg-type]
        self._started = True
        self._ended[:] = False
        return out.obs, self._vector_info(self._engine_info(self._everyone))

    def step(
        self, actions: Any
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._started:
            raise RuntimeError("call reset() before step()")
        actions = self._checked_actions(actions)
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            return self._step_next(actions)
        obs, reward, terminated, truncated, info, done, own = self._advance(actions)
        if done.size:
            final_obs = np.full(self.num_envs, None, dtype=object)
            for i in done:
                final_obs[i] = obs[i].copy()
            mask = np.zeros(self.num_envs, dtype=bool)
            mask[done] = True
            final_info = {}
            for key, value in info.items():
                if key.startswith("_"):
                    continue
                masked = np.zeros_like(value)
                masked[done] = value[done]
                final_info[key], final_info[f"_{key}"] = masked, mask.copy()
            if self.config.record_episode:
                final_info["recording"], final_info["_recording"] = self._recordings(done)
            if own.size and self._builds("episode_cost"):
                final_info["episode_cost"], final_info["_episode_cost"] = self._episode_costs(own)
            self._write_reset(done, self._reset_envs(done), obs, info)
            info.update(
                final_obs=final_obs, _final_obs=mask, final_info=final_info, _final_info=mask.copy()
            )
        return obs, reward, terminated, truncated, info

    def _advance(
        self, actions: np.ndarray, hold: np.ndarray | None = None
    ) -> tuple[
        np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any], np.ndarray, np.ndarray
    ]:
        """Step every env; (obs, reward, terminated, truncated, info, the envs that ended, the
        envs that the env itself ended: terminated or out of `episode_duration`)."""
        out = self.engine.step(actions, hold)
        obs, info = out.obs, self._vector_info(self._engine_info(self._everyone))
        terminated, truncated = out.terminated, out.truncated
        own = np.flatnonzero(terminated | truncated)
        if self.max_episode_steps is not None:
            truncated = truncated | ((self.engine.steps >= self.max_episode_steps) & ~terminated)
        done = np.flatnonzero(terminated | truncated)
        return obs, out.reward, terminated, truncated, info, done, own

    def _step_next(
        self, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """NEXT_STEP autoreset: envs that ended on the last step are reset instead of stepped
        (their plant and noise drawn from their generators exactly as SAME_STEP would)."""
        ended = np.flatnonzero(self._ended)
        # Reset before the step (held through it), so the kernel never steps an ended episode.
        fresh_obs = self._reset_envs(ended) if ended.size else None
        obs, reward, terminated, truncated, info, done, own = self._advance(actions, hold=ended)
        if ended.size:
            self._write_reset(ended, fresh_obs, obs, info)  # type: ignore[arg-type]
            reward[ended] = 0.0
            terminated[ended] = truncated[ended] = False
            done, own = np.setdiff1d(done, ended), np.setdiff1d(own, ended)
        self._ended[:] = False
        self._ended[done] = True
        if done.size and self.config.record_episode:
            info["recording"], info["_recording"] = self._recordings(done)
        if own.size and self._builds("episode_cost"):
            info["episode_cost"], info["_episode_cost"] = self._episode_costs(own)
        return obs, reward, terminated, truncated, info

    def _reset_envs(self, index: np.ndarray) -> np.ndarray:
        """Start new episodes in envs ``index`` from their own generators; their first obs."""
        return self.engine.reset(index, [self._rngs[i] for i in index]).obs  # type: ignore[arg-type, misc]

    def _write_reset(
        self, index: np.ndarray, fresh_obs: np.ndarray, obs: np.ndarray, info: dict[str, Any]
    ) -> None:
        """Put the new episodes' first observation and info into this step's outputs."""
        obs[index] = fresh_obs
        for key, value in self._engine_info(index).items():
            info[key][index] = value

    def _recordings(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The finished episodes of envs ``index`` (an object array, None elsewhere) and
        their mask."""
        recordings = np.full(self.num_envs, None, dtype=object)
        mask = np.zeros(self.num_envs, dtype=bool)
        for i in index:
            recordings[i] = self.engine.recording(i)
        mask[index] = True
        return recordings, mask

    def _episode_costs(self, index: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The finished episodes' costs of envs ``index`` (0 elsewhere) and their mask."""
        costs = np.zeros(self.num_envs)
        mask = np.zeros(self.num_envs, dtype=bool)
        costs[index] = self.engine.episode_cost[index]
        mask[index] = True
        return costs, mask

    def _builds(self, key: str) -> bool:
        """The info entry ``key`` is asked for (``info_keys``)."""
        return self.info_keys is None or key in self.info_keys

    def action_masks(self) -> np.ndarray:
        """Valid actions of every env now (N, 13) or (N, 18)."""
        return self.engine.action_masks()

    def _checked_actions(self, actions: Any) -> np.ndarray:
        try:
            actions = np.asarray(actions)
        except (TypeError, ValueError) as error:
            raise ValueError(f"actions {actions!r} are not an array") from error
        if actions.shape == (self.num_envs, 1) and self.config.action_mode == "discrete":
            actions = actions[:, 0]  # the (N, 1) column that some RL libraries give
        expected = self.action_space.shape
        if actions.shape != expected or not np.issubdtype(actions.dtype, np.integer):
            raise ValueError(
                f"actions must be integers of shape {expected}, got {actions.dtype} {actions.shape}"
            )
        space = self.single_action_space
        high = space.nvec if self.config.action_mode == "multidiscrete" else space.n  # type: ignore[attr-defined]
        if actions.min() >= 0 and (actions < high).all():  # the common case, in two reductions
            return actions
        valid = ((actions >= 0) & (actions < high)).reshape(self.num_envs, -1).all(axis=1)
        bad = np.flatnonzero(~valid).tolist()
        raise ValueError(f"actions of envs {bad} are not in {space}: {actions[bad].tolist()}")

    def _engine_info(self, index: np.ndarray) -> dict[str, np.ndarray]:
        """The engine's info of envs ``index``, only the entries ``info_keys`` names."""
        if self.info_keys is None:
            return self.engine.info(index)
        if not self.info_keys:
            return {}
        return {k: v for k, v in self.engine.info(index).items() if k in self.info_keys}

    def _vector_info(self, info: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
        """Gymnasium's vector info: every entry with its ``_key`` mask (every env has them)."""
        out: dict[str, np.ndarray] = {}
        everyone = np.ones(self.num_envs, dtype=bool)
        for key, value in info.items():
            out[key] = value
            out[self._mask_keys.get(key) or self._mask_key(key)] = everyone.copy()
        return out

    def _mask_key(self, key: str) -> str:
        self._mask_keys[key] = f"_{key}"
        return self._mask_keys[key]
