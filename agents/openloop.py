"""The open-loop baseline: one jet timeline optimized offline by the cross-entropy method on
*training* plants, then replayed blind on other plants (``openloop``, and for the information
limit ``oed`` and ``oed_posterior``, the same search scoring the final Cramér–Rao bound and
the final posterior bound).

- `optimize_openloop` searches the timeline (its generation loop is `agents.cem.cem_search`)
  and returns an `OpenLoopPlan`, which `OpenLoopPolicy` replays (the `agents.rollout.Policy`
  protocol).
- `evaluate_sequences` flies given timelines in a `SaferVectorEnv` and scores each episode
  as the search does (`final_scores`, or the posterior bounds' figure); `replica_scores`
  scores timelines of several problems over several episodes each, in one env, which is
  what the oracle (`agents.oracle`) scores its per-plant timelines with as well.

Training plants have seeds from ``plant_seed_base`` (`TRAINING_SEED_BASE`, 900_000 by
default), disjoint from evaluation near 100_000 and validation near 500_000.
"""

from __future__ import annotations

import dataclasses
import json
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from agents.cem import CemSettings, cem_search, coast_probs
from massprops_env.config import ENV_DEFAULTS, EnvConfig
from massprops_env.core.engine.objective import OBJECTIVES
from massprops_env.core.physics.safer import COMMAND_NAMES
from massprops_env.policies import ELAPSED_INDEX
from massprops_env.vector_env import SaferVectorEnv

TRAINING_SEED_BASE = 900_000
"""First seed of the open-loop optimizer's training plants (evaluation uses seeds near
100_000 and validation near 500_000)."""


def resolve_env_kwargs(env_id: str, env_kwargs: dict[str, Any] | None = None) -> dict[str, Any]:
    """The full kwargs of env ``env_id`` with ``env_kwargs`` over its registered defaults."""
    if env_id not in ENV_DEFAULTS:
        raise ValueError(f"env_id={env_id!r}: must be one of {sorted(ENV_DEFAULTS)}")
    config = EnvConfig.from_kwargs(ENV_DEFAULTS[env_id].as_kwargs(), **dict(env_kwargs or {}))
    return config.as_kwargs()


# ----------------------------------------------------------------------------------------------
# Open loop: a jet timeline optimized offline by the cross-entropy method
# ----------------------------------------------------------------------------------------------


PLAN_STRUCTURE = ("action_mode", "decision_interval", "episode_duration")
"""The env config fields an open-loop timeline is tied to: a plan (and the oracle's
timelines) replays only in an env with the same (one action per decision step, of the same
form, for the same number of steps)."""


def choice_shape(config: EnvConfig) -> tuple[int, int]:
    """(dimensions per step, choices per dimension) of an open-loop timeline in an env of
    ``config``: (1, 13) discrete, (6, 3) multidiscrete."""
    return (1, len(COMMAND_NAMES)) if config.action_mode == "discrete" else (6, 3)


def final_scores(env_config: EnvConfig, eps_i, eps_r, violated) -> np.ndarray:
    """What the optimizer minimizes per episode: log10 of the final error (percent).

    In the full env the mean of log10 eps_I and log10 eps_R. Errors are clipped to the env's
    [error_floor_percent, error_cap_percent] and an episode flagged ``violated`` (it hit the
    rate limit, or the optimizer's margin below it) counts as the cap (100 % by default).
    """
    lo, hi = np.log10(env_config.error_floor_percent), np.log10(env_config.error_cap_percent)
    score = np.clip(np.log10(np.maximum(eps_i, 1e-300)), lo, hi)
    if eps_r is not None:
        score = 0.5 * (score + np.clip(np.log10(np.maximum(eps_r, 1e-300)), lo, hi))
    return np.where(violated, hi, score)


POSTERIOR_FALLBACK_PRIORS = "flight"
"""The priors of the posterior objective in a world that puts none in play (the clean one):
the flight preset's error bounds, the hardware's specification."""


