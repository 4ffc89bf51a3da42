"""Non-learning baselines for the PPO excitation policies: an offline-optimized open-loop jet
timeline and a model-based greedy information planner.

Both implement the `agents.rollout.Policy` protocol, so `rollout` evaluates them exactly as it
evaluates the scripted maneuvers and the trained agents (same plants, same gyro noise).

- ``openloop`` (`agents.openloop`: `optimize_openloop`, `OpenLoopPlan`, `OpenLoopPolicy`,
  also importable from here): one action per decision step, found by the cross-entropy
  method on *training* plants only (seeds from ``plant_seed_base``, 900_000 by default,
  disjoint from evaluation near 100_000 and validation near 500_000), then replayed blind on
  other plants. It is the strongest thing a fixed maneuver can do under the env's budget: the
  paper's triple spin-up is one point of its search space.
- ``greedy`` (`GreedyPolicy`): each interval, the command whose predicted data most increase
  the information of the onboard estimator's regressor, predicted with the *nominal* (Table 2)
  model from the last measured rate; it reads the onboard estimator's state (which a real
  planner would have), never the true plant or the true rates.

For the information limit both come again with other objectives: ``oed`` and
``oed_posterior`` are the open-loop timeline optimized for the final Cramér–Rao bound and for
the final posterior bound under calibration priors; ``greedy_crlb`` and ``greedy_posterior``
the greedy planner scoring the same two bounds, predicted on nominal twins of the bodies.

As references, ``oracle``, ``oracle_crlb`` and ``oracle_posterior`` (`agents.oracle`) optimize,
for each plant of an evaluation, its own open-loop timeline on its true plant (for the LSE's
error, the Cramér–Rao bound and the posterior bound), warm-started from the population plan
above.

`make_baseline` builds every one by name (`BASELINES`).

Held-out plants 100000-100199, default kwargs and settings: median eps (eps_I / eps_R in
the full env) and jet-seconds used.

| env | reference | openloop | greedy |
|---|---|---|---|
| SaferInertia-v0 | triple: 0.168 %, 30 | 0.052 %, 30 | 0.091 %, 30 |
| SaferMassProps-v0 | thrusting: 3.37 / 3.63 %, 67 | 0.064 / 0.242 %, 61 | 0.078 / 0.239 %, 68 |

No rate violation for either baseline (thrusting: 4 of 200).
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from agents.openloop import (  # noqa: F401 (the open loop's public names, also from here)
    _STRUCTURE,
    OBJECTIVES,
    POSTERIOR_FALLBACK_PRIORS,
    TRAINING_SEED_BASE,
    OpenLoopPlan,
    OpenLoopPolicy,
    evaluate_sequences,
    final_scores,
    optimize_openloop,
    planning_priors,
    resolve_env_kwargs,
)
from agents.oracle import ORACLE_NAMES, make_oracle
from massprops_env.config import EnvConfig, error_preset
from massprops_env.core.estimation.lse import EstimatorBatch
from massprops_env.core.physics.dynamics import propagate
from massprops_env.core.physics.jet_select import command_to_multidiscrete
from massprops_env.core.physics.safer import COMMAND_NAMES, moment_about_com
from massprops_env.vector_env import SaferVectorEnv

# ----------------------------------------------------------------------------------------------
# Greedy: model-based information planner
# ----------------------------------------------------------------------------------------------

CRITERIA = ("logdet", "min_eig", "trace")
LOOKAHEADS = ("interval", "coast")
INFORMATION_MODELS = ("regressor", "fisher", "posterior")
COAST_RK4_STEP = 0.05
"""Largest RK4 step of the predicted coast, s (|w| <= ~1 rad/s: h |w| <= 0.05)."""


class GreedyPolicy:
    """Each interval, fire the elementary command after whose predicted data the onboard
    estimator expects the smallest relative error (model-based one-step planning).

    For every env and each of the 13 elementary commands the budget can pay for and the
    env's rate shield (if on) allows (the others, as `EpisodeBatch.action_masks` says, are
    never chosen):

    1. predict the interval's gyro samples, noise-free, from the last measured rate with
       the nominal (Table 2) inertia and the moment about the nominal c.m.
       (`dynamics.propagate`); with ``lookahead="coast"`` also the torque-free coast from
       the interval's end to the end of the episode, sampled every ``coast_dt`` s;
    2. fold them into a copy of the onboard estimator's state (`EstimatorBatch.update`, with
       the moment the estimator uses: about the env's known c.m. in the inertia env, about
       the origin plus the net force in the full env); the coast rows, sampled sparsely,
       count ``coast_dt / gyro dt`` times each (coast moments and forces are zero, so the
       running sums are exact at any sampling);
    3. score the information matrix A = D R^T R D + prior I of the parameters normalized by
       their nominal norms (D, as in the observation), R the regressor's square-root
       information factor: ``criterion="trace"``: -log trace(A^-1) (A-optimal; in the full
       env the mean over the inertia and c.m. blocks of A^-1), ``"logdet"``: log det A
       (D-optimal), ``"min_eig"``: log lambda_min(A) (E-optimal);
    4. drop the commands whose predicted |w| (over the interval, and the coast with the
       lookahead) exceeds ``rate_margin`` x the rate limit and fire the best of the rest
       (ties go to the lower action index, coast first);
    5. with ``wait_steps`` = W > 0, coast instead if coasting w = 1..W intervals (predicted
       the same way) and then firing the best command scores higher than firing now.

    Why these defaults (median eps over validation plants 500000-500039; the triple spin-up
    gets 0.130 % there in the inertia env, thrusting 3.27 % / 3.77 % in the full env):

    - The coast lookahead is what makes a one-step planner work: scoring only the interval
      (0.55 % min_eig, 1.21 % logdet) prefers small immediate gains to the rows a faster
      spin yields for the rest of the episode (0.106 % / 0.181 % with the lookahead).
    - Plain greedy spends the budget in the first 15 s. Waiting one interval when that
      looks better (W = 1) spreads the firings over the episode, as the triple spin-up does:
      inertia env 0.0625 % (trace), 0.0643 % (logdet), 0.0809 % (min_eig); W = 2 waits too
      long (0.100 %). In the full env it under-spends the 68 jet-s (24 used; eps_I / eps_R
      0.226 / 0.748 %) while firing at once is much better (0.070 / 0.264 %), hence the
      default W per env (1 without, 0 with the c.m. estimated).
    - trace beats logdet and min_eig because eps is the norm of the relative error vector,
      whose expected square is trace(A^-1) up to the noise scale: A-optimality scores what
      the env scores; log det also rewards shrinking directions that are already small,
      lambda_min only the weakest one. Full env, W = 0: trace 0.070 / 0.264 %, logdet
      0.123 / 0.222 %.
    - Information per jet-second (``per_jet_second=True``) was worse (0.122 % trace,
      0.116 % min_eig, W = 0): it favours the weak single jets.
    - prior_sd 0.1 / 1 / 10 gave 0.0659 / 0.0625 / 0.0745 %, rate_margin 0.8 0.0726 %
      (0.9: no violation seen), coast_dt 1 s 0.0686 %.

    All N envs x 13 commands go through one `propagate` and one `EstimatorBatch.update` call
    per phase. The true plant and the true rates are never read. ``planning_time_s``
    accumulates the time spent in `act`.

    Args:
        criterion: "trace", "logdet" or "min_eig".
        lookahead: "interval" (score the interval's data only) or "coast" (the interval and
            the coast to the end of the episode after it).
        coast_dt: sampling of the predicted coast, s (a multiple of the gyro interval).
        rate_margin: share of the rate limit the predicted |w| may reach (0-1].
        prior_sd: a priori relative SD of the normalized parameters; the prior information
            is (noise SD x rate limit x |I_nominal|)^2 / prior_sd^2, the energy residual of
            one sample at the rate limit (keeps A invertible while Phi is rank-deficient).
        per_jet_second: score firings by their gain over coasting per jet-second (no
            waiting then).
        wait_steps: W above; None: 1 in the inertia env, 0 in the full env (the regressor
            planner only).
        information: "regressor" (steps 2-3 above: the onboard LSE's information) or
            "fisher" (the ``greedy_crlb`` baseline: the Fisher information of the rates
            themselves, whose inverse is the Cramér–Rao bound; see `_fisher_scores`) or
            "posterior" (the ``greedy_posterior`` baseline: the posterior bound under priors
            on the jets' and the gyro's calibration; see `_posterior_scores_of`).
        priors: the posterior planner's priors (an error preset's name); None: the world's
            own error bounds, or `POSTERIOR_FALLBACK_PRIORS` in a world without errors.
        name: the policy's name in evaluations.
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
        information: str = "regressor",
        priors: str | None = None,
        name: str = "greedy",
    ):
        if information not in INFORMATION_MODELS:
            raise ValueError(f"information={information!r}: must be one of {INFORMATION_MODELS}")
        self.information = information
        if criterion not in CRITERIA:
            raise ValueError(f"criterion={criterion!r}: must be one of {CRITERIA}")
        if lookahead not in LOOKAHEADS:
            raise ValueError(f"lookahead={lookahead!r}: must be one of {LOOKAHEADS}")
        if not (np.isfinite(coast_dt) and coast_dt > 0):
            raise ValueError(f"coast_dt={coast_dt!r}: must be positive")
        if not 0.0 < rate_margin <= 1.0:
            raise ValueError(f"rate_margin={rate_margin!r}: must lie in (0, 1]")
        if not (np.isfinite(prior_sd) and prior_sd > 0):
            raise ValueError(f"prior_sd={prior_sd!r}: must be positive")
        self.criterion = criterion
        self.lookahead = lookahead
        self.coast_dt = float(coast_dt)
        self.rate_margin = float(rate_margin)
        self.prior_sd = float(prior_sd)
        self.per_jet_second = bool(per_jet_second)
        if wait_steps is not None and (
            not isinstance(wait_steps, (int, np.integer)) or wait_steps < 0
        ):
            raise ValueError(f"wait_steps={wait_steps!r}: must be None or a non-negative integer")
        self.wait_steps = wait_steps
        if priors is not None and information != "posterior":
            raise ValueError(f"priors={priors!r}: only the posterior planner takes priors")
        if priors is not None:
            try:
                error_preset(priors)
            except ValueError as error:
                raise ValueError(f"priors={priors!r}: {error}") from None
        self.priors = priors
        self.name = name
        self.planning_time_s = 0.0

    def reset(self, env: SaferVectorEnv) -> None:
        engine = env.engine
        config = env.config
        commands = np.arange(len(COMMAND_NAMES))
        if config.action_mode == "discrete":
            self._candidates = commands
        else:
            self._candidates = np.stack([command_to_multidiscrete(c) for c in COMMAND_NAMES])
        self._rows = engine.table.flat_index(self._candidates)
        if self.wait_steps is None:
            self._wait = 0 if config.estimate_com else 1
        else:
            self._wait = int(self.wait_steps)
        nominal = engine.model.nominal
        self._inertia = np.asarray(nominal.inertia, dtype=float)
        self._inertia_inv = np.linalg.inv(self._inertia)
        self._com = np.asarray(nominal.com, dtype=float)
        # The planning copy of the estimator: plain LSE (only R matters here), no known values
        # beyond the env's.
        self._spec = dataclasses.replace(engine.spec, compensate_bias=False)
        self._dt = engine.gyro.dt
        stride = self.coast_dt / self._dt
        if abs(stride - round(stride)) > 1e-9 or round(stride) < 1:
            raise ValueError(
                f"coast_dt={self.coast_dt!r}: must be a whole number of gyro intervals "
                f"({self._dt} s)"
            )
        self._stride = round(stride)
        scale = engine.theta_scale[self._spec.free_idx]
        self._scale = scale
        sigma = self._spec.noise_sd * engine.rate_limit * np.linalg.norm(nominal.theta[:6])
        self._prior = (sigma / self.prior_sd) ** 2
        if self.information == "fisher":
            n, p = env.num_envs, self._spec.n_params
            self._twin_w = np.zeros((n, 3))
            self._twin_momentum = np.zeros((n, 3, p))
            self._twin_info = np.zeros((n, p, p))
            self._last_fired = None
            self._wait = 0
        if self.information == "posterior":
            self._reset_posterior(env)
        self.planning_time_s = 0.0

    def _reset_posterior(self, env: SaferVectorEnv) -> None:
        from massprops_env.core.engine.planning import make_twins

        config = env.config
        preset = planning_priors(config, self.priors)
        if preset is not None:
            config = dataclasses.replace(config, priors=preset)
        priors = config.calibration_priors()
        if priors is None:
            raise ValueError(
                f"priors={self.priors!r}: the posterior planner needs some nonzero prior"
            )
        engine = env.engine
        self._twin_model, self._twins = make_twins(
            engine.params, engine.table, priors, self.prior_sd, env.num_envs
        )
        self._figure_columns = [0, 1, 2] if self._spec.estimate_com else [0, 1]
        self._last_set = None
        self._wait = 0

    def _score(self, r_aug, extra=None, weight=1.0) -> np.ndarray:
        p = r_aug.shape[-1] - 1
        r = r_aug[:, :p, :p] * self._scale[None, None, :]
        info = np.einsum("bki,bkj->bij", r, r)
        if extra is not None:
            rc = extra[:, :p, :p] * self._scale[None, None, :]
            info += weight * np.einsum("bki,bkj->bij", rc, rc)
        info += self._prior * np.eye(p)[None]
        return self._criterion(info)

    def _planning_estimator(self, batch, dt, source: EstimatorBatch, repeat: int, r_aug=True):
        est = EstimatorBatch(self._spec, batch, dt, np.zeros((batch, 3)))
        est.w_prev[:] = np.repeat(source.w_prev, repeat, axis=0)
        est.lin[:] = np.repeat(source.lin, repeat, axis=0)
        est.known_values[:] = np.repeat(source.known_values, repeat, axis=0)
        if r_aug:
            est.r_aug[:] = np.repeat(source.r_aug, repeat, axis=0)
            est.n_rows[:] = np.repeat(source.n_rows, repeat, axis=0)
        return est

    def _candidate_scores(self, env, source, w_start, after) -> tuple[np.ndarray, np.ndarray]:
        """Scores and predicted peak |w| (N, C) of firing each command for one interval from
        the estimator state ``source`` and rate ``w_start`` (N, 3), then (with the coast
        lookahead) coasting for ``after`` (N,) more intervals."""
        engine = env.engine
        config = env.config
        n, c = env.num_envs, self._rows.size
        b = n * c
        table = engine.table
        allowed = engine.jets_allowed()
        m_origin = table.moment_origin[self._rows[None, :], allowed[:, None]]  # (N, C, 3)
        force = table.force[self._rows[None, :], allowed[:, None]]
        m_dynamics = moment_about_com(m_origin, force, self._com)
        if self._spec.estimate_com:
            m_estimator = m_origin
        else:
            m_estimator = moment_about_com(m_origin, force, engine.com[:, None, :])
        k = engine.samples_per_step
        inertia = np.broadcast_to(self._inertia, (b, 3, 3))
        inertia_inv = np.broadcast_to(self._inertia_inv, (b, 3, 3))
        moments = np.repeat(m_dynamics.reshape(b, 1, 3), k, axis=1)
        rates = propagate(
            np.repeat(w_start, c, axis=0),
            inertia,
            moments,
            self._dt,
            config.n_substeps,
            inertia_inv,
        )
        est = self._planning_estimator(b, self._dt, source, c)
        est.update(
            rates,
            np.repeat(m_estimator.reshape(b, 1, 3), k, axis=1),
            np.repeat(force.reshape(b, 1, 3), k, axis=1),
        )
        peak = np.linalg.norm(rates, axis=-1).max(axis=1)
        extra = None
        if self.lookahead == "coast":
            left_s = np.maximum(after, 0) * config.decision_interval
            n_coast = np.floor(left_s / self.coast_dt + 1e-9).astype(np.int64)
            horizon = int(n_coast.max())
            if horizon > 0:
                coast_dt = self._stride * self._dt
                substeps = max(1, int(np.ceil(coast_dt / COAST_RK4_STEP - 1e-9)))
                coast = propagate(
                    rates[:, -1],
                    inertia,
                    np.zeros((b, horizon, 3)),
                    coast_dt,
                    substeps,
                    inertia_inv,
                )
                window = np.arange(horizon)[None, :] < np.repeat(n_coast, c)[:, None]
                tail = self._planning_estimator(b, coast_dt, est, 1, r_aug=False)
                zeros = np.zeros((b, horizon, 3))
                tail.update(coast, zeros, zeros, in_window=window)
                extra = tail.r_aug
                speed = np.where(window, np.linalg.norm(coast, axis=-1), 0.0)
                peak = np.maximum(peak, speed.max(axis=1))
        score = self._score(est.r_aug, extra, float(self._stride)).reshape(n, c)
        return score, peak.reshape(n, c)

    def _fisher_scores(self, env, after) -> tuple[np.ndarray, np.ndarray]:
        """Scores and predicted peak |w| (N, C) of each command by the Fisher information.

        The planner keeps a twin of every body: the nominal plant, from rest, under the
        commands it fired, integrated with its sensitivities (`information.
        sensitivity_rollout`), so that its information F (J^T J) of the data so far is what
        the nominal plant would have given. A candidate adds its interval's samples and, with
        the coast lookahead, the coast to the episode's end sampled every ``coast_dt`` s
        (each sample standing for coast_dt / dt). The score is ``criterion`` on
        A = D F D / s^2 + I / prior_sd^2, the information of the parameters relative to their
        nominal norms (D) with the gyro's noise s: for "trace", minus the mean over groups of
        log trace A^-1, whose square root is the relative Cramér–Rao bound.
        """
        from massprops_env.core.information.bounds import sensitivity_rollout

        engine = env.engine
        config = env.config
        n, c = env.num_envs, self._rows.size
        b = n * c
        k = engine.samples_per_step
        n_com = 3 if self._spec.estimate_com else 0
        allowed = engine.jets_allowed()
        m_origin = engine.table.moment_origin[self._rows[None, :], allowed[:, None]]
        force = engine.table.force[self._rows[None, :], allowed[:, None]]
        moment = moment_about_com(m_origin, force, self._com)  # about the nominal c.m.
        inertia = np.ascontiguousarray(np.broadcast_to(self._inertia, (b, 3, 3)))
        inertia_inv = np.ascontiguousarray(np.broadcast_to(self._inertia_inv, (b, 3, 3)))
        w = np.repeat(self._twin_w, c, axis=0)
        momentum = np.repeat(self._twin_momentum, c, axis=0)
        info = np.repeat(self._twin_info, c, axis=0)
        peak = sensitivity_rollout(
            w, momentum, inertia, inertia_inv,
            np.repeat(moment.reshape(b, 1, 3), k, axis=1),
            np.repeat(force.reshape(b, 1, 3), k, axis=1),
            self._dt, config.n_substeps, n_com, 1.0, info,
        )  # fmt: skip
        horizon = int(
            np.floor(max(int(np.max(after)), 0) * config.decision_interval / self.coast_dt)
        )
        if self.lookahead == "coast" and horizon > 0:
            coast_dt = self._stride * self._dt
            substeps = max(1, int(np.ceil(coast_dt / COAST_RK4_STEP - 1e-9)))
            zeros = np.zeros((b, horizon, 3))
            coast_peak = sensitivity_rollout(
                w,
                momentum,
                inertia,
                inertia_inv,
                zeros,
                zeros,
                coast_dt,
                substeps,
                n_com,
                float(self._stride),
                info,
            )
            peak = np.maximum(peak, coast_peak)
        scale = engine.theta_scale
        relative = info * scale[None, :, None] * scale[None, None, :] / self._spec.noise_sd**2
        relative += np.eye(scale.size)[None] / self.prior_sd**2
        return self._criterion(relative).reshape(n, c), peak.reshape(n, c)

    def _criterion(self, info: np.ndarray) -> np.ndarray:
        """``criterion`` on information matrices (B, p, p) of normalized parameters."""
        p = info.shape[-1]
        if self.criterion == "logdet":
            return np.linalg.slogdet(info)[1]
        if self.criterion == "min_eig":
            return np.log(np.maximum(np.linalg.eigvalsh(info)[:, 0], 1e-300))
        diag = np.einsum("bii->bi", np.linalg.inv(info))
        groups = [slice(0, 6), slice(6, None)] if p > 6 else [slice(0, p)]
        return -np.mean([np.log(diag[:, g].sum(axis=1)) for g in groups], axis=0)

    def _advance_twin(self, env) -> None:
        """Move the fisher planner's twins over the interval just fired."""
        from massprops_env.core.information.bounds import sensitivity_rollout

        if self._last_fired is None:
            return
        moment, force = self._last_fired
        n, k = env.num_envs, env.engine.samples_per_step
        sensitivity_rollout(
            self._twin_w,
            self._twin_momentum,
            np.ascontiguousarray(np.broadcast_to(self._inertia, (n, 3, 3))),
            np.ascontiguousarray(np.broadcast_to(self._inertia_inv, (n, 3, 3))),
            np.repeat(moment[:, None], k, axis=1),
            np.repeat(force[:, None], k, axis=1),
            self._dt,
            env.config.n_substeps,
            3 if self._spec.estimate_com else 0,
            1.0,
            self._twin_info,
        )

    def _posterior_scores_of(self, env, after) -> tuple[np.ndarray, np.ndarray]:
        """Scores and predicted peak |w| (N, C) of each command by the posterior bound.

        The planner keeps a twin of every body (`core.posterior_planning`): the nominal
        plant, from rest, under the commands it fired, carrying the running posterior the
        env's step keeps (so its bound is what the data so far would bound on the nominal
        plant, under the priors). A candidate adds its interval's samples and, with the coast
        lookahead, the coast to the episode's end sampled every ``coast_dt`` s (each sample
        standing for coast_dt / dt). The score is minus the mean over posterior_I and
        posterior_shape (and posterior_R in the full env) of their log10: the "posterior"
        reward's figure. ``prior_sd`` is the relative SD of a weak prior on the mass
        properties that keeps the bound finite before the data determine them.
        """
        from massprops_env.core.engine.planning import (
            advance_twins,
            repeat_twins,
            twin_figures,
        )

        engine, config, model = env.engine, env.config, self._twin_model
        n, c = env.num_envs, self._rows.size
        k = engine.samples_per_step
        sets = model.slot_set[self._rows[None, :], engine.jets_allowed()[:, None]].ravel()
        copies = repeat_twins(self._twins, c)
        peak = advance_twins(copies, model, sets, np.full(n * c, k), self._dt, config.n_substeps)
        if self.lookahead == "coast":
            left_s = np.maximum(after, 0) * config.decision_interval
            n_coast = np.floor(left_s / self.coast_dt + 1e-9).astype(np.int64)
            if n_coast.max() > 0:
                coast_dt = self._stride * self._dt
                substeps = max(1, int(np.ceil(coast_dt / COAST_RK4_STEP - 1e-9)))
                coast_peak = advance_twins(
                    copies,
                    model,
                    np.full(n * c, -1),
                    np.repeat(n_coast, c),
                    coast_dt,
                    substeps,
                    weight=float(self._stride),
                )
                peak = np.maximum(peak, coast_peak)
        figures = twin_figures(copies, model)[:, self._figure_columns]
        score = -np.log10(np.maximum(figures, 1e-300)).mean(axis=1)
        return score.reshape(n, c), peak.reshape(n, c)

    def act(self, obs: np.ndarray, env: SaferVectorEnv) -> np.ndarray:
        started = time.perf_counter()
        if self.information in ("fisher", "posterior"):
            return self._act_twin(env, started)
        engine = env.engine
        config = env.config
        n, c = env.num_envs, self._rows.size
        limit = self.rate_margin * engine.rate_limit
        valid = engine.actions_allowed(self._candidates)  # the propellant and the shield
        after = config.max_episode_steps - engine.steps - 1  # intervals after this one
        w_measured = engine.rates_obs[:, 0].copy()  # the last gyro sample
        score, peak = self._candidate_scores(env, engine.estimator, w_measured, after)
        if self.per_jet_second:
            jets = np.maximum(engine.table.requested_jets[self._rows], 1)[None, :]
            score = np.where(np.arange(c)[None, :] == 0, 0.0, (score - score[:, :1]) / jets)
        feasible = valid & (peak <= limit)
        feasible[:, 0] = True  # coasting is always possible
        best = np.argmax(np.where(feasible, score, -np.inf), axis=1)
        if self._wait and not self.per_jet_second:
            # Would coasting first, then firing, beat firing now? Coast w intervals (the
            # nominal prediction's rows at the gyro rate), then score every firing again.
            waited = self._planning_estimator(n, self._dt, engine.estimator, 1)
            w, pre_peak = w_measured, np.zeros(n)
            best_wait = np.full(n, -np.inf)
            k = engine.samples_per_step
            for wait in range(1, self._wait + 1):
                possible = after - wait >= 0
                if not possible.any():
                    break
                rates = propagate(
                    w,
                    np.broadcast_to(self._inertia, (n, 3, 3)),
                    np.zeros((n, k, 3)),
                    self._dt,
                    config.n_substeps,
                    np.broadcast_to(self._inertia_inv, (n, 3, 3)),
                )
                waited.update(rates, np.zeros((n, k, 3)), np.zeros((n, k, 3)))
                w = rates[:, -1].copy()
                pre_peak = np.maximum(pre_peak, np.linalg.norm(rates, axis=-1).max(axis=1))
                later, later_peak = self._candidate_scores(env, waited, w, after - wait)
                ok = valid & (np.maximum(later_peak, pre_peak[:, None]) <= limit)
                ok[:, 0] = True
                value = np.where(ok, later, -np.inf).max(axis=1)
                best_wait = np.maximum(best_wait, np.where(possible, value, -np.inf))
            chosen = score[np.arange(n), best]
            best = np.where(best_wait > chosen, 0, best)
        self.planning_time_s += time.perf_counter() - started
        return self._candidates[best]

    def _act_twin(self, env, started: float) -> np.ndarray:
        """One step of the twin planners (``information`` "fisher" or "posterior"): move the
        twins over the interval just fired, score every command, fire the best feasible."""
        engine = env.engine
        posterior = self.information == "posterior"
        after = env.config.max_episode_steps - engine.steps - 1
        if posterior:
            self._advance_posterior_twins(env)
            score, peak = self._posterior_scores_of(env, after)
        else:
            self._advance_twin(env)
            score, peak = self._fisher_scores(env, after)
        valid = engine.actions_allowed(self._candidates)  # the propellant and the shield
        feasible = valid & (peak <= self.rate_margin * engine.rate_limit)
        feasible[:, 0] = True
        best = np.argmax(np.where(feasible, score, -np.inf), axis=1)
        rows, allowed = self._rows[best], engine.jets_allowed()
        if posterior:
            self._last_set = self._twin_model.slot_set[rows, allowed]
        else:
            m_origin = engine.table.moment_origin[rows, allowed]
            force = engine.table.force[rows, allowed]
            self._last_fired = (moment_about_com(m_origin, force, self._com), force)
        self.planning_time_s += time.perf_counter() - started
        return self._candidates[best]

    def _advance_posterior_twins(self, env) -> None:
        """Move the posterior planner's twins over the interval just fired."""
        from massprops_env.core.engine.planning import advance_twins

        if self._last_set is None:
            return
        n, k = env.num_envs, env.engine.samples_per_step
        advance_twins(
            self._twins, self._twin_model, self._last_set, np.full(n, k), self._dt,
            env.config.n_substeps,
        )  # fmt: skip


