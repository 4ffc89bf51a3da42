"""What the greedy planner (`agents.greedy.GreedyPolicy`) maximizes: one scorer per objective.

Every scorer predicts, for each env and each candidate command, the data of firing it for
one interval (and, with the coast lookahead, of coasting to the episode's end after it) on
the *nominal* (Table 2) model, and scores what those data would leave the objective at:

- `RegressorScorer` (``objective="lse"``, the ``greedy`` baseline): the information
  of the onboard LSE's regressor, folded into a copy of the estimator's state;
- `FisherScorer` (``"crlb"``, ``greedy_crlb``): the Fisher information of the rates, on a
  nominal twin of every body (its inverse is the Cramér–Rao bound);
- `PosteriorScorer` (``"posterior"``, ``greedy_posterior``): the posterior bound under
  priors on the jets' and the gyro's calibration, on nominal twins as well.

They share one small interface (`Scorer`): ``reset(env, model)`` at the episode's start,
``score(env, after)`` the candidates' scores and predicted peak rates, ``commit(env, rows)``
the commands fired, and, for the planner's wait lookahead, ``after_coasting(env, after)``.
`SCORERS` holds them by name. None reads the true plant or the true rates.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from agents.openloop import planning_priors
from massprops_env.config import error_preset
from massprops_env.core.engine.objective import objective_name
from massprops_env.core.estimation.lse import EstimatorBatch
from massprops_env.core.physics.dynamics import (
    Integration,
    RigidBody,
    VariationalState,
    propagate,
)
from massprops_env.core.physics.jet_select import command_to_multidiscrete
from massprops_env.core.physics.safer import COMMAND_NAMES, moment_about_com
from massprops_env.vector_env import SaferVectorEnv

CRITERIA = ("logdet", "min_eig", "trace")
LOOKAHEADS = ("interval", "coast")
COAST_RK4_STEP = 0.05
"""Largest RK4 step of the predicted coast, s (|w| <= ~1 rad/s: h |w| <= 0.05)."""


@dataclass(frozen=True)
class GreedySettings:
    """The greedy planner's settings (`agents.greedy.GreedyPolicy` documents each),
    validated at construction: ValueError naming the bad field."""

    criterion: str = "trace"
    lookahead: str = "coast"
    coast_dt: float = 0.5
    rate_margin: float = 0.9
    prior_sd: float = 1.0
    per_jet_second: bool = False
    wait_steps: int | None = None
    objective: str = "lse"
    priors: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "objective", objective_name(self.objective, "objective"))
        if self.criterion not in CRITERIA:
            raise ValueError(f"criterion={self.criterion!r}: must be one of {CRITERIA}")
        if self.lookahead not in LOOKAHEADS:
            raise ValueError(f"lookahead={self.lookahead!r}: must be one of {LOOKAHEADS}")
        if not (np.isfinite(self.coast_dt) and self.coast_dt > 0):
            raise ValueError(f"coast_dt={self.coast_dt!r}: must be positive")
        if not 0.0 < self.rate_margin <= 1.0:
            raise ValueError(f"rate_margin={self.rate_margin!r}: must lie in (0, 1]")
        if not (np.isfinite(self.prior_sd) and self.prior_sd > 0):
            raise ValueError(f"prior_sd={self.prior_sd!r}: must be positive")
        wait = self.wait_steps
        if wait is not None and (not isinstance(wait, (int, np.integer)) or wait < 0):
            raise ValueError(f"wait_steps={wait!r}: must be None or a non-negative integer")
        self._check_priors()
        for name, kind in (("coast_dt", float), ("rate_margin", float), ("prior_sd", float)):
            object.__setattr__(self, name, kind(getattr(self, name)))
        object.__setattr__(self, "per_jet_second", bool(self.per_jet_second))

    def _check_priors(self) -> None:
        if self.priors is not None and self.objective != "posterior":
            raise ValueError(f"priors={self.priors!r}: only the posterior planner takes priors")
        if self.priors is not None:
            try:
                error_preset(self.priors)
            except ValueError as error:
                raise ValueError(f"priors={self.priors!r}: {error}") from None


@dataclass(frozen=True, eq=False)
class NominalModel:
    """What every scorer predicts with, read from the env at the episode's start.

    Attributes:
        commands: the candidate actions, the 13 elementary commands in the env's action
            form ((C,) discrete, (C, 6) multidiscrete).
        rows: their rows in the env's action table (C,).
        inertia, inertia_inv: the nominal inertia (3, 3), kg m^2, and its inverse.
        com: the nominal c.m. (3,), m.
        spec: the planning copy of the onboard estimator's spec (plain LSE).
        dt: the gyro interval, s.
        stride: gyro intervals per predicted coast sample (``coast_dt / dt``).
    """

    commands: np.ndarray
    rows: np.ndarray
    inertia: np.ndarray
    inertia_inv: np.ndarray
    com: np.ndarray
    spec: Any
    dt: float
    stride: int

    @property
    def coast_dt(self) -> float:
        """The predicted coast's sampling, s (a whole number of gyro intervals)."""
        return self.stride * self.dt


