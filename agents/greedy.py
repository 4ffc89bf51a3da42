"""The greedy information planner (``greedy``, ``greedy_crlb``, ``greedy_posterior``): each
interval, the elementary command whose predicted data score best, predicted with the
*nominal* (Table 2) model from what a real planner would know (the gyro and the onboard
estimator's state, never the true plant or the true rates).

`GreedyPolicy` is the planner: candidate commands, the rate-limit screen, the pick of the
best. What it scores is a scorer of `agents.greedy_scorers` chosen by ``objective``.
"""

from __future__ import annotations

import time

import numpy as np

from agents.greedy_scorers import SCORERS, GreedySettings, Scorer, nominal_model
from massprops_env.core.engine.objective import objective_name
from massprops_env.vector_env import SaferVectorEnv


def rate_screen(valid: np.ndarray, peak: np.ndarray, limit) -> np.ndarray:
    """The commands (N, C) bool that ``valid`` (N, C) allows and whose predicted peak |w|
    (N, C) stays within ``limit`` (rad/s); coasting (command 0) is always possible."""
    feasible = valid & (peak <= limit)
    feasible[:, 0] = True
    return feasible


def best_feasible(score: np.ndarray, peak: np.ndarray, valid: np.ndarray, limit) -> np.ndarray:
    """Each env's best command (N,) by ``score`` (N, C) among those `rate_screen` keeps;
    ties go to the lower index."""
    return np.argmax(np.where(rate_screen(valid, peak, limit), score, -np.inf), axis=1)


class GreedyPolicy:
    """Each interval, fire the elementary command after whose predicted data the objective
    scores best (model-based one-step planning).

    For every env and each of the 13 elementary commands the budget can pay for and the
    env's rate shield (if on) allows (the others, as `EpisodeBatch.action_masks` says, are
    never chosen):

    1. the scorer (``objective``) predicts the interval's data, noise-free, on the
       nominal model, and with ``lookahead="coast"`` also the torque-free coast from the
       interval's end to the end of the episode, sampled every ``coast_dt`` s, and scores
       what they leave the objective at;
    2. the planner drops the commands whose predicted |w| (over the interval, and the coast
       with the lookahead) exceeds ``rate_margin`` x the rate limit and fires the best of
       the rest (ties go to the lower action index, coast first);
    3. with ``wait_steps`` = W > 0 (the regressor scorer only), it coasts instead if
       coasting w = 1..W intervals (predicted the same way) and then firing the best
       command scores higher than firing now.

    All N envs x 13 commands go through one prediction per phase. ``planning_time_s``
    accumulates the time spent in `act`. docs/results.md gives the measurements behind the
    defaults.

    Args:
        criterion: "trace" (A-optimal: -log trace(A^-1); in the full env the mean over the
            inertia and c.m. blocks of A^-1), "logdet" (D-optimal: log det A) or "min_eig"
            (E-optimal: log lambda_min(A)), A the information of the normalized parameters
            (`agents.greedy_scorers.criterion_values`; the posterior scorer scores its
            bound's figure instead).
        lookahead: "interval" (score the interval's data only) or "coast" (the interval and
            the coast to the end of the episode after it).
        coast_dt: sampling of the predicted coast, s (a multiple of the gyro interval).
        rate_margin: share of the rate limit the predicted |w| may reach (0-1].
        prior_sd: a priori relative SD of the normalized parameters (keeps A invertible
            while the data leave it rank-deficient).
        per_jet_second: score firings by their gain over coasting per jet-second (the
            regressor scorer only; no waiting then).
        wait_steps: W above; None: 1 in the inertia env, 0 in the full env (the regressor
            scorer only).
        objective: what the scorer predicts (`massprops_env.core.engine.objective`, the
            keys of `agents.greedy_scorers.SCORERS`): "lse" (the onboard LSE's information,
            `RegressorScorer`), "crlb" (the ``greedy_crlb`` baseline: the Fisher information
            of the rates, whose inverse is the Cramér–Rao bound, `FisherScorer`) or
            "posterior" (the ``greedy_posterior`` baseline: the posterior bound under priors
            on the jets' and the gyro's calibration, `PosteriorScorer`).
        priors: the posterior scorer's priors (an error preset's name); None: the world's
            own error bounds, or `agents.openloop.POSTERIOR_FALLBACK_PRIORS` in a world
            without errors.
        name: the policy's name in evaluations.
        information: the earlier name of ``objective`` (with its values "regressor" and
            "fisher" for "lse" and "crlb"), accepted with a DeprecationWarning.
    """

    name = "greedy"

    def __init__(
        self,
        criterion: str = "trace",
        lookahead: str = "coast",
        coast_dt: float = 0.5,
        rate_margin: float = 0.9,
        prior_sd: float = 1.0,
        per_jet_second: bool = False,
        wait_steps: int | None = None,
        *,
        objective: str = "lse",
        priors: str | None = None,
        name: str = "greedy",
        information: str | None = None,
    ):
        if information is not None:  # the earlier name of ``objective``
            objective = objective_name(information, "information", renamed_to="objective")
        self.settings = GreedySettings(
            criterion=criterion,
            lookahead=lookahead,
            coast_dt=coast_dt,
            rate_margin=rate_margin,
            prior_sd=prior_sd,
            per_jet_second=per_jet_second,
            wait_steps=wait_steps,
            objective=objective,
            priors=priors,
        )
        self.scorer: Scorer = SCORERS[self.settings.objective](self.settings)
        self.name = name
        self.planning_time_s = 0.0
        self._model = None

    def __getattr__(self, key: str):
        # The settings read as the policy's own attributes (policy.objective, ...).
        if key != "settings" and key in GreedySettings.__dataclass_fields__:
            return getattr(self.settings, key)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {key!r}")

    def reset(self, env: SaferVectorEnv) -> None:
        self._model = nominal_model(env, self.settings.coast_dt)
        self.scorer.reset(env, self._model)
        self.planning_time_s = 0.0

    def act(self, obs: np.ndarray, env: SaferVectorEnv) -> np.ndarray:
        started = time.perf_counter()
        engine, model = env.engine, self._model
        limit = self.settings.rate_margin * engine.rate_limit
        valid = engine.actions_allowed(model.commands)  # the propellant and the shield
        after = env.config.max_episode_steps - engine.steps - 1  # intervals after this one
        score, peak = self.scorer.score(env, after)
        best = best_feasible(score, peak, valid, limit)
        if self.scorer.wait_steps:
            best = self._unless_waiting_pays(env, score, best, (valid, limit), after)
        self.scorer.commit(env, model.rows[best])
        self.planning_time_s += time.perf_counter() - started
        return model.commands[best]

    def _unless_waiting_pays(self, env, score, best, screen, after) -> np.ndarray:
        """``best`` (N,), or coasting (0) where coasting w = 1..W intervals and then firing
        the best feasible command (``screen``: valid (N, C), limit) scores higher."""
        valid, limit = screen
        n = env.num_envs
        best_wait = np.full(n, -np.inf)
        for possible, later, later_peak in self.scorer.after_coasting(env, after):
            value = np.where(rate_screen(valid, later_peak, limit), later, -np.inf).max(axis=1)
            best_wait = np.maximum(best_wait, np.where(possible, value, -np.inf))
        chosen = score[np.arange(n), best]
        return np.where(best_wait > chosen, 0, best)