def planning_priors(config: EnvConfig, priors: str | None) -> str | None:
    """The error preset whose bounds a posterior planner assumes: ``priors`` if given, else
    None (the world's own bounds) in a world with errors, else `POSTERIOR_FALLBACK_PRIORS`."""
    if priors is None and config.calibration_priors() is None:
        return POSTERIOR_FALLBACK_PRIORS
    return priors


def _posterior_scores(env_config: EnvConfig, final: dict, violated) -> np.ndarray:
    """The posterior objective per episode: the mean of log10 posterior_I, posterior_shape
    (and posterior_R in the full env), each clipped as in `final_scores`, the cap where
    ``violated`` (the "posterior" reward's e at the episode's end)."""
    lo, hi = np.log10(env_config.error_floor_percent), np.log10(env_config.error_cap_percent)
    keys = ("posterior_I", "posterior_shape") + (
        ("posterior_R",) if env_config.estimate_com else ()
    )
    logs = [np.clip(np.log10(np.maximum(final[k], 1e-300)), lo, hi) for k in keys]
    return np.where(violated, hi, np.mean(logs, axis=0))


def evaluate_sequences(
    env: SaferVectorEnv,
    seeds,
    actions: np.ndarray,
    rate_margin: float = 1.0,
    objective="lse",
    shielded: np.ndarray | None = None,
    *,
    plants: list | None = None,
) -> np.ndarray:
    """Replay open-loop ``actions`` (N, T) or (N, T, 6) in ``env`` reset with ``seeds`` (N)
    (and, if given, ``plants``: the reset option ``plant``, one `MassProperties` per env).

    Returns each env's `final_scores` of its first episode (N,), an episode whose peak |w|
    exceeded ``rate_margin`` x the rate limit counting as violated. With ``objective="crlb"``
    the scores are of the final bounds (``crlb_I``, ``crlb_R``: the env must track the
    information) instead of the errors; with ``objective="posterior"`` of the final
    posterior bounds (`_posterior_scores`: the env must follow them). With the env's rate
    shield, ``shielded`` (N, T) bool, if given, receives which of each episode's actions the
    shield flew as coasts.
    """
    if objective == "posterior":
        keys = ("posterior_I", "posterior_shape", "posterior_R")
    else:
        keys = ("eps_I", "eps_R") if objective == "lse" else ("crlb_I", "crlb_R")
    n, steps = env.num_envs, env.config.max_episode_steps
    if actions.shape[:2] != (n, steps):
        raise ValueError(f"actions must start with shape {(n, steps)}, got {actions.shape}")
    env.reset(seed=[int(s) for s in seeds], options=None if plants is None else {"plant": plants})
    done = np.zeros(n, dtype=bool)
    eps_i, eps_r, violated = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    figures = {key: np.zeros(n) for key in keys}
    limit = rate_margin * env.config.rate_limit_deg_s
    if shielded is not None:
        shielded[:] = False
    for t in range(steps):
        _, _, terminated, truncated, info = env.step(actions[:, t])
        if shielded is not None and "shielded" in info:  # an ending step's is in final_info
            last = info["final_info"] if "final_info" in info else info
            flags = np.where(terminated | truncated, last["shielded"], info["shielded"])
            shielded[:, t] = flags & ~done
        ended = (terminated | truncated) & ~done
        if ended.any():
            final = info["final_info"]
            if objective == "posterior" and keys[0] not in final:
                raise ValueError(
                    "objective='posterior' needs an env that follows the posterior bounds "
                    "(track_information=True and priors in play)"
                )
            for key in keys:
                if key in final:
                    figures[key][ended] = final[key][ended]
            eps_i[ended] = final[keys[0]][ended]
            if keys[1] in final:
                eps_r[ended] = final[keys[1]][ended]
            violated[ended] = final["rate_limit_exceeded"][ended] | (
                final["peak_rate_deg_s"][ended] > limit
            )
            done |= ended
        if done.all():
            break
    if objective == "posterior":
        return _posterior_scores(env.config, figures, violated)
    return final_scores(env.config, eps_i, eps_r if env.config.estimate_com else None, violated)