def nominal_model(env: SaferVectorEnv, coast_dt: float) -> NominalModel:
    """The `NominalModel` of ``env``; ValueError if ``coast_dt`` (s) is not a whole number
    of gyro intervals."""
    engine = env.engine
    commands = np.arange(len(COMMAND_NAMES))
    if env.config.action_mode != "discrete":
        commands = np.stack([command_to_multidiscrete(c) for c in COMMAND_NAMES])
    nominal = engine.model.nominal
    inertia = np.asarray(nominal.inertia, dtype=float)
    dt = engine.gyro.dt
    stride = coast_dt / dt
    if abs(stride - round(stride)) > 1e-9 or round(stride) < 1:
        raise ValueError(
            f"coast_dt={coast_dt!r}: must be a whole number of gyro intervals ({dt} s)"
        )
    return NominalModel(
        commands=commands,
        rows=engine.table.flat_index(commands),
        inertia=inertia,
        inertia_inv=np.linalg.inv(inertia),
        com=np.asarray(nominal.com, dtype=float),
        # Only R matters to the planning copy of the estimator: a plain LSE, no known
        # values beyond the env's.
        spec=dataclasses.replace(engine.spec, compensate_bias=False),
        dt=dt,
        stride=round(stride),
    )


def coast_substeps(coast_dt: float) -> int:
    """RK4 substeps per predicted coast sample of ``coast_dt`` s (`COAST_RK4_STEP`)."""
    return max(1, int(np.ceil(coast_dt / COAST_RK4_STEP - 1e-9)))


def criterion_values(criterion: str, jtj: np.ndarray) -> np.ndarray:
    """``criterion`` (`CRITERIA`) on information matrices (B, p, p) of normalized
    parameters (B,): "logdet" log det A (D-optimal), "min_eig" log lambda_min(A)
    (E-optimal), "trace" -log trace(A^-1) (A-optimal; with more than 6 parameters the mean
    over the inertia and c.m. blocks of A^-1)."""
    p = jtj.shape[-1]
    if criterion == "logdet":
        return np.linalg.slogdet(jtj)[1]
    if criterion == "min_eig":
        return np.log(np.maximum(np.linalg.eigvalsh(jtj)[:, 0], 1e-300))
    diag = np.einsum("bii->bi", np.linalg.inv(jtj))
    groups = [slice(0, 6), slice(6, None)] if p > 6 else [slice(0, p)]
    return -np.mean([np.log(diag[:, g].sum(axis=1)) for g in groups], axis=0)


class Scorer:
    """The scorers' interface (and its defaults: no waiting, nothing to commit).

    ``wait_steps`` (set by ``reset``): how many coasting intervals the planner may weigh
    against firing now (`after_coasting`); 0: none.
    """

    wait_steps = 0

    def __init__(self, settings: GreedySettings):
        self.settings = settings
        self.model: NominalModel | None = None

    def reset(self, env: SaferVectorEnv, model: NominalModel) -> None:
        """Start an episode in ``env`` (after its reset), predicting with ``model``."""
        self.model = model

    def score(self, env: SaferVectorEnv, after) -> tuple[np.ndarray, np.ndarray]:
        """Scores (higher is better) and predicted peak |w| (rad/s) (N, C) of firing each
        candidate now, ``after`` (N,) intervals being left after this one."""
        raise NotImplementedError

    def after_coasting(self, env: SaferVectorEnv, after) -> Iterator[tuple[np.ndarray, ...]]:
        """For w = 1..``wait_steps``: (possible (N,) bool, scores (N, C), peak |w| (N, C)
        over the coast and the firing) of firing each candidate after coasting w
        intervals; stops early when no env has w intervals left."""
        return iter(())

    def commit(self, env: SaferVectorEnv, rows: np.ndarray) -> None:
        """The commands (action-table rows (N,)) the planner fires this interval."""


