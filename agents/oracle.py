"""The oracle: for every plant of an evaluation, an open-loop jet timeline optimized for *that*
plant by a search that knows it, a reference the evaluation's policies are measured against.

`OraclePolicy` implements the `agents.rollout.Policy` protocol. In ``reset(env)``, called
after the env's reset, it reads each env's true plant of the episode just begun (its inertia
and c.m., `MassProperties`, from the env's engine) and optimizes, for every env at once, one
timeline for that plant by the cross-entropy method (`agents.cem.cem_search`):

- warm-started from the population plan, the timeline that `agents.openloop.
  optimize_openloop` finds on *training* plants for the same objective (the ``openloop``,
  ``oed`` or ``oed_posterior`` baseline; or a plan given to it): the plan sits in every
  plant's elite pool from the first generation on, and the initial distribution puts
  probability ``warm_prob`` on its action at every step, so that the search explores around
  it and its result scores no worse than the plan on the oracle's own objective;
- every candidate flies the plant itself (the reset option ``plant``) with gyro noise of
  ``draws`` seeds of its own (`noise_seeds`: env i's draw k has seed ``ORACLE_SEED_BASE +
  draws * i + k``) and scores as the open loop scores (`agents.openloop.replica_scores`: the
  median over the draws of the final figure's log10, a rate-limit violation counting as the
  error cap, commands the rate shield coasts on every draw becoming coasts);
- all plants x candidates x draws of a generation fly in one `SaferVectorEnv` (in chunks of
  at most ``max_envs``).

``act`` then replays each env's own timeline by the decision step, as `agents.openloop.
OpenLoopPolicy` does. Plant i's timeline depends only on its plant, its index i, the settings
and the population plan (its sampling has its own generator, seeded with ``(seed, i)``), so
the same plants give the same timelines, however many are optimized together.

What the oracle knows that no policy knows: the episode's true inertia and c.m. (a policy
sees the gyro, its estimator and the nominal model). It does not know the episode's gyro
noise, which it never sees: its draws are its own.

One objective per oracle (`ORACLE_NAMES`): ``oracle`` the onboard LSE's final error,
``oracle_crlb`` the final Cramér–Rao bound, ``oracle_posterior`` the final posterior bound
under calibration priors (the world's, else the flight preset's).

Worlds it refuses (ValueError when it is built, before any work): a world with jet, gyro or
torque errors drawn per episode from the reset seed (`DRAWN_ERRORS` nonzero), whose episode
the plant option with other seeds would fly with other errors, and priors that put no prior
in play for the posterior objective.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.cem import CemSettings, cem_search, concentrated_probs
from agents.openloop import (
    OPENLOOP_SETTINGS,
    PLAN_STRUCTURE,
    OpenLoopPlan,
    choice_shape,
    decision_steps,
    objective_env_kwargs,
    optimize_openloop,
    replica_scores,
    resolve_env_kwargs,
)
from massprops_env.config import ERROR_FIELDS, EnvConfig
from massprops_env.core.physics.params import MassProperties
from massprops_env.vector_env import SaferVectorEnv

ORACLE_SEED_BASE = 3_000_000
"""First seed of the oracle's gyro-noise draws (env i's draw k: ``ORACLE_SEED_BASE +
draws * i + k``). Above every plant and noise seed the project uses elsewhere: the held-out
evaluation plants (100_000 + i), the validation plants (500_000 + i), the open-loop
optimizer's training plants (900_000 + i); the training envs' seeds lie in [2^32, 2^33)."""

ORACLE_NAMES = {"lse": "oracle", "crlb": "oracle_crlb", "posterior": "oracle_posterior"}
"""The oracle's name by its objective (`agents.openloop.OBJECTIVES`)."""

DRAWN_ERRORS = tuple(name for name in ERROR_FIELDS if name != "gyro_quantization_deg_s")
"""The error fields whose errors each episode draws from its seed (the quantization is the
same in every episode): with any of them on, the oracle could not fly the evaluated episode's
plant."""

EPISODE_NEUTRAL = (
    "reward_mode",
    "cond_weight",
    "error_weight",
    "propellant_cost",
    "rate_limit_penalty",
    "track_information",
    "priors",
    "record_episode",
    "observe_estimator",
)
"""Env kwargs that change neither the episodes nor their scores: an env may differ from the
oracle's in these."""