def replica_scores(
    env: SaferVectorEnv,
    timelines: np.ndarray,
    seeds: np.ndarray,
    rate_margin: float,
    objective: str,
    plants: list | None = None,
) -> tuple[np.ndarray, np.ndarray | None]:
    """Fly timelines (P, M, T, D) on R episodes each and score them (`agents.cem.ScoreFunction`).

    Problem p's timelines fly the episodes of reset seeds ``seeds[p]`` ((P, R) ints; with
    ``plants``, P `MassProperties`, on plant p), all P x M x R at once in ``env`` (which must
    hold that many envs): env (p M + m) R + r flies timeline m of problem p with seed
    ``seeds[p, r]``. A timeline's score is the median over its R episodes of
    `evaluate_sequences`' scores; with the env's rate shield, ``coasted`` (P, M, T) says which
    steps the shield flew as coasts in all R episodes (None without the shield).
    """
    n_problems, m, steps, dims = timelines.shape
    seeds = np.asarray(seeds)
    r = seeds.shape[1]
    replay = np.repeat(timelines.reshape(n_problems * m, steps, dims), r, axis=0)
    replay = replay[:, :, 0] if env.config.action_mode == "discrete" else replay
    env_seeds = np.broadcast_to(seeds[:, None, :], (n_problems, m, r)).reshape(-1)
    per_env = None if plants is None else [plant for plant in plants for _ in range(m * r)]
    shielded = np.zeros((replay.shape[0], steps), dtype=bool) if env.config.rate_shield else None
    scores = evaluate_sequences(
        env, env_seeds, replay, rate_margin, objective, shielded, plants=per_env
    ).reshape(n_problems, m, r)
    coasted = None
    if shielded is not None:
        coasted = shielded.reshape(n_problems, m, r, steps).all(axis=2)
    return np.median(scores, axis=2), coasted