class RegressorScorer(Scorer):
    """The information of the onboard LSE's regressor after the predicted data.

    The interval's gyro samples, noise-free, are predicted from the last measured rate with
    the nominal inertia and the moment about the nominal c.m. (`dynamics.propagate`; with
    the coast lookahead also the torque-free coast to the episode's end, sampled every
    ``coast_dt`` s), and folded into a copy of the onboard estimator's state
    (`EstimatorBatch.update`, with the moment the estimator uses: about the env's known
    c.m. in the inertia env, about the origin plus the net force in the full env); the
    coast rows, sampled sparsely, count ``coast_dt / gyro dt`` times each (coast moments
    and forces are zero, so the running sums are exact at any sampling). The score is
    ``criterion`` on A = D R^T R D + prior I, the information of the parameters normalized
    by their nominal norms (D, as in the observation), R the regressor's square-root
    information factor, the prior the energy residual of one sample at the rate limit,
    (noise SD x rate limit x |I_nominal|)^2 / prior_sd^2 (it keeps A invertible while Phi
    is rank-deficient). With ``per_jet_second`` a firing scores its gain over coasting per
    jet-second, and the planner does not wait.
    """

    def reset(self, env: SaferVectorEnv, model: NominalModel) -> None:
        super().reset(env, model)
        engine, settings = env.engine, self.settings
        if settings.per_jet_second:
            self.wait_steps = 0
        elif settings.wait_steps is None:
            self.wait_steps = 0 if env.config.estimate_com else 1
        else:
            self.wait_steps = int(settings.wait_steps)
        self._scale = engine.theta_scale[model.spec.free_idx]
        theta = engine.model.nominal.theta
        sigma = model.spec.noise_sd * engine.rate_limit * np.linalg.norm(theta[:6])
        self._prior = (sigma / settings.prior_sd) ** 2

    def score(self, env: SaferVectorEnv, after) -> tuple[np.ndarray, np.ndarray]:
        engine = env.engine
        w_measured = engine.rates_obs[:, 0].copy()  # the last gyro sample
        score, peak = self._candidate_scores(env, engine.estimator, w_measured, after)
        if self.settings.per_jet_second:
            c = self.model.rows.size
            jets = np.maximum(engine.table.requested_jets[self.model.rows], 1)[None, :]
            score = np.where(np.arange(c)[None, :] == 0, 0.0, (score - score[:, :1]) / jets)
        return score, peak

    def after_coasting(self, env: SaferVectorEnv, after) -> Iterator[tuple[np.ndarray, ...]]:
        # Coast w intervals (the nominal prediction's rows at the gyro rate), then score
        # every firing again.
        engine, config, model = env.engine, env.config, self.model
        n, k = env.num_envs, engine.samples_per_step
        waited = self._planning_estimator(n, model.dt, engine.estimator, 1)
        w, pre_peak = engine.rates_obs[:, 0].copy(), np.zeros(n)
        for wait in range(1, self.wait_steps + 1):
            possible = after - wait >= 0
            if not possible.any():
                return
            rates = propagate(
                w,
                np.broadcast_to(model.inertia, (n, 3, 3)),
                np.zeros((n, k, 3)),
                model.dt,
                config.n_substeps,
                np.broadcast_to(model.inertia_inv, (n, 3, 3)),
            )
            waited.update(rates, np.zeros((n, k, 3)), np.zeros((n, k, 3)))
            w = rates[:, -1].copy()
            pre_peak = np.maximum(pre_peak, np.linalg.norm(rates, axis=-1).max(axis=1))
            later, later_peak = self._candidate_scores(env, waited, w, after - wait)
            yield possible, later, np.maximum(later_peak, pre_peak[:, None])

    def _information_score(self, r_aug, extra=None, weight=1.0) -> np.ndarray:
        """``criterion`` on the normalized information of R factors ``r_aug`` (B, p+1, p+1)
        (plus ``weight`` x that of ``extra``) and the prior."""
        p = r_aug.shape[-1] - 1
        r = r_aug[:, :p, :p] * self._scale[None, None, :]
        jtj = np.einsum("bki,bkj->bij", r, r)
        if extra is not None:
            rc = extra[:, :p, :p] * self._scale[None, None, :]
            jtj += weight * np.einsum("bki,bkj->bij", rc, rc)
        jtj += self._prior * np.eye(p)[None]
        return criterion_values(self.settings.criterion, jtj)

    def _planning_estimator(self, batch, dt, source: EstimatorBatch, repeat: int, r_aug=True):
        """A planning estimator of ``batch`` bodies holding ``source``'s state, each of its
        bodies ``repeat`` times (its R factor and row count too with ``r_aug``)."""
        est = EstimatorBatch(self.model.spec, batch, dt, np.zeros((batch, 3)))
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
        engine, config, model = env.engine, env.config, self.model
        n, c = env.num_envs, model.rows.size
        b = n * c
        allowed = engine.jets_allowed()
        m_origin = engine.table.moment_origin[model.rows[None, :], allowed[:, None]]  # (N, C, 3)
        force = engine.table.force[model.rows[None, :], allowed[:, None]]
        m_dynamics = moment_about_com(m_origin, force, model.com)
        if model.spec.estimate_com:
            m_estimator = m_origin
        else:
            m_estimator = moment_about_com(m_origin, force, engine.com[:, None, :])
        k = engine.samples_per_step
        inertia = np.broadcast_to(model.inertia, (b, 3, 3))
        inertia_inv = np.broadcast_to(model.inertia_inv, (b, 3, 3))
        moments = np.repeat(m_dynamics.reshape(b, 1, 3), k, axis=1)
        rates = propagate(
            np.repeat(w_start, c, axis=0), inertia, moments, model.dt, config.n_substeps,
            inertia_inv,
        )  # fmt: skip
        est = self._planning_estimator(b, model.dt, source, c)
        est.update(
            rates,
            np.repeat(m_estimator.reshape(b, 1, 3), k, axis=1),
            np.repeat(force.reshape(b, 1, 3), k, axis=1),
        )
        peak = np.linalg.norm(rates, axis=-1).max(axis=1)
        extra = None
        if self.settings.lookahead == "coast":
            extra, peak = self._coast(env, est, rates[:, -1], after, peak)
        score = self._information_score(est.r_aug, extra, float(model.stride)).reshape(n, c)
        return score, peak.reshape(n, c)

    def _coast(self, env, est, w_end, after, peak) -> tuple[np.ndarray | None, np.ndarray]:
        """The R factor (B, p+1, p+1) of the predicted coast from rates ``w_end`` (B, 3) to
        the episode's end after ``after`` (N,) intervals (None if none is left), and the
        peak |w| (B,) over ``peak`` and the coast."""
        config, model = env.config, self.model
        c = model.rows.size
        b = w_end.shape[0]
        left_s = np.maximum(after, 0) * config.decision_interval
        n_coast = np.floor(left_s / self.settings.coast_dt + 1e-9).astype(np.int64)
        horizon = int(n_coast.max())
        if horizon <= 0:
            return None, peak
        coast_dt = model.coast_dt
        coast = propagate(
            w_end,
            np.broadcast_to(model.inertia, (b, 3, 3)),
            np.zeros((b, horizon, 3)),
            coast_dt,
            coast_substeps(coast_dt),
            np.broadcast_to(model.inertia_inv, (b, 3, 3)),
        )
        window = np.arange(horizon)[None, :] < np.repeat(n_coast, c)[:, None]
        tail = self._planning_estimator(b, coast_dt, est, 1, r_aug=False)
        zeros = np.zeros((b, horizon, 3))
        tail.update(coast, zeros, zeros, in_window=window)
        speed = np.where(window, np.linalg.norm(coast, axis=-1), 0.0)
        return tail.r_aug, np.maximum(peak, speed.max(axis=1))