# ----------------------------------------------------------------------------------------------
# Registry
# ----------------------------------------------------------------------------------------------

BASELINES = (
    "greedy",
    "openloop",
    "oed",
    "greedy_crlb",
    "oed_posterior",
    "greedy_posterior",
    *ORACLE_NAMES.values(),
)
PLAN_NAMES = {"lse": "openloop", "crlb": "oed", "posterior": "oed_posterior"}
"""The baseline a loaded plan is named after, by its objective."""


def make_baseline(name: str, env_id: str, env_kwargs: dict[str, Any] | None = None, **options):
    """A baseline policy by name, for env ``env_id`` with ``env_kwargs`` over its defaults.

    - ``"openloop"``: with ``plan_path=...`` the plan saved there (ValueError if it was
      optimized for another env id or a different action mode, decision interval or episode
      length); otherwise `optimize_openloop` runs with the other ``options``, and with
      ``save_path=...`` the plan is saved there.
    - ``"oed"``: as ``"openloop"`` with ``objective="crlb"``: the timeline optimized for the
      final Cramér–Rao bound (optimal experiment design) instead of the LSE's error.
    - ``"oed_posterior"``: as ``"openloop"`` with ``objective="posterior"``: for the final
      posterior bound under calibration priors (the world's, else the flight preset's).
    - ``"greedy"``: `GreedyPolicy` (``options`` are its arguments); ``"greedy_crlb"`` the
      same planner scoring the predicted Fisher information of the rates
      (``information="fisher"``); ``"greedy_posterior"`` scoring the predicted posterior
      bound under calibration priors (``information="posterior"``; the world's priors, else
      the flight preset's).
    - ``"oracle"``, ``"oracle_crlb"``, ``"oracle_posterior"``: `agents.oracle.OraclePolicy`
      for the LSE's error, the Cramér–Rao bound and the posterior bound, each env's own
      timeline optimized on its true plant (`agents.oracle.make_oracle` takes the options).

    Raises ValueError for an unknown name (listing the known ones), an unknown env id or
    invalid options.
    """
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}; known: {', '.join(BASELINES)}")
    if name in ORACLE_NAMES.values():
        return make_oracle(name, env_id, env_kwargs, **options)
    kwargs = resolve_env_kwargs(env_id, env_kwargs)
    if name == "greedy":
        return GreedyPolicy(**options)
    if name == "greedy_crlb":
        return GreedyPolicy(**{"information": "fisher", "name": "greedy_crlb", **options})
    if name == "greedy_posterior":
        return GreedyPolicy(**{"information": "posterior", "name": "greedy_posterior", **options})
    options = dict(options)
    if name == "oed":
        options.setdefault("objective", "crlb")
    if name == "oed_posterior":
        options.setdefault("objective", "posterior")
    plan_path, save_path = options.pop("plan_path", None), options.pop("save_path", None)
    if plan_path is not None:
        if options:
            raise ValueError(
                f"options {sorted(options)} are for optimizing; a plan loaded from "
                f"{str(plan_path)!r} takes none"
            )
        plan = OpenLoopPlan.load(plan_path)
        if plan.env_id != env_id:
            raise ValueError(
                f"the plan in {str(plan_path)!r} was optimized for {plan.env_id}, not {env_id}"
            )
        wanted = EnvConfig.from_kwargs(**kwargs)
        for key in _STRUCTURE:
            if getattr(plan.config, key) != getattr(wanted, key):
                raise ValueError(
                    f"the plan in {str(plan_path)!r} was optimized for "
                    f"{key}={getattr(plan.config, key)!r}, not {getattr(wanted, key)!r}"
                )
    else:
        plan = optimize_openloop(env_id, env_kwargs, **options)
        if save_path is not None:
            plan.save(save_path)
    objective = plan.settings.get("objective", "lse")
    return OpenLoopPolicy(plan, name=PLAN_NAMES.get(objective, name))