def objective_env_kwargs(
    kwargs: dict[str, Any], objective: str, priors: str | None
) -> dict[str, Any]:
    """The env kwargs, over the env's ``kwargs``, that let episodes be scored for
    ``objective`` (`OBJECTIVES`): the tracked information for the bounds, and for the
    posterior bound the priors (`planning_priors`). ValueError for an unknown objective,
    priors for another objective than the posterior bound, or priors that put no prior in
    play (the posterior bound would then be the Cramér–Rao bound: use objective "crlb")."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective={objective!r}: must be one of {OBJECTIVES}")
    if objective != "posterior":
        if priors is not None:
            raise ValueError(f"priors={priors!r}: only the 'posterior' objective takes priors")
        return {"track_information": True} if objective == "crlb" else {}
    tracking: dict[str, Any] = {"track_information": True}
    resolved = planning_priors(EnvConfig.from_kwargs(**kwargs), priors)
    if resolved is not None:
        tracking["priors"] = resolved
    if EnvConfig.from_kwargs(**{**kwargs, **tracking}).calibration_priors() is None:
        raise ValueError(
            f"priors={priors!r}: puts no calibration prior in play, so the posterior bound "
            "is the Cramér–Rao bound; give priors with a nonzero bound or use objective 'crlb'"
        )
    return tracking


def decision_steps(obs: np.ndarray, config: EnvConfig) -> np.ndarray:
    """Each env's decision step (N,) ints, read from the observation's elapsed fraction."""
    elapsed = np.asarray(obs)[:, ELAPSED_INDEX].astype(np.float64)
    return np.rint(elapsed * config.max_episode_steps).astype(np.int64)


@dataclass(frozen=True, eq=False)
class OpenLoopPlan:
    """A jet timeline optimized offline, and what it was optimized for.

    Attributes:
        env_id: the registered env id the plan was optimized in.
        env_kwargs: the env's full kwargs (defaults merged in).
        actions: one action per decision step: (T,) ints for a discrete env, (T, 6) for a
            multidiscrete one.
        plant_seeds: seeds of the training plants (the env's reset seeds).
        objective: median over the training plants of log10 final error, percent (lower is
            better; see `final_scores`).
        settings: the optimizer's settings.
        history: best objective after every generation.
        wall_time_s: optimization time, s.
    """

    env_id: str
    env_kwargs: dict[str, Any]
    actions: np.ndarray
    plant_seeds: tuple[int, ...]
    objective: float
    settings: dict[str, Any] = field(default_factory=dict)
    history: tuple[float, ...] = ()
    wall_time_s: float = 0.0

    def __post_init__(self) -> None:
        actions = np.array(self.actions, dtype=np.int64)
        actions.setflags(write=False)
        object.__setattr__(self, "actions", actions)
        object.__setattr__(self, "plant_seeds", tuple(int(s) for s in self.plant_seeds))
        object.__setattr__(self, "history", tuple(float(h) for h in self.history))
        config = self.config
        steps = config.max_episode_steps
        shape = (steps,) if config.action_mode == "discrete" else (steps, 6)
        if actions.shape != shape:
            raise ValueError(
                f"plan actions must have shape {shape} for {self.env_id} with these kwargs, "
                f"got {actions.shape}"
            )
        high = len(COMMAND_NAMES) if config.action_mode == "discrete" else 3
        if actions.size and (actions.min() < 0 or actions.max() >= high):
            raise ValueError(f"plan actions must lie in [0, {high}), got {actions.tolist()}")

    @property
    def config(self) -> EnvConfig:
        """The env config the plan was optimized for."""
        return EnvConfig.from_kwargs(ENV_DEFAULTS[self.env_id].as_kwargs(), **self.env_kwargs)

    @property
    def jet_seconds(self) -> float:
        """Propellant the timeline asks for (the env refuses what exceeds its budget)."""
        from massprops_env.core.physics.jet_select import build_action_table
        from massprops_env.core.physics.safer import SaferModel

        config = self.config
        table = build_action_table(config.action_mode, SaferModel())
        rows = table.flat_index(self.actions)
        return float(table.requested_jets[rows].sum() * config.decision_interval)

    def to_dict(self) -> dict[str, Any]:
        return {
            "env_id": self.env_id,
            "env_kwargs": self.env_kwargs,
            "actions": self.actions.tolist(),
            "plant_seeds": list(self.plant_seeds),
            "objective": self.objective,
            "settings": self.settings,
            "history": list(self.history),
            "wall_time_s": self.wall_time_s,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> OpenLoopPlan:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ValueError(f"unknown open-loop plan keys {unknown}; known: {sorted(known)}")
        return cls(**data)

    def save(self, path: str | Path) -> None:
        """Write the plan as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=1) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> OpenLoopPlan:
        """Read a plan written by `save`."""
        path = Path(path)
        if not path.is_file():
            raise ValueError(f"open-loop plan {str(path)!r} does not exist")
        try:
            data = json.loads(path.read_text())
        except json.JSONDecodeError as error:
            raise ValueError(f"open-loop plan {str(path)!r} is not valid JSON: {error}") from None
        return cls.from_dict(data)


