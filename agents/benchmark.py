"""The benchmark: one score card per policy and world, and the leaderboard built from them.
The library behind ``massprops benchmark`` (``massprops.commands.benchmark``).

A policy is flown in a registered world (`massprops_env.worlds.WORLDS`) on that world's
held-out seeds (`BENCHMARK_SEEDS`: a block of its own, disjoint from every training,
validation and evaluation seed of the repository), one episode per seed: seed s fixes the
plant, the gyro noise and, in the flight world, the jet, gyro and environment errors, so every
policy meets the same episodes. The world's own estimator judges each episode
(`massprops_env.worlds.World.estimator`): the env's final LSE error in the ideal world, the
output-error maximum-likelihood fit in the crew world and the MAP fit under the calibration
priors in the flight world (`agents.estimators.estimate_episodes` on the recorded episodes).

A score card (`score_card`) holds the median ε(I) over the episodes, percent, with a
bootstrap interval (`bootstrap_medians`: resampled episodes, seeded, so every card of a world
resamples the same episode indices), the median ε(R) in the full worlds, the rate-limit
violations, the actions the rate shield flew as coasts, the propellant, the median information
bound of the episodes (the world's `bound`: the Cramér–Rao bound ``crlb_I``, or the posterior
bound ``posterior_I`` in the flight world), every episode's figures, and the normalized score

    score = log(e_triple / e_policy) / log(e_triple / e_limit),
    e_limit = e_triple * B_limit / B_triple

(`normalized_score`): 0 for the paper's triple spin-up flown on the same seeds, 1 at the
world's information limit. B_triple is the triple spin-up's median information bound on the
world's seeds and B_limit the lowest median bound any committed design reaches there
(`derive_references`), so e_limit is the error the world's estimator reaches if it keeps the
triple spin-up's ratio of error to bound at the best committed maneuver's information: the
score is the share of the information limit's improvement over the triple spin-up (in
log-error) that a policy's error realizes. An efficient estimator's error scales with the
bound, so in the crew and flight worlds (ML, MAP) a policy flying the best design's
information scores about 1; the ideal world's LSE is not efficient, and a policy scores above
1 there only if its maneuver also suits the LSE better. Scores above 1 are possible (a better
maneuver than any committed one). The score's interval resamples the policy's errors only;
e_triple and e_limit are the world's references (`REFERENCES_FILE` in the cards' folder),
fixed. Where the triple spin-up's data leave a parameter unobservable (the c.m. in the full
worlds: no finite bound B_triple), e_limit is B_limit itself, the RMS error of an efficient
estimator on the best committed maneuver's data.

The leaderboard (`leaderboard_markdown`) is one table per world, sorted by score, rendered
from the committed cards alone.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import platform
import re
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from agents.evaluate import (
    KNOWN_NAMES,
    ORACLES,
    check_policy_loads,
    check_policy_spec,
    episode_config,
    make_policy,
    policy_name,
    ray_gather,
    run_env_config,
)
from agents.policy_files import UntrustedPickleError
from agents.run_folder import portable_path
from massprops_env.config import ENV_DEFAULTS, EnvConfig
from massprops_env.worlds import WORLDS, world

BENCHMARK_SEED_BASE = 9_000_000
"""First held-out seed of the first world; world k's block starts `BENCHMARK_SEED_STRIDE` x k
later (k: the world's position in `massprops_env.worlds.WORLDS`). Far above every other seed
the repository flies: the evaluation's held-out plants (100_000+), the validation plants
(500_000+), the open-loop optimizer's training plants (900_000+), the oracle's noise draws
(3_000_000+), and below the training envs' [2^32, 2^33) (a test checks this against the
configs and the commands' defaults)."""
BENCHMARK_SEED_STRIDE = 100_000
"""Seeds between the first seeds of two worlds' blocks."""
BENCHMARK_EPISODES = 200
"""Held-out episodes (seeds) per world."""
BENCHMARK_SEEDS: Mapping[str, tuple[int, int]] = MappingProxyType(
    {
        env_id: (BENCHMARK_SEED_BASE + BENCHMARK_SEED_STRIDE * k, BENCHMARK_EPISODES)
        for k, env_id in enumerate(WORLDS)
    }
)
"""Each world's held-out seeds as (first seed, count): episode i flies seed first + i."""

BOOTSTRAP_RESAMPLES = 2000
"""Bootstrap resamples of a card's episodes."""
BOOTSTRAP_SEED = 0
"""Seed of the bootstrap's resampling (the same episode indices for every card of a world)."""
CONFIDENCE = 0.95
"""Level of every interval (percentile bootstrap)."""

REFERENCE = "triple"
"""The policy that scores 0: the paper's triple spin-up."""
NOT_DESIGNS = ("coast", *ORACLES)
"""Policies whose bound does not set a world's limit: no firing, or one that knows each
episode's true plant (the oracles). Random firings are a design like any other: a world where
they reach the lowest bound says so."""
POLICY_FIELDS = ("observe_estimator", "action_mode")
"""Env kwargs that belong to a learned policy rather than to the world: what it observes
and how it acts, taken from its run's config; every other kwarg is the world's."""
CARD_VERSION = 1
"""Version of the score-card format."""
REFERENCES_FILE = "references.json"
"""The references' file name in the cards' folder."""
REFERENCES_COMMAND = "massprops benchmark --references --out results/benchmark"
"""The command that derives the references from the committed cards."""
LEADERBOARD_COMMAND = (
    "massprops benchmark --leaderboard docs/leaderboard.md --out results/benchmark"
)
"""The command that renders the leaderboard from the committed cards."""


# ----------------------------------------------------------------------------------------------
# Worlds and policies
# ----------------------------------------------------------------------------------------------


def world_slug(env_id: str) -> str:
    """The world's id without its namespace (``SaferInertia-v0``), for file names."""
    return world(env_id).env_id.split("/")[-1]


def card_stem(name: str, env_id: str) -> str:
    """A card's file name without suffix: ``<policy>__<world>``, characters outside
    ``[A-Za-z0-9._-]`` as ``-``."""
    return f"{re.sub(r'[^A-Za-z0-9._-]', '-', name)}__{world_slug(env_id)}"


def parse_worlds(texts: Sequence[str]) -> tuple[str, ...]:
    """World ids, each text a comma-separated list, in order, each once; ValueError naming an
    unknown one (`massprops_env.worlds.world`)."""
    ids = [s.strip() for text in texts for s in str(text).split(",") if s.strip()]
    return tuple(dict.fromkeys(world(i).env_id for i in ids))


def world_kwargs(env_id: str) -> dict[str, Any]:
    """The registered defaults of world ``env_id`` as env kwargs."""
    registered = world(env_id)
    config = ENV_DEFAULTS.get(registered.env_id) or EnvConfig(**registered.kwargs)
    return config.as_kwargs()


def policy_kwargs(spec: str, env_id: str) -> dict[str, Any]:
    """The env kwargs ``spec`` flies world ``env_id`` with: the world's, with a learned
    policy's `POLICY_FIELDS` from its run's config."""
    kwargs = world_kwargs(env_id)
    trained = run_env_config(spec)
    if trained is not None:
        kwargs.update({f: trained[1][f] for f in POLICY_FIELDS if f in trained[1]})
    return kwargs


def _spaces(kwargs: dict[str, Any]):
    """(action space, observation space) of an env of ``kwargs`` (its `episode_config`: the
    plants, errors and reward do not change them)."""
    from massprops_env.env import make_spaces

    return make_spaces(episode_config(kwargs).episode_params())


def world_refusal(spec: str, env_id: str) -> str | None:
    """Why ``spec`` cannot act in world ``env_id`` (None if it can): a learned policy whose
    run's observation or action space differs from the world's (with its `POLICY_FIELDS`),
    or an oracle in a world whose errors are drawn per episode."""
    kwargs = policy_kwargs(spec, env_id)
    if spec in ORACLES:
        from agents.oracle import check_oracle_world

        try:
            check_oracle_world(kwargs)
        except ValueError as error:
            return str(error)
        return None
    trained = run_env_config(spec)
    if trained is None:
        return None
    (act_w, obs_w), (act_t, obs_t) = _spaces(kwargs), _spaces(trained[1])
    if obs_w != obs_t or act_w != act_t:
        return (
            f"{spec!r} was trained on {trained[0]}, whose observations {obs_t.shape} and "
            f"actions {act_t} differ from {env_id}'s {obs_w.shape} and {act_w}"
        )
    return None


def policy_worlds(spec: str) -> tuple[str, ...]:
    """Every world ``spec`` can act in (`world_refusal`), in `WORLDS` order."""
    return tuple(env_id for env_id in WORLDS if world_refusal(spec, env_id) is None)


@dataclass(frozen=True)
class Job:
    """One card to score: policy ``spec`` in world ``env_id`` on seeds (first, count),
    reported as ``given_name`` if set (else `agents.evaluate.policy_name` of the spec);
    ``trusted_pickle``: its file loads only by unpickling, and the run was told to trust it."""

    spec: str
    env_id: str
    seeds: tuple[int, int]
    given_name: str | None = None
    trusted_pickle: bool = False

    @property
    def name(self) -> str:
        return self.given_name or policy_name(self.spec)

    @property
    def label(self) -> str:
        return f"{self.name} in {world_slug(self.env_id)}"


def _checked_loads(spec: str, env_id: str, kwargs: dict[str, Any], trust_pickle: bool) -> bool:
    """`agents.evaluate.check_policy_loads` of ``spec``; True if its file loads only by
    unpickling (allowed with ``trust_pickle``, else the refusal propagates)."""
    try:
        check_policy_loads(spec, env_id, kwargs, False)
    except UntrustedPickleError:
        if not trust_pickle:
            raise
        check_policy_loads(spec, env_id, kwargs, True)
        return True
    return False


def check_given_names(specs: Sequence[str], names: Sequence[str]) -> None:
    """ValueError unless ``names`` gives one report name per spec, each of
    ``[A-Za-z0-9._-]`` (it names the card's files) and none a planner's or scripted
    maneuver's name (`agents.evaluate.KNOWN_NAMES`: the references are found by name) unless
    the spec is that policy."""
    if len(names) != len(specs):
        raise ValueError(
            f"--name given {len(names)} time(s) for {len(specs)} POLICY argument(s): give one "
            "name per policy, in order"
        )
    for spec, name in zip(specs, names, strict=True):
        if not re.fullmatch(r"[A-Za-z0-9._-]+", name):
            raise ValueError(f"--name {name!r}: use letters, digits, '.', '_' and '-' only")
        if name in KNOWN_NAMES and name != spec:
            raise ValueError(f"--name {name!r}: the name of a built-in policy; choose another")


def plan_jobs(
    specs: Sequence[str],
    worlds: Sequence[str] | None = None,
    episodes: int | None = None,
    trust_pickle: bool = False,
    names: Sequence[str] | None = None,
) -> list[Job]:
    """The jobs of a benchmark, checked before any work: every spec (`check_policy_spec`) in
    each of ``worlds`` (default: every world it can act in, `policy_worlds`) on the first
    ``episodes`` of the world's held-out seeds (default all, `BENCHMARK_SEEDS`), each
    reported under its ``names`` entry if given (`check_given_names`). ValueError naming an
    unknown policy or world, a policy that cannot act in a world asked for, two specs with
    one name, a bad episode count or name, or a model file that would not load
    (`agents.evaluate.check_policy_loads`, with ``trust_pickle``)."""
    if episodes is not None and not 1 <= episodes <= BENCHMARK_EPISODES:
        raise ValueError(f"episodes={episodes!r}: must lie in 1..{BENCHMARK_EPISODES}")
    asked = None if worlds is None else parse_worlds(worlds)
    if names is not None:
        check_given_names(specs, names)
    given = dict(zip(specs, names, strict=True)) if names is not None else {}
    seen: dict[str, str] = {}
    jobs = []
    for spec in dict.fromkeys(specs):
        check_policy_spec(spec)
        name = given.get(spec) or policy_name(spec)
        if seen.setdefault(name, spec) != spec:
            raise ValueError(
                f"{seen[name]!r} and {spec!r} would both be reported as {name!r}: give each "
                "a name of its own (--name)"
            )
        if asked is None:
            targets = policy_worlds(spec)
            if not targets:
                raise ValueError(f"{spec!r} can act in none of the worlds {', '.join(WORLDS)}")
        else:
            targets = asked
            for env_id in targets:
                why = world_refusal(spec, env_id)
                if why is not None:
                    raise ValueError(f"{spec!r} cannot act in {env_id}: {why}")
        for env_id in targets:
            trusted = _checked_loads(spec, env_id, policy_kwargs(spec, env_id), trust_pickle)
            first, count = BENCHMARK_SEEDS[env_id]
            seeds = (first, count if episodes is None else episodes)
            jobs.append(Job(spec, env_id, seeds, given.get(spec), trusted))
    return jobs


# ----------------------------------------------------------------------------------------------
# Flying a world
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class WorldEpisodes:
    """One policy's episodes in one world, as the world's estimator judged them (arrays of
    length N, one entry per seed).

    Attributes:
        eps_I, eps_R: the world estimator's final relative errors, percent (eps_R None in
            the inertia worlds).
        bound_I: the episode's information bound at its end, percent (the world's `bound`;
            inf where the data leave it unbounded).
        converged: the ML or MAP fit converged (None for the env's LSE).
        jet_seconds: propellant used, jet-seconds.
        rate_violation: the episode ended on the rate limit.
        steps: decision steps flown.
        shielded_actions: actions the rate shield flew as coasts (None without the shield).
    """

    eps_I: np.ndarray
    eps_R: np.ndarray | None
    bound_I: np.ndarray
    converged: np.ndarray | None
    jet_seconds: np.ndarray
    rate_violation: np.ndarray
    steps: np.ndarray
    shielded_actions: np.ndarray | None


def fly(job: Job, threads: int | None = None, trust_pickle: bool = False) -> WorldEpisodes:
    """Fly ``job``'s policy on its seeds and judge every episode by the world's estimator.
    ``threads``: numba's and torch's threads (None: as they are)."""
    from agents.rollout import rollout
    from massprops_env.vector_env import SaferVectorEnv

    if threads is not None:
        import numba
        import torch

        numba.set_num_threads(threads)
        torch.set_num_threads(threads)
    judge = world(job.env_id)
    kwargs = policy_kwargs(job.spec, job.env_id)
    first, count = job.seeds
    flown = {**kwargs, "track_information": True, "record_episode": judge.estimator != "lse"}
    env = SaferVectorEnv(autoreset_mode="SameStep", num_envs=count, **flown)
    policy = make_policy(job.spec, job.env_id, kwargs, trust_pickle=trust_pickle)
    results = rollout(policy, env, seed=first)
    bound = results.crlb_I if judge.bound == "crlb" else results.posterior_I
    if judge.estimator == "lse":
        eps_i, eps_r, converged = results.eps_I, results.eps_R, None
    else:
        from agents.estimators import estimate_episodes

        world_errors = env.config.error_sources() if judge.estimator == "map" else None
        estimate = estimate_episodes(results.recordings, (judge.estimator,), world=world_errors)
        found = estimate[judge.estimator]
        eps_i, eps_r, converged = found.eps_I, found.eps_R, found.converged
    env.close()
    return WorldEpisodes(
        eps_I=np.asarray(eps_i, dtype=float),
        eps_R=None if eps_r is None else np.asarray(eps_r, dtype=float),
        bound_I=np.asarray(bound, dtype=float),
        converged=None if converged is None else np.asarray(converged, dtype=bool),
        jet_seconds=np.asarray(results.jet_seconds, dtype=float),
        rate_violation=np.asarray(results.rate_violation, dtype=bool),
        steps=np.asarray(results.steps, dtype=int),
        shielded_actions=(
            None if results.shielded_actions is None else np.asarray(results.shielded_actions)
        ),
    )


def fly_all(
    jobs: Sequence[Job],
    *,
    processes: int = 1,
    ray_address: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    trust_pickle: bool = False,
    on_result: Callable[[Job, WorldEpisodes], None] | None = None,
) -> list[WorldEpisodes]:
    """`fly` every job, in order: in this process, in ``processes`` worker processes or as
    Ray tasks (``ray_address``: "local" or a cluster's); workers run one thread each.
    ``progress(done, total, label)`` before the first and after each job; ``on_result(job,
    episodes)`` as each job finishes (on Ray: once all have), so that a long run keeps what
    it has done."""
    report = progress or (lambda done, total, label: None)
    keep = on_result or (lambda job, episodes: None)
    total = len(jobs)
    report(0, total, "")
    arguments = [(job, 1, trust_pickle) for job in jobs]
    if ray_address is not None:
        import ray

        from agents.ray_cluster import connect

        connect(ray_address)
        task = ray.remote(num_cpus=1)(fly)
        refs = [task.remote(*a) for a in arguments]
        out = ray_gather(refs, lambda done, _: report(done, total, ""))
        for job, episodes in zip(jobs, out, strict=True):
            keep(job, episodes)
        return out
    if processes > 1:
        # spawn, not fork: a forked child of a process that ran numba's OpenMP threads can hang
        context = multiprocessing.get_context("spawn")
        done: list = [None] * total
        with ProcessPoolExecutor(max_workers=processes, mp_context=context) as pool:
            futures = {pool.submit(fly, *a): i for i, a in enumerate(arguments)}
            for count, future in enumerate(as_completed(futures), 1):
                i = futures[future]
                done[i] = future.result()
                keep(jobs[i], done[i])
                report(count, total, jobs[i].label)
        return done
    out = []
    for job in jobs:
        out.append(fly(job, None, trust_pickle))
        keep(job, out[-1])
        report(len(out), total, job.label)
    return out


# ----------------------------------------------------------------------------------------------
# Figures
# ----------------------------------------------------------------------------------------------


def bootstrap_medians(
    values: np.ndarray, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED
) -> np.ndarray:
    """The medians of ``resamples`` resamples (with replacement) of ``values``, seeded."""
    values = np.asarray(values, dtype=float)
    index = np.random.default_rng(seed).integers(0, len(values), size=(resamples, len(values)))
    return np.median(values[index], axis=1)


def interval(samples: np.ndarray, level: float = CONFIDENCE) -> list[float]:
    """The central ``level`` percentile interval of bootstrap ``samples``."""
    tail = 50.0 * (1.0 - level)
    low, high = np.percentile(samples, [tail, 100.0 - tail])
    return [float(low), float(high)]


def normalized_score(error, e_triple: float, e_limit: float):
    """log(e_triple / error) / log(e_triple / e_limit): 0 at the triple spin-up's error, 1 at
    the limit, higher is better (``error`` may be an array). ValueError unless
    e_triple > e_limit > 0."""
    if not (e_limit > 0 and e_triple > e_limit):
        raise ValueError(
            f"e_triple={e_triple!r}, e_limit={e_limit!r}: a score needs e_triple > e_limit > 0"
        )
    return np.log(e_triple / np.asarray(error, dtype=float)) / math.log(e_triple / e_limit)


def _median(values: np.ndarray | None) -> float | None:
    if values is None:
        return None
    value = float(np.median(values))
    return value if math.isfinite(value) else None


def _floats(values: np.ndarray) -> list[float | None]:
    return [float(v) if math.isfinite(v) else None for v in np.asarray(values, dtype=float)]


def host() -> dict[str, str]:
    """What the compiled core was compiled for: the machine and the CPU numba targets."""
    try:
        from llvmlite import binding

        cpu = binding.get_host_cpu_name()
    except (ImportError, RuntimeError):  # the name is a record, never needed
        cpu = "unknown"
    return {"machine": platform.machine(), "cpu": str(cpu)}


def _policy_entry(job: Job) -> dict[str, Any]:
    """A card's ``policy``: its name and spec, and ``trust_pickle`` if its file was unpickled."""
    entry: dict[str, Any] = {"name": job.name, "spec": portable_path(job.spec)}
    if job.trusted_pickle:
        entry["trust_pickle"] = True
    return entry


def score_card(
    job: Job, episodes: WorldEpisodes, references: Mapping[str, Any] | None = None
) -> dict[str, Any]:
    """The score card of ``job``'s ``episodes`` (module docstring); scored against the world's
    entry of ``references`` (`derive_references`), else unscored (score None). ValueError
    naming the job if the estimator left an episode's ε(I) undefined."""
    from massprops_env import __version__

    judge = world(job.env_id)
    if not np.isfinite(episodes.eps_I).all():
        raise ValueError(
            f"{job.label}: the {judge.estimator} estimate left ε(I) undefined on "
            f"{int(np.sum(~np.isfinite(episodes.eps_I)))} episodes"
        )
    first, count = job.seeds
    shield = episodes.shielded_actions
    card: dict[str, Any] = {
        "card_version": CARD_VERSION,
        "policy": _policy_entry(job),
        "world": {"env_id": judge.env_id, "estimator": judge.estimator, "bound": judge.bound},
        "seeds": [first, count],
        "held_out": [first, count] == list(BENCHMARK_SEEDS[judge.env_id]),
        "eps_I_median": float(np.median(episodes.eps_I)),
        "eps_I_interval": interval(bootstrap_medians(episodes.eps_I)),
        "eps_R_median": _median(episodes.eps_R),
        "bound_I_median": _median(episodes.bound_I),
        "converged_fraction": (
            None if episodes.converged is None else float(np.mean(episodes.converged))
        ),
        "rate_violations": int(np.sum(episodes.rate_violation)),
        "rate_violation_fraction": float(np.mean(episodes.rate_violation)),
        "shielded_actions": None if shield is None else int(np.sum(shield)),
        "shielded_fraction": None
        if shield is None
        else float(np.sum(shield) / np.sum(episodes.steps)),
        "propellant_median_jet_s": float(np.median(episodes.jet_seconds)),
        "bootstrap": {
            "resamples": BOOTSTRAP_RESAMPLES,
            "seed": BOOTSTRAP_SEED,
            "level": CONFIDENCE,
        },
        "software": {"massprops": __version__, "python": platform.python_version()},
        "host": host(),
        "episodes": {
            "eps_I": _floats(episodes.eps_I),
            "eps_R": None if episodes.eps_R is None else _floats(episodes.eps_R),
            "bound_I": _floats(episodes.bound_I),
            "jet_seconds": _floats(episodes.jet_seconds),
            "rate_violation": [bool(v) for v in episodes.rate_violation],
        },
    }
    return rescored(card, references)


def rescored(card: dict[str, Any], references: Mapping[str, Any] | None) -> dict[str, Any]:
    """``card`` with its score against the world's entry of ``references`` (the bootstrap
    redone from the card's own episodes); unscored (None) if the references hold no entry
    for its world, or its limit is none or not below e_triple (no scale to score on)."""
    out = {k: v for k, v in card.items() if k not in ("score", "score_interval", "references")}
    entry = (references or {}).get("worlds", {}).get(card["world"]["env_id"])
    score = score_interval = used = None
    limit = None if entry is None else entry.get("e_limit")
    if limit is not None and entry["e_triple"] > limit > 0:
        errors = np.asarray(card["episodes"]["eps_I"], dtype=float)
        e_triple, e_limit = entry["e_triple"], entry["e_limit"]
        score = float(normalized_score(card["eps_I_median"], e_triple, e_limit))
        score_interval = interval(normalized_score(bootstrap_medians(errors), e_triple, e_limit))
        used = {k: entry[k] for k in ("e_triple", "e_limit", "limit_design")}
    out.update(score=score, score_interval=score_interval, references=used)
    return out


# ----------------------------------------------------------------------------------------------
# Cards on disk
# ----------------------------------------------------------------------------------------------


def card_paths(directory: Path, job: Job) -> tuple[Path, Path]:
    """The .json and .md paths of ``job``'s card in ``directory``."""
    stem = card_stem(job.name, job.env_id)
    return directory / f"{stem}.json", directory / f"{stem}.md"


def write_card(card: dict[str, Any], directory: Path) -> tuple[Path, Path]:
    """Write ``card`` as ``<policy>__<world>.json`` and ``.md`` into ``directory``."""
    directory.mkdir(parents=True, exist_ok=True)
    stem = card_stem(card["policy"]["name"], card["world"]["env_id"])
    json_path, md_path = directory / f"{stem}.json", directory / f"{stem}.md"
    json_path.write_text(json.dumps(card, indent=1, allow_nan=False) + "\n")
    md_path.write_text(format_card(card) + "\n")
    return json_path, md_path


def load_cards(directory: Path) -> list[dict[str, Any]]:
    """Every score card in ``directory`` (its ``*__*.json`` files), sorted by file name."""
    cards = []
    for path in sorted(Path(directory).glob("*__*.json")):
        card = json.loads(path.read_text())
        if card.get("card_version") != CARD_VERSION:
            raise ValueError(f"{path}: not a score card of version {CARD_VERSION}")
        cards.append(card)
    return cards


def load_references(path: Path) -> dict[str, Any] | None:
    """The references in ``path``, or None if there is no such file; ValueError if a world's
    entry names other seeds than the world's held-out block (`BENCHMARK_SEEDS`)."""
    path = Path(path)
    if not path.is_file():
        return None
    references = json.loads(path.read_text())
    for env_id, entry in references.get("worlds", {}).items():
        if env_id in BENCHMARK_SEEDS and list(entry["seeds"]) != list(BENCHMARK_SEEDS[env_id]):
            raise ValueError(
                f"{path}: {env_id}'s references were flown on seeds {entry['seeds']}, not the "
                f"held-out {list(BENCHMARK_SEEDS[env_id])}; rerun {REFERENCES_COMMAND}"
            )
    return references


def derive_references(cards: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    """Per world with a held-out triple card: e_triple, the triple spin-up's median ε(I) by
        the world's estimator, and B_triple its median bound; B_limit, the lowest median bound of
        the world's held-out cards of designs (every policy but `NOT_DESIGNS`), the design that
        reaches it, and e_limit = e_triple B_limit / B_triple (without a finite B_triple, B_limit;
    the module docstring)."""
    worlds: dict[str, Any] = {}
    for env_id, judge in WORLDS.items():
        held = [c for c in cards if c["world"]["env_id"] == env_id and c["held_out"]]
        triple = next((c for c in held if c["policy"]["name"] == REFERENCE), None)
        if triple is None:
            continue
        designs = [
            c
            for c in held
            if c["policy"]["name"] not in NOT_DESIGNS and c["bound_I_median"] is not None
        ]
        limit = min(designs, key=lambda c: c["bound_I_median"]) if designs else None
        b_triple = triple["bound_I_median"]
        e_limit = None
        if limit is not None and b_triple:
            e_limit = triple["eps_I_median"] * limit["bound_I_median"] / b_triple
        elif limit is not None:  # the triple's data leave a parameter unobservable
            e_limit = limit["bound_I_median"]
        worlds[env_id] = {
            "estimator": judge.estimator,
            "bound": judge.bound,
            "seeds": list(BENCHMARK_SEEDS[env_id]),
            "e_triple": triple["eps_I_median"],
            "e_limit": e_limit,
            "bound_triple": b_triple,
            "bound_limit": None if limit is None else limit["bound_I_median"],
            "limit_design": None if limit is None else limit["policy"]["name"],
            "designs": sorted(c["policy"]["name"] for c in designs),
        }
    return {
        "command": REFERENCES_COMMAND,
        "definition": "per world: e_triple, the triple spin-up's median ε(I) (percent) by the "
        "world's estimator on the world's held-out seeds, and bound_triple its median "
        "information bound (the world's bound, percent); bound_limit, the lowest median bound "
        "of the committed designs on those seeds, reached by limit_design; e_limit = e_triple "
        "x bound_limit / bound_triple (without a finite bound_triple: bound_limit). "
        "score = log(e_triple / e) / log(e_triple / e_limit)",
        "worlds": worlds,
    }


def write_references(directory: Path) -> dict[str, Any]:
    """Derive the references from the cards in ``directory`` (`derive_references`), write them
    to its `REFERENCES_FILE` and rescore every card there against them (`rescored`)."""
    directory = Path(directory)
    cards = load_cards(directory)
    if not cards:
        raise ValueError(f"{directory} holds no score cards")
    references = derive_references(cards)
    (directory / REFERENCES_FILE).write_text(
        json.dumps(references, indent=1, allow_nan=False) + "\n"
    )
    for card in cards:
        write_card(rescored(card, references), directory)
    return references


# ----------------------------------------------------------------------------------------------
# Rendering
# ----------------------------------------------------------------------------------------------


def _g(value: float | None, digits: int = 3) -> str:
    if value is None:
        return "–"
    return f"{value:.{digits}g}"


def _interval_text(value: float | None, bounds: Sequence[float] | None, digits: int = 3) -> str:
    if value is None:
        return "–"
    if bounds is None:
        return _g(value, digits)
    return f"{_g(value, digits)} [{_g(bounds[0], digits)}, {_g(bounds[1], digits)}]"


def _score_text(card: Mapping[str, Any]) -> str:
    if card["score"] is None:
        return "–"
    low, high = card["score_interval"]
    return f"{card['score']:.2f} [{low:.2f}, {high:.2f}]"


def _violations_text(card: Mapping[str, Any]) -> str:
    return f"{card['rate_violations']} ({100 * card['rate_violation_fraction']:.1f} %)"


def format_card(card: Mapping[str, Any]) -> str:
    """A score card as Markdown."""
    judge = card["world"]
    first, count = card["seeds"]
    bound = "crlb_I" if judge["bound"] == "crlb" else "posterior_I"
    rows = [
        ("score (95 % interval)", _score_text(card)),
        (
            "median ε(I), % (95 % interval)",
            _interval_text(card["eps_I_median"], card["eps_I_interval"]),
        ),
    ]
    if card["eps_R_median"] is not None:
        rows.append(("median ε(R), %", _g(card["eps_R_median"])))
    rows += [
        (f"median bound {bound}, %", _g(card["bound_I_median"])),
        ("rate-limit violations", _violations_text(card)),
    ]
    if card["converged_fraction"] is not None:
        converged = f"{100 * card['converged_fraction']:.1f} %"
        rows.append((f"{judge['estimator'].upper()} fits converged", converged))
    if card["shielded_actions"] is not None:
        rows.append(
            (
                "shielded actions",
                f"{card['shielded_actions']} ({100 * card['shielded_fraction']:.1f} %)",
            )
        )
    rows.append(("median propellant, jet-s", f"{card['propellant_median_jet_s']:.1f}"))
    refs = card["references"]
    if refs is not None:
        rows.append(
            (
                "e_triple, e_limit, %",
                f"{_g(refs['e_triple'], 4)}, {_g(refs['e_limit'], 4)} ({refs['limit_design']})",
            )
        )
    lines = [
        f"# {card['policy']['name']} in {judge['env_id']}",
        "",
        f"Policy `{card['policy']['spec']}`, judged by {judge['estimator'].upper()} on seeds "
        f"{first}..{first + count - 1} ({count} episodes"
        + (", the world's held-out block)." if card["held_out"] else ", a subset).")
        + f" massprops {card['software']['massprops']} on {card['host']['machine']} "
        f"({card['host']['cpu']}).",
        "",
        "| figure | value |",
        "|---|---|",
    ]
    lines += [f"| {name} | {value} |" for name, value in rows]
    return "\n".join(lines)


def reproduce_commands(policies: Sequence[Mapping[str, Any]], env_id: str) -> list[str]:
    """The ``massprops benchmark`` commands that score the cards' ``policies`` (their
    ``policy`` entries) in world ``env_id``: one for the policies under their own names, one
    with ``--name`` for those reported under another, each with ``--trust-pickle`` if one of
    its files was unpickled."""
    groups: dict[tuple[bool, bool], list[Mapping[str, Any]]] = {}
    for policy in policies:
        named = policy["name"] != policy_name(policy["spec"])
        groups.setdefault((named, bool(policy.get("trust_pickle"))), []).append(policy)
    commands = []
    for (named, trusted), members in sorted(groups.items()):
        members = sorted(members, key=lambda p: (p["spec"], p["name"]))
        words = ["massprops benchmark", *(p["spec"] for p in members)]
        if named:
            words += [f"--name {p['name']}" for p in members]
        words += [f"--world {env_id}", "--out results/benchmark"]
        if trusted:
            words.append("--trust-pickle")
        commands.append(" ".join(words))
    return commands


def leaderboard_markdown(
    cards: Sequence[Mapping[str, Any]], references: Mapping[str, Any] | None
) -> str:
    """The leaderboard page: the definitions, then per world with references its held-out
    cards sorted by score (best first; unscored last)."""
    worlds = (references or {}).get("worlds", {})
    lines = [
        "# Leaderboard",
        "",
        "Every committed policy and baseline, flown in each registered world on that world's "
        "held-out seeds and judged by the world's own estimator. Generated from the score cards "
        f"in `results/benchmark/` by `{LEADERBOARD_COMMAND}`; a test checks that this page is "
        "what the cards give.",
        "",
        "- **Score**: $\\log(e_\\mathrm{triple} / e) / \\log(e_\\mathrm{triple} / "
        "e_\\mathrm{limit})$, with $e$ the policy's median ε(I) over the world's episodes. The "
        "paper's triple spin-up, flown on the same seeds, scores 0; the world's information "
        "limit scores 1; higher is better.",
        "- **Limit** $e_\\mathrm{limit}$: the lowest median information bound (the Cramér–Rao "
        "bound crlb_I, or the posterior bound posterior_I under the calibration priors in the "
        "flight worlds) that any committed design (the scripted maneuvers, the optimized "
        "timelines, the learned policies; not random firings nor the oracles) reaches on the "
        "world's seeds. An efficient estimator's RMS error equals the bound, so the bound is "
        "what the data of the best committed maneuver allow any unbiased estimator; the median "
        "error of an efficient estimator is about 0.7 of that RMS figure, so a score above 1 is "
        "possible: the estimator's median then beats the RMS limit.",
        "- **Intervals**: 95 % percentile bootstrap of the median over the episodes "
        f"({BOOTSTRAP_RESAMPLES} resamples, seed {BOOTSTRAP_SEED}); the score's resamples the "
        "policy's errors with $e_\\mathrm{triple}$ and $e_\\mathrm{limit}$ fixed.",
        "- **Estimators**: the env's own LSE in the ideal worlds, output-error maximum "
        "likelihood in the crew worlds, MAP under the calibration priors in the flight worlds.",
        f"- **References**: `results/benchmark/{REFERENCES_FILE}`, derived from the cards by "
        f"`{REFERENCES_COMMAND}`.",
        "",
        "| world | estimator | bound | held-out seeds | e_triple, % | e_limit, % | limit design |",
        "|---|---|---|---|---|---|---|",
    ]
    for env_id, judge in WORLDS.items():
        first, count = BENCHMARK_SEEDS[env_id]
        entry = worlds.get(env_id)
        entry = entry or {"e_triple": None, "e_limit": None, "limit_design": None}
        design = entry["limit_design"]
        figures = [_g(entry["e_triple"], 4), _g(entry["e_limit"], 4)]
        figures.append("–" if design is None else f"`{design}`")
        lines.append(
            f"| `{env_id}` | {judge.estimator.upper()} | {judge.bound} | "
            f"{first}..{first + count - 1} | " + " | ".join(figures) + " |"
        )
    lines += [
        "",
        "Every card reproduces digit for digit on the same host CPU (each card records it) "
        "with `massprops benchmark SPEC --world ID`; the committed cards came from these "
        "commands, then the references and this page from the two above:",
        "",
        "```bash",
    ]
    for env_id in WORLDS:
        held = [c["policy"] for c in cards if c["world"]["env_id"] == env_id and c["held_out"]]
        lines += reproduce_commands(held, env_id)
    lines.append("```")
    for env_id, judge in WORLDS.items():
        held = [c for c in cards if c["world"]["env_id"] == env_id and c["held_out"]]
        if not held:
            continue
        held.sort(key=lambda c: (c["score"] is None, -(c["score"] or 0.0), c["policy"]["name"]))
        full = any(c["eps_R_median"] is not None for c in held)
        shield = any(c["shielded_actions"] is not None for c in held)
        bound = "crlb_I" if judge.bound == "crlb" else "posterior_I"
        headers = ["policy", "score [95 %]", "median ε(I), % [95 %]"]
        headers += ["median ε(R), %"] if full else []
        headers += [f"median {bound}, %", "rate-limit violations"]
        headers += ["shielded actions"] if shield else []
        headers += ["median propellant, jet-s"]
        lines += ["", f"## {world_slug(env_id)}", "", judge.summary, ""]
        lines += ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
        for c in held:
            row = [
                f"`{c['policy']['name']}`",
                _score_text(c),
                _interval_text(c["eps_I_median"], c["eps_I_interval"]),
            ]
            row += [_g(c["eps_R_median"])] if full else []
            row += [_g(c["bound_I_median"]), _violations_text(c)]
            row += [str(c["shielded_actions"])] if shield else []
            row += [f"{c['propellant_median_jet_s']:.1f}"]
            lines.append("| " + " | ".join(row) + " |")
    return "\n".join(lines) + "\n"


def write_leaderboard(directory: Path, path: Path) -> str:
    """Render the leaderboard from the cards and references in ``directory`` into ``path``."""
    directory = Path(directory)
    text = leaderboard_markdown(load_cards(directory), load_references(directory / REFERENCES_FILE))
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(text)
    return text