class FisherScorer(Scorer):
    """The Fisher information of the rates, on a nominal twin of every body.

    The twin is the nominal plant, from rest, under the commands the planner fired,
    integrated with its sensitivities (`information.passes.sensitivity_rollout`), so that its
    information F (J^T J) of the data so far is what the nominal plant would have given. A
    candidate adds its interval's samples and, with the coast lookahead, the coast to the
    episode's end sampled every ``coast_dt`` s (each sample standing for coast_dt / dt).
    The score is ``criterion`` on A = D F D / s^2 + I / prior_sd^2, the information of the
    parameters relative to their nominal norms (D) with the gyro's noise s: for "trace",
    minus the mean over groups of log trace A^-1, whose square root is the relative
    Cramér–Rao bound.
    """

    def reset(self, env: SaferVectorEnv, model: NominalModel) -> None:
        super().reset(env, model)
        n, p = env.num_envs, model.spec.n_params
        self._twin_w = np.zeros((n, 3))
        self._twin_momentum = np.zeros((n, 3, p))
        self._twin_info = np.zeros((n, p, p))

    def score(self, env: SaferVectorEnv, after) -> tuple[np.ndarray, np.ndarray]:
        from massprops_env.core.information.passes import sensitivity_rollout

        engine, config, model = env.engine, env.config, self.model
        n, c = env.num_envs, model.rows.size
        b = n * c
        k = engine.samples_per_step
        n_com = 3 if model.spec.estimate_com else 0
        allowed = engine.jets_allowed()
        m_origin = engine.table.moment_origin[model.rows[None, :], allowed[:, None]]
        force = engine.table.force[model.rows[None, :], allowed[:, None]]
        moment = moment_about_com(m_origin, force, model.com)  # about the nominal c.m.
        inertia = np.ascontiguousarray(np.broadcast_to(model.inertia, (b, 3, 3)))
        inertia_inv = np.ascontiguousarray(np.broadcast_to(model.inertia_inv, (b, 3, 3)))
        w = np.repeat(self._twin_w, c, axis=0)
        momentum = np.repeat(self._twin_momentum, c, axis=0)
        jtj = np.repeat(self._twin_info, c, axis=0)
        state, body = VariationalState(w, momentum), RigidBody(inertia, inertia_inv)
        peak = sensitivity_rollout(
            state, body,
            np.repeat(moment.reshape(b, 1, 3), k, axis=1),
            np.repeat(force.reshape(b, 1, 3), k, axis=1),
            Integration(model.dt, config.n_substeps), n_com, 1.0, jtj,
        )  # fmt: skip
        horizon = int(
            np.floor(max(int(np.max(after)), 0) * config.decision_interval / self.settings.coast_dt)
        )
        if self.settings.lookahead == "coast" and horizon > 0:
            zeros = np.zeros((b, horizon, 3))
            coast = Integration(model.coast_dt, coast_substeps(model.coast_dt))
            coast_peak = sensitivity_rollout(
                state, body, zeros, zeros, coast, n_com, float(model.stride), jtj
            )
            peak = np.maximum(peak, coast_peak)
        scale = engine.theta_scale
        relative = jtj * scale[None, :, None] * scale[None, None, :] / model.spec.noise_sd**2
        relative += np.eye(scale.size)[None] / self.settings.prior_sd**2
        score = criterion_values(self.settings.criterion, relative)
        return score.reshape(n, c), peak.reshape(n, c)

    def commit(self, env: SaferVectorEnv, rows: np.ndarray) -> None:
        """Move the twins over the interval about to be fired."""
        from massprops_env.core.information.passes import sensitivity_rollout

        engine, model = env.engine, self.model
        allowed = engine.jets_allowed()
        force = engine.table.force[rows, allowed]
        moment = moment_about_com(engine.table.moment_origin[rows, allowed], force, model.com)
        n, k = env.num_envs, engine.samples_per_step
        sensitivity_rollout(
            VariationalState(self._twin_w, self._twin_momentum),
            RigidBody(
                np.ascontiguousarray(np.broadcast_to(model.inertia, (n, 3, 3))),
                np.ascontiguousarray(np.broadcast_to(model.inertia_inv, (n, 3, 3))),
            ),
            np.repeat(moment[:, None], k, axis=1),
            np.repeat(force[:, None], k, axis=1),
            Integration(model.dt, env.config.n_substeps),
            3 if model.spec.estimate_com else 0,
            1.0,
            self._twin_info,
        )