@dataclass(frozen=True)
class OpenLoopSettings:
    """The open-loop optimizer's settings (`optimize_openloop`), validated at construction:
    ValueError naming the bad field.

    Attributes:
        n_plants: training plants.
        population: timelines sampled per generation.
        generations: CEM iterations.
        elite: timelines the distribution is fitted to (best so far).
        smoothing: weight of the elite frequencies in each update, (0, 1].
        min_prob: floor of every action probability (keeps exploring), [0, 1 / choices).
        initial_coast_prob: initial probability of coasting at every step, (0, 1).
        rate_margin: share of the rate limit a training episode's peak |w| may reach, (0, 1].
        seed: seed of the sampling.
        plant_seed_base: first training-plant seed (keep it away from evaluation seeds).
        objective: "lse" (the onboard LSE's final error) or "crlb" (the final Cramér–Rao
            bound: optimal experiment design for an efficient estimator; the ``oed``
            baseline) or "posterior" (the final posterior bound under calibration priors;
            the ``oed_posterior`` baseline) (`OBJECTIVES`).
        priors: the posterior objective's priors (an error preset's name); None: the
            world's own error bounds, or `POSTERIOR_FALLBACK_PRIORS` in a world without
            errors (`objective_env_kwargs`: ValueError if they put no prior in play).
    """

    n_plants: int = 16
    population: int = 64
    generations: int = 40
    elite: int = 8
    smoothing: float = 0.7
    min_prob: float = 0.002
    initial_coast_prob: float = 0.7
    rate_margin: float = 0.95
    seed: int = 0
    plant_seed_base: int = TRAINING_SEED_BASE
    objective: str = "lse"
    priors: str | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.n_plants, (int, np.integer)) or self.n_plants < 1:
            raise ValueError(f"n_plants={self.n_plants!r}: must be a positive integer")
        _ = self.cem  # validates population, generations, elite, smoothing, min_prob
        if not 0.0 < self.rate_margin <= 1.0:
            raise ValueError(f"rate_margin={self.rate_margin!r}: must lie in (0, 1]")
        if not 0.0 < self.initial_coast_prob < 1.0:
            raise ValueError(f"initial_coast_prob={self.initial_coast_prob!r}: must lie in (0, 1)")
        for name in ("seed", "plant_seed_base"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 0:
                raise ValueError(f"{name}={value!r}: must be a non-negative integer")
        if self.objective not in OBJECTIVES:
            raise ValueError(f"objective={self.objective!r}: must be one of {OBJECTIVES}")
        if self.priors is not None and self.objective != "posterior":
            raise ValueError(f"priors={self.priors!r}: only the 'posterior' objective takes priors")

    @property
    def cem(self) -> CemSettings:
        """The generation loop's settings."""
        return CemSettings(
            self.population, self.generations, self.elite, self.smoothing, self.min_prob
        )

    def as_plan_settings(self, priors: str | None) -> dict[str, Any]:
        """What a plan records of these settings (`OpenLoopPlan.settings`): every field but
        the priors, and for the posterior objective the ``priors`` resolved for the world
        (None: the world's own bounds)."""
        settings = {
            f.name: getattr(self, f.name) for f in dataclasses.fields(self) if f.name != "priors"
        }
        if self.objective == "posterior":
            settings["priors"] = priors
        return settings


OPENLOOP_SETTINGS = tuple(f.name for f in dataclasses.fields(OpenLoopSettings))
"""`OpenLoopSettings`' fields: the keyword arguments `optimize_openloop` takes besides it."""


def openloop_settings(settings: OpenLoopSettings | None = None, **options: Any) -> OpenLoopSettings:
    """``settings`` (default `OpenLoopSettings()`) with the fields ``options`` over it;
    TypeError naming an option that is no field (`OPENLOOP_SETTINGS`)."""
    unknown = sorted(set(options) - set(OPENLOOP_SETTINGS))
    if unknown:
        raise TypeError(
            f"unknown open-loop settings {unknown}; known: {', '.join(OPENLOOP_SETTINGS)}"
        )
    if settings is None:
        return OpenLoopSettings(**options)
    if not isinstance(settings, OpenLoopSettings):
        raise TypeError(f"settings={settings!r}: must be an OpenLoopSettings")
    return dataclasses.replace(settings, **options) if options else settings


def optimize_openloop(
    env_id: str,
    env_kwargs: dict[str, Any] | None = None,
    settings: OpenLoopSettings | None = None,
    *,
    verbose: bool = False,
    **options: Any,
) -> OpenLoopPlan:
    """Optimize a jet timeline by the cross-entropy method on ``n_plants`` training plants.

    The search distribution is one independent categorical per decision step (per axis in a
    multidiscrete env), starting with probability ``initial_coast_prob`` on coast ("none")
    and the rest spread evenly. Each generation samples ``population`` timelines and replays
    every one on the same training plants with the same gyro noise, all at once in one
    `SaferVectorEnv` of ``population * n_plants`` envs (env j is reset with seed
    ``plant_seed_base + j % n_plants``). A timeline's objective is the median over the plants
    of `final_scores` (log10 final error; an episode whose peak |w| passed ``rate_margin`` x
    the rate limit counts as the error cap, so that the plan keeps a margin on plants it has
    not seen). The training plants are the env's (``plant``: around Table 2, the crew
    population, a plant file's). With the env's rate shield the timelines are flown shielded,
    and a command the shield flew as a coast on every training plant becomes a coast in the
    timeline before it is ranked (the same episodes, so the same score): the elite then
    learns the coasts the shield imposes, and a plan asks for no firing that none of its
    training plants could take. Since the evaluation is deterministic, the ``elite`` best
    timelines seen so far are kept across generations, and the distribution moves to their
    action frequencies, ``p <- (1 - smoothing) p + smoothing f_elite``, floored at
    ``min_prob`` (`agents.cem.cem_search`, with one problem: the training plants are the
    replicas of `replica_scores`). The env enforces the propellant budget (firings it cannot
    pay are refused), so any timeline is feasible.

    The same arguments give the same plan.

    Args:
        env_id, env_kwargs: the env (kwargs over the id's registered defaults).
        settings: the search's `OpenLoopSettings` (default: their defaults).
        verbose: print the progress of every generation.
        **options: `OpenLoopSettings` fields over ``settings`` (``n_plants=4``, ...).

    Returns:
        the best timeline found, as an `OpenLoopPlan`.
    """
    settings = openloop_settings(settings, **options)
    started = time.perf_counter()
    kwargs = resolve_env_kwargs(env_id, env_kwargs)
    tracking = objective_env_kwargs(kwargs, settings.objective, settings.priors)
    env = SaferVectorEnv(
        num_envs=settings.population * settings.n_plants,
        **{**kwargs, **tracking},
        autoreset_mode="SameStep",
    )
    plant_seeds = tuple(settings.plant_seed_base + i for i in range(settings.n_plants))
    found = _search(env, settings, plant_seeds, verbose)
    best = found.actions[0, 0]
    return OpenLoopPlan(
        env_id=env_id,
        env_kwargs=kwargs,
        actions=best[:, 0] if env.config.action_mode == "discrete" else best,
        plant_seeds=plant_seeds,
        objective=float(found.scores[0, 0]),
        settings=settings.as_plan_settings(tracking.get("priors")),
        history=tuple(found.history[0]),
        wall_time_s=time.perf_counter() - started,
    )


def _search(env: SaferVectorEnv, settings: OpenLoopSettings, plant_seeds, verbose: bool):
    """`cem_search`'s result for the one problem of flying ``env``'s training plants
    (reset seeds ``plant_seeds``); ``verbose``: print every generation's best."""
    config, cem = env.config, settings.cem
    dims, choices = choice_shape(config)
    cem.check_choices(choices)
    seeds = np.array([plant_seeds])  # one problem, the training plants its replicas

    def score(candidates: np.ndarray):
        return replica_scores(env, candidates, seeds, settings.rate_margin, settings.objective)

    def report(generation: int, scores: np.ndarray) -> None:
        best = scores[0]
        print(
            f"generation {generation + 1}/{settings.generations}: best {best[0]:.3f} "
            f"({settings.objective} {10 ** best[0]:.4f} %), elite mean {best.mean():.3f}"
        )

    probs = coast_probs(config.max_episode_steps, dims, choices, settings.initial_coast_prob)
    return cem_search(
        score,
        probs[None],
        cem,
        [np.random.default_rng(settings.seed)],
        on_generation=report if verbose else None,
    )


class OpenLoopPolicy:
    """Replay an `OpenLoopPlan`: the plan's action for the current decision step.

    The step is read from the observation's elapsed fraction (as the scripted maneuvers do),
    so the policy keeps no state; past the plan's end it coasts.
    """

    name = "openloop"

    def __init__(self, plan: OpenLoopPlan, name: str = "openloop"):
        self.plan = plan
        self.name = name
        padding = np.zeros((1, *plan.actions.shape[1:]), dtype=np.int64)
        self._actions = np.concatenate([plan.actions, padding])

    def reset(self, env: SaferVectorEnv) -> None:
        plan_config = self.plan.config
        for key in PLAN_STRUCTURE:
            if getattr(env.config, key) != getattr(plan_config, key):
                raise ValueError(
                    f"the open-loop plan was optimized for {key}={getattr(plan_config, key)!r}, "
                    f"the env has {getattr(env.config, key)!r}"
                )

    def act(self, obs: np.ndarray, env: SaferVectorEnv) -> np.ndarray:
        step = decision_steps(obs, env.config)
        return self._actions[np.clip(step, 0, self._actions.shape[0] - 1)]