@dataclass(frozen=True)
class OracleSettings:
    """The oracle's search settings (the defaults are the LSE oracle's; `ORACLE_DEFAULTS`
    holds each objective's).

    Attributes:
        population: timelines sampled per plant and generation.
        generations: CEM iterations.
        elite: timelines per plant the distribution is fitted to (the best so far).
        draws: gyro-noise draws each candidate flies per plant (its score is their median).
        smoothing: weight of the elite's frequencies in each update, in (0, 1].
        min_prob: floor of every choice's probability, in [0, 1 / choices).
        warm_prob: initial probability of the population plan's action at every step, in
            (0, 1).
        rate_margin: share of the rate limit a candidate's peak |w| may reach, in (0, 1]
            (the oracle flies the true plant, whose rates an open-loop timeline fixes
            whatever the gyro noise, so it needs no margin).
        seed: seed of the sampling (plant i's generator is seeded with ``(seed, i)``).
        max_envs: most envs flown at once (plants are split into chunks below it).
    """

    population: int = 3
    generations: int = 2
    elite: int = 1
    draws: int = 12
    smoothing: float = 0.7
    min_prob: float = 0.002
    warm_prob: float = 0.95
    rate_margin: float = 1.0
    seed: int = 0
    max_envs: int = 4096

    def __post_init__(self) -> None:
        _ = self.cem  # validates population, generations, elite, smoothing, min_prob
        for name in ("draws", "max_envs"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name}={value!r}: must be a positive integer")
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or (self.seed < 0)
        ):
            raise ValueError(f"seed={self.seed!r}: must be a non-negative integer")
        if not 0.0 < self.warm_prob < 1.0:
            raise ValueError(f"warm_prob={self.warm_prob!r}: must lie in (0, 1)")
        if not 0.0 < self.rate_margin <= 1.0:
            raise ValueError(f"rate_margin={self.rate_margin!r}: must lie in (0, 1]")

    @property
    def cem(self) -> CemSettings:
        """The generation loop's settings."""
        return CemSettings(
            self.population, self.generations, self.elite, self.smoothing, self.min_prob
        )


ORACLE_DEFAULTS = {
    "lse": OracleSettings(),
    "crlb": OracleSettings(population=16, generations=4, elite=4, draws=1),
    "posterior": OracleSettings(population=16, generations=4, elite=4, draws=1),
}
"""Each objective's default settings. The LSE's final error depends on the gyro noise, so its
candidates fly many draws, and few candidates fit the budget (each candidate compared on noisy
scores is one more chance that a timeline that is worse on other noise looks better on these
draws); the bounds of an open-loop timeline on a known plant do not depend on the noise (one
draw scores them exactly), so their searches afford more candidates."""


def noise_seeds(n_envs: int, draws: int) -> np.ndarray:
    """The reset seeds (n_envs, draws) of each env's gyro-noise draws (`ORACLE_SEED_BASE`)."""
    return ORACLE_SEED_BASE + draws * np.arange(n_envs)[:, None] + np.arange(draws)[None, :]


def check_oracle_world(kwargs: dict[str, Any]) -> None:
    """ValueError naming the env kwarg if the oracle cannot optimize the world ``kwargs``."""
    drawn = [name for name in DRAWN_ERRORS if kwargs.get(name, 0) > 0]
    if drawn:
        raise ValueError(
            f"env_kwargs {', '.join(f'{n}={kwargs[n]!r}' for n in drawn)}: the oracle cannot "
            "optimize this world: its errors are drawn per episode from the reset seed, so "
            "the episode's plant flown with the oracle's own noise seeds would carry other "
            "errors than the evaluated episode's; evaluate the oracle with these at 0"
        )