class PosteriorScorer(Scorer):
    """The posterior bound under calibration priors, on nominal twins of the bodies.

    The scorer keeps a twin of every body (`core.engine.planning`): the nominal plant, from
    rest, under the commands the planner fired, carrying the running posterior the env's
    step keeps (so its bound is what the data so far would bound on the nominal plant,
    under the priors). A candidate adds its interval's samples and, with the coast
    lookahead, the coast to the episode's end sampled every ``coast_dt`` s (each sample
    standing for coast_dt / dt). The score is minus the mean over posterior_I and
    posterior_shape (and posterior_R in the full env) of their log10: the "posterior"
    reward's figure. ``prior_sd`` is the relative SD of a weak prior on the mass
    properties that keeps the bound finite before the data determine them. The priors are
    ``priors`` (an error preset's name), else the world's own error bounds, else
    `agents.openloop.POSTERIOR_FALLBACK_PRIORS` in a world without errors.
    """

    def reset(self, env: SaferVectorEnv, model: NominalModel) -> None:
        from massprops_env.core.engine.planning import make_twins

        super().reset(env, model)
        config = env.config
        preset = planning_priors(config, self.settings.priors)
        if preset is not None:
            config = dataclasses.replace(config, priors=preset)
        priors = config.calibration_priors()
        if priors is None:
            raise ValueError(
                f"priors={self.settings.priors!r}: the posterior planner needs some nonzero prior"
            )
        engine = env.engine
        self._twin_model, self._twins = make_twins(
            engine.params, engine.table, priors, self.settings.prior_sd, env.num_envs
        )
        self._figure_columns = [0, 1, 2] if model.spec.estimate_com else [0, 1]

    def score(self, env: SaferVectorEnv, after) -> tuple[np.ndarray, np.ndarray]:
        from massprops_env.core.engine.planning import advance_twins, repeat_twins, twin_figures

        engine, config, twin_model, model = env.engine, env.config, self._twin_model, self.model
        n, c = env.num_envs, model.rows.size
        k = engine.samples_per_step
        sets = twin_model.slot_set[model.rows[None, :], engine.jets_allowed()[:, None]].ravel()
        copies = repeat_twins(self._twins, c)
        peak = advance_twins(
            copies, twin_model, sets, np.full(n * c, k), model.dt, config.n_substeps
        )
        if self.settings.lookahead == "coast":
            left_s = np.maximum(after, 0) * config.decision_interval
            n_coast = np.floor(left_s / self.settings.coast_dt + 1e-9).astype(np.int64)
            if n_coast.max() > 0:
                coast_peak = advance_twins(
                    copies, twin_model, np.full(n * c, -1), np.repeat(n_coast, c),
                    model.coast_dt, coast_substeps(model.coast_dt), weight=float(model.stride),
                )  # fmt: skip
                peak = np.maximum(peak, coast_peak)
        figures = twin_figures(copies, twin_model)[:, self._figure_columns]
        score = -np.log10(np.maximum(figures, 1e-300)).mean(axis=1)
        return score.reshape(n, c), peak.reshape(n, c)

    def commit(self, env: SaferVectorEnv, rows: np.ndarray) -> None:
        """Move the twins over the interval about to be fired."""
        from massprops_env.core.engine.planning import advance_twins

        engine = env.engine
        fired = self._twin_model.slot_set[rows, engine.jets_allowed()]
        n, k = env.num_envs, engine.samples_per_step
        advance_twins(
            self._twins, self._twin_model, fired, np.full(n, k), self.model.dt,
            env.config.n_substeps,
        )  # fmt: skip


SCORERS: dict[str, type[Scorer]] = {
    "lse": RegressorScorer,
    "crlb": FisherScorer,
    "posterior": PosteriorScorer,
}
"""The greedy planner's scorers by their objective (`massprops_env.core.engine.objective`)."""
