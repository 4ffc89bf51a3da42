"""The cross-entropy method over jet timelines: the one generation loop that the open-loop
optimizer (`agents.openloop.optimize_openloop`: one timeline for many training plants) and
the oracle (`agents.oracle`: one timeline per plant) share.

A search holds P independent problems at once (one for the open loop, one per plant for the
oracle). A problem's search distribution is one independent categorical per decision step and
action dimension, ``probs`` (P, T, D, C): T decision steps, D dimensions per step (1 for a
discrete env, 6 for a multidiscrete one), C choices per dimension (13 or 3), choice 0 the coast.
A timeline is (T, D) ints. Every generation `cem_search`

1. samples ``population`` timelines per problem by inverse-CDF sampling, from that problem's
   own generator (a problem's timelines do not depend on the other problems);
2. scores them with the caller's ``score`` (lower is better). ``score`` also says which steps
   of each timeline the rate shield flew as a coast in every episode that scored it; those
   commands become coasts before the ranking (the same episodes, so the same score);
3. keeps, per problem, the ``elite`` best timelines seen so far (the pool of earlier
   generations first, so that among equal scores the earlier timeline stays);
4. moves the distribution to the elite's action frequencies f,
   ``p <- (1 - smoothing) p + smoothing f``, floors every probability at ``min_prob`` and
   renormalizes.

Timelines put in the pool before the first generation (``warm``) are scored and rewritten
the same way, so the best timeline returned scores no worse than the best of them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

ScoreFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray | None]]
"""``score(timelines)``: timelines (P, M, T, D) ints -> (scores (P, M), lower is better;
coasted (P, M, T) bool, the steps the rate shield flew as coasts in every episode that scored
the timeline, or None without the shield)."""


@dataclass(frozen=True)
class CemSettings:
    """The generation loop's settings.

    Attributes:
        population: timelines sampled per problem and generation.
        generations: iterations.
        elite: timelines per problem the distribution is fitted to (the best so far).
        smoothing: weight of the elite's frequencies in each update, in (0, 1].
        min_prob: floor of every choice's probability (keeps exploring), in [0, 1 / C).
    """

    population: int = 64
    generations: int = 40
    elite: int = 8
    smoothing: float = 0.7
    min_prob: float = 0.002

    def __post_init__(self) -> None:
        for name in ("population", "generations", "elite"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
                raise ValueError(f"{name}={value!r}: must be a positive integer")
        if self.elite > self.population:
            raise ValueError(f"elite={self.elite} must not exceed population={self.population}")
        if not 0.0 < self.smoothing <= 1.0:
            raise ValueError(f"smoothing={self.smoothing!r}: must lie in (0, 1]")
        if not 0.0 <= self.min_prob < 1.0:
            raise ValueError(f"min_prob={self.min_prob!r}: must lie in [0, 1)")

    def check_choices(self, choices: int) -> None:
        """ValueError unless ``min_prob`` < 1 / ``choices`` (the floor leaves room to learn)."""
        if not self.min_prob < 1.0 / choices:
            raise ValueError(f"min_prob={self.min_prob!r}: must lie in [0, {1.0 / choices:g})")


@dataclass(frozen=True, eq=False)
class CemResult:
    """What a search found, per problem.

    Attributes:
        actions: the elite, best first (P, elite, T, D) ints.
        scores: their scores (P, elite).
        history: the best score after every generation (P, generations).
        warm_scores: the scores of the ``warm`` timelines (P, S), None without them.
    """

    actions: np.ndarray
    scores: np.ndarray
    history: np.ndarray
    warm_scores: np.ndarray | None = None


def coast_probs(steps: int, dims: int, choices: int, coast_prob: float) -> np.ndarray:
    """A distribution (T, D, C) with probability ``coast_prob`` on the coast at every step and
    the rest spread evenly over the other choices."""
    probs = np.full((steps, dims, choices), (1.0 - coast_prob) / (choices - 1))
    probs[..., 0] = coast_prob
    return probs


def concentrated_probs(timelines: np.ndarray, choices: int, weight: float) -> np.ndarray:
    """Distributions (..., T, D, C) with probability ``weight`` on each step's choice in
    ``timelines`` (..., T, D) and the rest spread evenly over the other choices."""
    timelines = np.asarray(timelines, dtype=np.int64)
    probs = np.full((*timelines.shape, choices), (1.0 - weight) / (choices - 1))
    np.put_along_axis(probs, timelines[..., None], weight, axis=-1)
    return probs


def cem_search(
    score: ScoreFunction,
    probs: np.ndarray,
    settings: CemSettings,
    rngs: Sequence[np.random.Generator],
    warm: np.ndarray | None = None,
    on_generation: Callable[[int, np.ndarray], None] | None = None,
) -> CemResult:
    """Run the generations of the module docstring from distributions ``probs`` (P, T, D, C).

    Args:
        score: scores timelines (`ScoreFunction`).
        probs: each problem's initial distribution.
        settings: population, generations, elite, smoothing and floor.
        rngs: one generator per problem (P).
        warm: timelines (P, S, T, D) put in each problem's pool before the first generation
            (scored by ``score`` once), or None.
        on_generation: called as ``on_generation(generation, scores)`` after each one, with
            the elite's scores (P, elite), best first.

    Returns:
        each problem's elite, its scores, the history of its best score and the warm
        timelines' scores.
    """
    probs = np.array(probs, dtype=np.float64)
    n_problems, steps, dims, choices = probs.shape
    if len(rngs) != n_problems:
        raise ValueError(
            f"cem_search needs one generator per problem ({n_problems}), got {len(rngs)}"
        )
    settings.check_choices(choices)
    if warm is None:
        best_actions = np.zeros((n_problems, 0, steps, dims), dtype=np.int64)
        best_scores = np.zeros((n_problems, 0))
    else:
        warm = np.array(warm, dtype=np.int64)
        if warm.shape[0] != n_problems or warm.shape[2:] != (steps, dims):
            raise ValueError(
                f"warm timelines must have shape ({n_problems}, S, {steps}, {dims}), "
                f"got {warm.shape}"
            )
        best_actions, best_scores = _scored(score, warm)
    warm_scores = None if warm is None else best_scores.copy()
    population, elite, smoothing = settings.population, settings.elite, settings.smoothing
    history = np.zeros((n_problems, settings.generations))
    for generation in range(settings.generations):
        # Inverse-CDF sampling of every (candidate, step, dimension) at once, per problem.
        u = np.stack([rng.random((population, steps, dims, 1)) for rng in rngs])
        cdf = np.cumsum(probs, axis=-1)
        candidates = np.minimum((u > cdf[:, None]).sum(axis=-1), choices - 1)
        candidates, scores = _scored(score, candidates)
        pool_actions = np.concatenate([best_actions, candidates], axis=1)
        pool_scores = np.concatenate([best_scores, scores], axis=1)
        order = np.argsort(pool_scores, axis=1, kind="stable")[:, :elite]
        best_actions = np.take_along_axis(pool_actions, order[:, :, None, None], axis=1)
        best_scores = np.take_along_axis(pool_scores, order, axis=1)
        frequencies = np.stack([(best_actions == c).mean(axis=1) for c in range(choices)], axis=-1)
        probs = (1.0 - smoothing) * probs + smoothing * frequencies
        probs = np.maximum(probs, settings.min_prob)
        probs /= probs.sum(axis=-1, keepdims=True)
        history[:, generation] = best_scores[:, 0]
        if on_generation is not None:
            on_generation(generation, best_scores)
    return CemResult(best_actions, best_scores, history, warm_scores)


def _scored(score: ScoreFunction, timelines: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(``timelines`` with the commands the shield coasted everywhere made coasts, scores)."""
    scores, coasted = score(timelines)
    scores = np.asarray(scores, dtype=np.float64)
    if scores.shape != timelines.shape[:2]:
        raise ValueError(f"score returned shape {scores.shape}, not {timelines.shape[:2]}")
    if coasted is not None:
        timelines[coasted] = 0  # a coast: every dimension's choice "none"
    return timelines, scores