class OraclePolicy:
    """Each env's own open-loop timeline, optimized for its true plant (module docstring).

    Args:
        env_id, env_kwargs: the env (kwargs over the id's registered defaults).
        objective: "lse", "crlb" or "posterior" (`agents.openloop.OBJECTIVES`).
        settings: the search's settings (default: `ORACLE_DEFAULTS` of the objective).
        plan: the population plan to warm-start from; None: `optimize_openloop` finds it
            (for this env and objective) when the oracle is built.
        plan_options: `optimize_openloop`'s settings for that plan (not with ``plan``).
        priors: the posterior objective's priors (an error preset's name; None: the
            world's own bounds, else the flight preset's).
        verbose: progress on stderr.
        name: the policy's name (default: `ORACLE_NAMES` of the objective).

    After ``reset(env)``: ``plans`` (N, T) or (N, T, 6) each env's timeline, ``scores`` (N,)
    its score on its own draws, ``warm_scores`` (N,) the population plan's on the same
    draws, ``noise_seeds`` (N, draws) the draws' seeds, ``optimize_time_s`` the search's
    wall time (s).

    Raises ValueError, before any optimization, for an unknown env id or objective, invalid
    settings or plan options, a world the oracle cannot optimize (`check_oracle_world`), or
    a plan optimized for another env id, episode structure or objective.
    """

    def __init__(
        self,
        env_id: str,
        env_kwargs: dict[str, Any] | None = None,
        *,
        objective: str = "lse",
        settings: OracleSettings | None = None,
        plan: OpenLoopPlan | None = None,
        plan_options: dict[str, Any] | None = None,
        priors: str | None = None,
        verbose: bool = False,
        name: str | None = None,
    ):
        self.kwargs = resolve_env_kwargs(env_id, env_kwargs)
        self._tracking = objective_env_kwargs(self.kwargs, objective, priors)
        self.settings = ORACLE_DEFAULTS[objective] if settings is None else settings
        if not isinstance(self.settings, OracleSettings):
            raise ValueError(f"settings={settings!r}: must be an OracleSettings")
        check_oracle_world(self.kwargs)
        self.env_id, self.objective, self.verbose = env_id, objective, verbose
        self.name = name or ORACLE_NAMES[objective]
        self.config = EnvConfig.from_kwargs(**self.kwargs)
        if plan is not None and plan_options:
            raise ValueError(
                "plan_options are for optimizing the population plan; a plan "
                "given to the oracle takes none"
            )
        if plan is not None:
            self._check_plan(plan)
        else:
            plan = self._population_plan(dict(plan_options or {}), priors)
        self.plan = plan
        self.plans: np.ndarray | None = None
        self.scores = self.warm_scores = self.noise_seeds = None
        self.optimize_time_s = 0.0
        self._actions: np.ndarray | None = None
        self._envs: dict[int, SaferVectorEnv] = {}

    def _check_plan(self, plan: OpenLoopPlan) -> None:
        if not isinstance(plan, OpenLoopPlan):
            raise ValueError(f"plan={plan!r}: must be an OpenLoopPlan")
        if plan.env_id != self.env_id:
            raise ValueError(f"plan: optimized for {plan.env_id}, not {self.env_id}")
        for key in PLAN_STRUCTURE:
            if getattr(plan.config, key) != getattr(self.config, key):
                raise ValueError(
                    f"plan: optimized for {key}={getattr(plan.config, key)!r}, not "
                    f"{getattr(self.config, key)!r}"
                )
        planned = plan.settings.get("objective", "lse")
        if planned != self.objective:
            raise ValueError(
                f"plan: optimized for objective {planned!r}, the oracle optimizes "
                f"{self.objective!r}"
            )

    def _population_plan(self, options: dict[str, Any], priors: str | None) -> OpenLoopPlan:
        """`optimize_openloop`'s plan for this env and objective, with ``options``."""
        allowed = set(OPENLOOP_SETTINGS) - {"objective", "priors"}  # the oracle's own
        unknown = sorted(set(options) - allowed)
        if unknown:
            raise ValueError(
                f"plan_options {unknown}: not settings of optimize_openloop; known: "
                f"{', '.join(sorted(allowed))}"
            )
        started = time.perf_counter()
        plan = optimize_openloop(
            self.env_id, self.kwargs, objective=self.objective, priors=priors, **options
        )
        self._say(f"population plan in {time.perf_counter() - started:.1f} s")
        return plan

    def reset(self, env: SaferVectorEnv) -> None:
        """Read every env's true plant and optimize its timeline (the module docstring)."""
        for key in dataclasses.asdict(self.config):
            if key not in EPISODE_NEUTRAL and getattr(env.config, key) != getattr(self.config, key):
                raise ValueError(
                    f"the oracle was built for {key}={getattr(self.config, key)!r}, the env "
                    f"has {getattr(env.config, key)!r}"
                )
        engine = env.engine
        plants = [
            MassProperties(inertia=engine.inertia[i].copy(), com=engine.com[i].copy())
            for i in range(env.num_envs)
        ]
        self.plans = self.optimize(plants)
        padding = np.zeros((env.num_envs, 1, *self.plans.shape[2:]), dtype=np.int64)
        self._actions = np.concatenate([self.plans, padding], axis=1)

    def act(self, obs: np.ndarray, env: SaferVectorEnv) -> np.ndarray:
        if self._actions is None or self._actions.shape[0] != env.num_envs:
            raise RuntimeError("the oracle acts after reset(env) of the same env")
        step = np.clip(decision_steps(obs, env.config), 0, self._actions.shape[1] - 1)
        return self._actions[np.arange(env.num_envs), step]

    def optimize(self, plants: list[MassProperties]) -> np.ndarray:
        """One timeline per plant (N, T) or (N, T, 6), plant i with draws `noise_seeds`
        row i; sets ``scores``, ``warm_scores``, ``noise_seeds`` and ``optimize_time_s``."""
        started = time.perf_counter()
        settings, config = self.settings, self.config
        n, steps = len(plants), config.max_episode_steps
        dims, choices = choice_shape(config)
        seeds = noise_seeds(n, settings.draws)
        warm = np.broadcast_to(self.plan.actions.reshape(steps, dims), (n, 1, steps, dims))
        probs = concentrated_probs(warm[:, 0], choices, settings.warm_prob)
        rngs = [np.random.default_rng([settings.seed, i]) for i in range(n)]

        def score(timelines: np.ndarray):
            return self._scores(timelines, seeds, plants)

        def report(generation: int, scores: np.ndarray) -> None:
            self._say(
                f"generation {generation + 1}/{settings.generations}: median best "
                f"{np.median(scores[:, 0]):.3f} over {n} plants "
                f"({time.perf_counter() - started:.0f} s)"
            )

        found = cem_search(score, probs, settings.cem, rngs, warm, report)
        self._envs.clear()  # the candidates' envs hold every draw's noise: let them go
        best = found.actions[:, 0]
        self.scores, self.warm_scores = found.scores[:, 0], found.warm_scores[:, 0]
        self.noise_seeds = seeds
        self.optimize_time_s = time.perf_counter() - started
        return best[:, :, 0] if config.action_mode == "discrete" else best

    def _scores(self, timelines: np.ndarray, seeds: np.ndarray, plants: list):
        """`replica_scores` of timelines (P, M, T, D) of all plants, in chunks of envs."""
        n_problems, m = timelines.shape[:2]
        per_plant = m * self.settings.draws
        chunks = math.ceil(n_problems / max(1, self.settings.max_envs // per_plant))
        size = math.ceil(n_problems / chunks)
        scores, coasted = [], []
        for start in range(0, n_problems, size):
            part = slice(start, start + size)
            count = len(plants[part])
            env = self._env(count * per_plant)
            s, c = replica_scores(
                env,
                timelines[part],
                seeds[part],
                self.settings.rate_margin,
                self.objective,
                plants[part],
            )
            scores.append(s)
            coasted.append(c)
        both = np.concatenate(scores)
        return both, None if coasted[0] is None else np.concatenate(coasted)

    def _env(self, num_envs: int) -> SaferVectorEnv:
        """The candidates' env of ``num_envs`` envs (kept for the search's next generation)."""
        if num_envs not in self._envs:
            self._envs[num_envs] = SaferVectorEnv(
                num_envs=num_envs,
                **{**self.kwargs, **self._tracking},
                autoreset_mode="SameStep",
            )
        return self._envs[num_envs]

    def _say(self, text: str) -> None:
        if self.verbose:
            print(f"{self.name}: {text}", file=sys.stderr, flush=True)


def make_oracle(name: str, env_id: str, env_kwargs: dict[str, Any] | None = None, **options):
    """The oracle ``name`` (`ORACLE_NAMES`' values) for env ``env_id``; ``options``:
    `OracleSettings` fields (over `ORACLE_DEFAULTS` of the oracle's objective), ``plan`` (an
    `OpenLoopPlan`) or ``plan_path`` (a saved one) to
    warm-start from, ``plan_options`` (`optimize_openloop`'s settings for the plan it
    optimizes otherwise), ``priors`` and ``verbose``. ValueError for an unknown name or
    option (naming it)."""
    objectives = {oracle: objective for objective, oracle in ORACLE_NAMES.items()}
    if name not in objectives:
        raise ValueError(f"unknown oracle {name!r}; known: {', '.join(objectives)}")
    options = dict(options)
    special = {
        k: options.pop(k) for k in ("plan", "plan_options", "priors", "verbose") if k in options
    }
    plan_path = options.pop("plan_path", None)
    if plan_path is not None:
        if "plan" in special:
            raise ValueError("plan and plan_path: give one population plan, not two")
        special["plan"] = OpenLoopPlan.load(plan_path)
    fields = {f.name for f in dataclasses.fields(OracleSettings)}
    unknown = sorted(set(options) - fields)
    if unknown:
        raise ValueError(
            f"unknown {name} options {unknown}; known: {', '.join(sorted(fields))}, plan, "
            "plan_path, plan_options, priors, verbose"
        )
    objective = objectives[name]
    settings = dataclasses.replace(ORACLE_DEFAULTS[objective], **options)
    return OraclePolicy(
        env_id, env_kwargs, objective=objective, settings=settings, name=name, **special
    )
