"""B SAFER episodes stepped together: the engine under the single env and the vector env.

A decision interval of one body is one pass of the compiled `_step_body`: the jet-select and
budget lookup, RK4 over each gyro sample with the jets held (`dynamics.rk4_rates`), the
gyro, the estimator's rows built (`estimator.interval_rows`), folded in one block
(`estimator.householder_fold`) and solved (`estimator.solve_body`), the reward and the
observation. The single env is this engine with B = 1 and the vector env the same engine
with B = N, so their numbers cannot drift apart. The engine takes its numbers from
`EpisodeParams` (SI units), not from the Gymnasium layer's `EnvConfig`, which converts to it
with ``EnvConfig.episode_params()``.

Reward (see the env's docstring): with c = log10 cond(Phi) capped at ``log10_cond_cap`` and
e = log10 eps clipped to [floor, cap] (both at their caps while Phi is rank-deficient),

    r_t = cond_weight (c_{t-1} - c_t) + error_weight (e_{t-1} - e_t)
          - propellant_cost * jet-seconds_t - rate_limit_penalty * [rate limit exceeded],

so an episode's return is cond_weight (c_0 - c_T) + error_weight (e_0 - e_T) minus the costs.
With the "information" reward, e is log10 of the Cramér–Rao bound of the data so far
(`information.relative_bounds` of the Fisher information, which the step accumulates sample by
sample from the sensitivities of `dynamics.rk4_sensitivity_sample`) and the cond term is left
out: the return is error_weight (e_0 - e_T) minus the costs.

The kernel's state
------------------
The compiled step takes its state as a handful of named groups (`typing.NamedTuple` of
arrays or scalars, which numba compiles as structs), each defined once below and built once
by `EpisodeBatch`:

- `StepConsts`: the typed constants of the episodes (floats, ints and real booleans), with
  the estimator's `estimator.RowSettings` and `estimator.SolveSettings`, the `RewardConsts`
  and the `ErrorFlags` of the true plant inside;
- `StepTables`: what every body shares: the action table (moment, force and jets by action
  and budget), the estimator's `estimator.RowLayout` and reduction, the parameter scales;
- `BodyState`: each body's true plant (inertia, c.m., the episode's gyro noise) and its
  motion and score so far;
- `estimator.EstimatorState`: each body's running regressor sums and square-root
  information factor;
- `Estimates`: each body's solved estimate, its SDs, cond(Phi) and errors;
- `InformationState`: each body's sensitivities, Fisher information and bounds (empty
  arrays unless the information is tracked);
- `TruthState`: each body's true jets, gyro matrix and disturbance torque (the errors the
  estimators are not told; empty or identity unless on);
- `RecordState`: each body's whole episode of gyro samples and commands (empty unless kept);
- `StepOutputs`: what a step returns: reward, end flags, jets fired, observation, and the
  interval's gyro samples.

Every per-body array has the bodies on its leading axis. The parallel kernel hands chunks of
bodies to a compiled function that steps them one by one (`_step_chunk`): arrays are indexed
in place, never sliced into per-body views in the hot loops, and the step's helpers are
inlined, so no array changes hands (and no reference count is touched) per gyro sample.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numba import get_num_threads, njit, prange
from numba.core import types
from numba.experimental import structref

from massprops_env.core.engine.reward import RewardParams, check
from massprops_env.core.engine.shield import COAST_ROW, PlantEnvelope, RateShield
from massprops_env.core.estimation.lse import (
    COND_CAP,
    EstimatorBatch,
    EstimatorSpec,
    RowLayout,
    RowSettings,
    SolveSettings,
    _reduction_matrix,
    householder_fold,
    interval_rows,
    row_layout,
    solve_body,
)
from massprops_env.core.information.bounds import (
    POSTERIOR_FIGURES,
    GyroData,
    add_gram,
    integrate_with_sensitivities,
    relative_bounds,
)
from massprops_env.core.information.running_posterior import (
    BodyPosterior,
    PosteriorWork,
    PriorSettings,
    ResponseUnits,
    UnitTables,
    interval_posterior,
    new_posterior_work,
    open_units,
    posterior_figures,
    response_units,
    restart_posterior,
    unit_factors,
    unit_ranks,
)
from massprops_env.core.physics.dynamics import (
    Held,
    Integration,
    matrix_entries,
    rk4_rates,
    rk4_sensitivity_samples,
)
from massprops_env.core.physics.gyro import gyro_noise
from massprops_env.core.physics.jet_select import ACTION_MODES, AXES, build_action_table
from massprops_env.core.physics.params import MassProperties, inertia_to_theta
from massprops_env.core.physics.safer import MAX_JETS_PER_CYCLE, ROTATION_AXES, SaferModel
from massprops_env.core.world.calibration import Priors, jet_geometry
from massprops_env.core.world.errors import (
    EpisodeErrors,
    ErrorSources,
    draw_errors,
    quantize,
    true_jet_vectors,
)
from massprops_env.core.world.plants import PLANT_CHOICES, PlantDistribution
from massprops_env.core.world.population import CrewPopulation

_WHOLE = 1e-9


@dataclass(frozen=True, eq=False)
class EpisodeParams:
    """Everything the engine needs to run SAFER episodes, in SI units.

    Attributes:
        model: jets, gyro and the nominal plant.
        estimator: what the onboard estimator estimates and how (its ``noise_sd`` is the one
            the bias compensation assumes).
        plants: the distribution each randomized episode's plant is drawn from.
        plant: "randomized" (drawn from ``plants`` each episode), "nominal"
            (``model.nominal``), "population" (drawn from ``population``) or "list" (one of
            ``plant_list``, drawn uniformly).
        population: the crew population a "population" episode's plant is drawn from (and
            that a reset may ask for); None: none.
        plant_list: the plants of "list" (empty otherwise).
        rate_shield: mask, before every interval, the commands that could take any plant of
            the configured ones (``plant``'s) past ``rate_limit`` (`shield.RateShield`); a
            masked command is flown as a coast.
        action_mode: "discrete" or "multidiscrete" (see `jet_select`).
        decision_interval: time one action is held, s (a whole number of gyro samples).
        duration: episode length, s (a whole number of decision intervals).
        jet_budget: propellant, jet-seconds.
        rate_limit: body-rate limit on |w|, rad/s.
        n_substeps: RK4 steps per gyro sample.
        observe_estimator: the observation carries the estimator's state.
        information: track the Fisher information of the data so far on the true plant, and
            its Cramér–Rao bounds (required by the "information" reward).
        priors: the flight computer's priors on the calibration (`calibration.Priors`), or
            None. With the information tracked and some prior nonzero, the step also follows
            the posterior (Van Trees) bounds of the data so far (`running_posterior`;
            required by the "posterior" reward).
        record: keep every gyro sample and command of the episode (`EpisodeBatch.recording`).
        reward: the reward's weights and caps.
        errors: the true plant's jet, gyro and environment errors, drawn per episode (none
            by default: the idealised world of the paper).
        samples_per_step: gyro samples per decision interval (derived).
        max_steps: decision intervals per episode (derived).
    """

    model: SaferModel
    estimator: EstimatorSpec
    plants: PlantDistribution
    plant: str = "randomized"
    population: CrewPopulation | None = None
    plant_list: tuple[MassProperties, ...] = ()
    rate_shield: bool = False
    action_mode: str = "discrete"
    decision_interval: float = 1.0
    duration: float = 60.0
    jet_budget: float = 30.0
    rate_limit: float = math.radians(60.0)
    n_substeps: int = 1
    observe_estimator: bool = False
    information: bool = False
    priors: Priors | None = None
    record: bool = False
    reward: RewardParams = field(default_factory=RewardParams)
    errors: ErrorSources = field(default_factory=ErrorSources)
    samples_per_step: int = field(init=False)
    max_steps: int = field(init=False)

    def __post_init__(self) -> None:
        choices = (*PLANT_CHOICES, "list")
        check(self.plant in choices, "plant", self.plant, f"must be one of {choices}")
        check(
            self.population is None or isinstance(self.population, CrewPopulation),
            "population",
            self.population,
            "must be a CrewPopulation or None",
        )
        check(
            self.plant != "population" or self.population is not None,
            "population",
            self.population,
            'must be given for plant="population"',
        )
        object.__setattr__(self, "plant_list", tuple(self.plant_list))
        check(
            all(isinstance(p, MassProperties) for p in self.plant_list),
            "plant_list",
            self.plant_list,
            "must hold MassProperties only",
        )
        check(
            (self.plant == "list") == bool(self.plant_list),
            "plant_list",
            f"{len(self.plant_list)} plants",
            'must hold at least one plant for plant="list", and none otherwise',
        )
        check(
            isinstance(self.rate_shield, bool),
            "rate_shield",
            self.rate_shield,
            "must be true or false",
        )
        check(
            self.action_mode in ACTION_MODES,
            "action_mode",
            self.action_mode,
            f"must be one of {ACTION_MODES}",
        )
        for name in ("decision_interval", "duration", "rate_limit"):
            value = getattr(self, name)
            check(math.isfinite(value) and value > 0, name, value, "must be positive")
        check(self.jet_budget >= 0, "jet_budget", self.jet_budget, "must be non-negative")
        check(self.n_substeps >= 1, "n_substeps", self.n_substeps, "must be at least 1")
        samples = self.decision_interval / self.model.gyro.dt
        check(
            abs(samples - round(samples)) < _WHOLE and round(samples) >= 1,
            "decision_interval",
            self.decision_interval,
            "must be a whole number of gyro samples",
        )
        steps = self.duration / self.decision_interval
        check(
            abs(steps - round(steps)) < _WHOLE and round(steps) >= 1,
            "duration",
            self.duration,
            "must be a whole number of decision intervals",
        )
        check(
            self.information or self.reward.mode not in ("information", "posterior"),
            "information",
            self.information,
            f'must be true for the "{self.reward.mode}" reward',
        )
        check(
            self.priors is None or isinstance(self.priors, Priors),
            "priors",
            self.priors,
            "must be a calibration.Priors or None",
        )
        check(
            self.posterior or self.reward.mode != "posterior",
            "priors",
            self.priors,
            'the "posterior" reward needs priors on the calibration (some nonzero SD)',
        )
        object.__setattr__(self, "samples_per_step", round(samples))
        object.__setattr__(self, "max_steps", round(steps))

    @property
    def posterior(self) -> bool:
        """The posterior bounds are followed: the information is tracked and some prior is
        nonzero."""
        return self.information and self.priors is not None and self.priors.any


RAD_TO_DEG = 180.0 / math.pi
OBS_RATE_BOUND = 2.0
"""Rates are observed as w / rate limit, clipped to +-2."""
OBS_ESTIMATE_BOUND = 5.0
"""Normalized estimates and SDs are clipped to +-5."""


# ----------------------------------------------------------------------------------------------
# The kernel's state groups (see the module docstring)
# ----------------------------------------------------------------------------------------------


class StepConsts(NamedTuple):
    """The typed constants of one set of episodes (one flat struct: numba's parallel loops
    take no nested tuples).

    Attributes:
        dt: gyro sample interval, s.
        n_substeps: RK4 steps per gyro sample.
        interval: decision interval, s.
        jet_budget: propellant, jet-seconds.
        rate_limit: limit on |w|, rad/s.
        max_steps: decision intervals per episode.
        gyro_sd: the gyro's noise SD, rad/s (the bounds' noise).
        observe_estimator: the observation carries the estimator's state.
        information: the Fisher information is tracked.
        estimate_com: the estimator estimates the c.m. (the full model): eps and the bounds
            are then the mean over the inertia and c.m. groups.
        compensate: the estimator compensates the gyro noise's bias.
        noise_var: the noise variance the compensation assumes, rad^2/s^2.
        rank_tol, trust_threshold: the estimator's (`EstimatorSpec`).
        reward_information: the reward is on the Cramér–Rao bound ("information" mode).
        posterior: the posterior bounds are followed (`EpisodeParams.posterior`).
        reward_posterior: the reward is on the posterior bound ("posterior" mode).
        prior_gyro_scale, prior_gyro_misalignment, prior_bias, prior_torque: the priors' SDs
            of D's diagonal and off-diagonal entries, the gyro bias (rad/s) and the torque
            (N m) (`calibration.Priors`; 0 when off).
        prior_jet_free: free calibration parameters per fired jet (0-3).
        cond_weight, error_weight, propellant_cost, rate_limit_penalty: as in `RewardParams`.
        log_cond_cap: log10 cond(Phi) is capped here.
        log_error_floor, log_error_cap: log10 eps (and of the bound) is clipped to these.
        jet_errors: the true jets differ from the nominal table.
        gyro_axes: the gyro senses G w with G not the identity.
        quantization: the gyro rounds to multiples of this, rad/s (0: none).
        torque: a disturbance torque acts.
    """

    dt: float
    n_substeps: int
    interval: float
    jet_budget: float
    rate_limit: float
    max_steps: int
    gyro_sd: float
    observe_estimator: bool
    information: bool
    estimate_com: bool
    compensate: bool
    noise_var: float
    rank_tol: float
    trust_threshold: float
    reward_information: bool
    posterior: bool
    reward_posterior: bool
    prior_gyro_scale: float
    prior_gyro_misalignment: float
    prior_bias: float
    prior_torque: float
    prior_jet_free: int
    cond_weight: float
    error_weight: float
    propellant_cost: float
    rate_limit_penalty: float
    log_cond_cap: float
    log_error_floor: float
    log_error_cap: float
    jet_errors: bool
    gyro_axes: bool
    quantization: float
    torque: bool


class StepTables(NamedTuple):
    """What every body shares.

    Attributes:
        moment_origin: the nominal jets' moment about the body origin by [action row, jets
            allowed], N m (A, 5, 3).
        force: their net force, N (A, 5, 3).
        n_jets: jets fired by [action row, jets allowed] (A, 5).
        requested: jets each action asks for (A,).
        free_idx, known_idx, chi_exponents, chi_coefficients: the estimator's row layout
            (`estimator.RowLayout`).
        reduction: the estimator's map z -> z' (p+1, P+1) (known parameters to the right).
        theta_scale: each parameter's nominal group norm (P,), for the observation and the
            bounds' conditioning.
        info_group: 0 for an inertia entry, 1 for a c.m. coordinate (P,).
        slot_set: the jet set each [action row, jets allowed] fires, -1 for coast (A, 5), and
        set_units: the posterior's response units each jet set activates (S, U)
            (`running_posterior.ResponseUnits`; both empty unless the posterior is followed).
        unit_jet_count: the jets of each response unit (U,), and
        unit_rank: the unknowns each needs (`running_posterior.UnitTables`).
    """

    moment_origin: np.ndarray
    force: np.ndarray
    n_jets: np.ndarray
    requested: np.ndarray
    free_idx: np.ndarray
    known_idx: np.ndarray
    chi_exponents: np.ndarray
    chi_coefficients: np.ndarray
    reduction: np.ndarray
    theta_scale: np.ndarray
    info_group: np.ndarray
    slot_set: np.ndarray
    set_units: np.ndarray
    unit_jet_count: np.ndarray
    unit_rank: np.ndarray


class BodyState(NamedTuple):
    """Each body's true plant and its motion and score so far (leading axis B).

    Attributes:
        inertia, inertia_inv: the true inertia about the c.m. and its inverse, kg m^2
            (B, 3, 3).
        com: the true c.m., m (B, 3).
        theta_true: the true parameters (B, P).
        noise: the episode's gyro noise plus bias by [step, sample], rad/s (B, S, K, 3).
        w: the true rates, rad/s (B, 3).
        steps: decision intervals taken (B,).
        jet_seconds: propellant used (B,).
        peak_rate: the episode's largest |w|, rad/s (B,).
        score: [log10 cond, log10 eps, log10 bound] as rewarded, after the last step (B, 3).
        rates_obs: [last gyro sample, mean gyro sample] of the last interval, rad/s (B, 2, 3).
    """

    inertia: np.ndarray
    inertia_inv: np.ndarray
    com: np.ndarray
    theta_true: np.ndarray
    noise: np.ndarray
    w: np.ndarray
    steps: np.ndarray
    jet_seconds: np.ndarray
    peak_rate: np.ndarray
    score: np.ndarray
    rates_obs: np.ndarray


class Estimates(NamedTuple):
    """Each body's solved estimate (leading axis B): theta and its SDs (B, P) (kg m^2, m),
    Phi's singular values (B, p), cond(Phi) (B,), [information retained, compensated used]
    (B, 2), and eps [inertia, c.m.] percent (B, 2)."""

    theta: np.ndarray
    sd: np.ndarray
    sv: np.ndarray
    cond: np.ndarray
    status: np.ndarray
    eps: np.ndarray


class InformationState(NamedTuple):
    """Each body's information of the data so far (q = P if tracked, else 0): the
    sensitivity integrator's state I S (B, 3, n), S = dw/dtheta (B, 3, q), J^T J (B, q, q)
    and the bounds [crlb_I, crlb_R] percent (B, 2).

    With the posterior followed (`EpisodeParams.posterior`; else every array below is
    empty), the integrator carries n = q + 6 columns: the parameters', then the interval's
    unit response Y and the rates' transition Phi (`running_posterior`), and per body the
    running posterior (`running_posterior.BodyPosterior`, L slots = the torque's and one per
    response unit, Q = q + 3 L, U units, S jet sets):

    - posterior_gram (B, Q, Q), posterior_rate_cross (B, 9, Q), posterior_sens_sum (B, 3, Q),
      posterior_rate_gram (B, 3, 3), posterior_rate_sum (B, 3), posterior_count (B,): the
      running sums of the columns psi (`information.InformationSums`);
    - slot_state (B, L, 3, 3), slot_unit (B, L), unit_slot (B, U), n_slots (B,): each slot's
      response now, its unit (-1: the torque), each unit's slot (-1: not fired yet), the
      slots in use;
    - unit_factor (B, U, 3, 3): each unit's W (`running_posterior.unit_factors`, at the
      true c.m.), set by the reset; set_fired (B, S): the jet sets fired so far; set_moment,
      set_force (B, S, 3): each jet set's true moment about the true c.m. (N m) and force
      (N), set by the reset;
    - posterior (B, 4): `information.POSTERIOR_FIGURES`, percent (inf while singular) and
      posterior_rank (B,): J_B's rank in the calibrated model's parameters.
    """

    sens_momentum: np.ndarray
    sens: np.ndarray
    fisher: np.ndarray
    crlb: np.ndarray
    posterior_gram: np.ndarray
    posterior_rate_cross: np.ndarray
    posterior_sens_sum: np.ndarray
    posterior_rate_gram: np.ndarray
    posterior_rate_sum: np.ndarray
    posterior_count: np.ndarray
    slot_state: np.ndarray
    slot_unit: np.ndarray
    unit_slot: np.ndarray
    n_slots: np.ndarray
    unit_factor: np.ndarray
    set_fired: np.ndarray
    set_moment: np.ndarray
    set_force: np.ndarray
    posterior: np.ndarray
    posterior_rank: np.ndarray


class TruthState(NamedTuple):
    """Each body's true-plant errors: its jets' table (moment about the origin, force) by
    [action row, jets allowed] (B, A or 0, 5, 3), the gyro matrix G (B, 3, 3) and the
    disturbance torque about the c.m., N m (B, 3)."""

    true_moment: np.ndarray
    true_force: np.ndarray
    gyro_matrix: np.ndarray
    torque: np.ndarray


class RecordState(NamedTuple):
    """Each body's episode (S = steps if kept, else 0): gyro samples (B, S, K, 3) rad/s, the
    nominal commands [moment about the origin, force] (B, S, 2, 3) and the true jets' (B, S,
    2, 3) by step."""

    samples: np.ndarray
    commands: np.ndarray
    true_commands: np.ndarray


class StepOutputs(NamedTuple):
    """What a step writes: reward (B,), [terminated, truncated, refused, jet-select dropped]
    (B, 4) bool, jets fired (B,), observation (B, n_obs) float32 and the interval's gyro
    samples (B, K, 3) rad/s."""

    reward: np.ndarray
    flags: np.ndarray
    fired: np.ndarray
    obs: np.ndarray
    samples: np.ndarray


class StepWork(NamedTuple):
    """What `_step_chunk` builds once for its bodies: the estimator's settings and layout
    (from `StepConsts` and `StepTables`) and the interval's buffers: the estimator's commands
    held over each sample (K, 3), its window (K,) (all rows enter), an empty full-row output
    (0, P+1), the rows' block (p+1, K), and the rates (K, 3) and sensitivity rows (n, 3K) of
    the tracked information; the posterior's `running_posterior.PriorSettings`,
    `running_posterior.UnitTables` and `running_posterior.PosteriorWork` (empty when off)."""

    rows: RowSettings
    solve: SolveSettings
    layout: RowLayout
    moments: np.ndarray
    forces: np.ndarray
    window: np.ndarray
    no_rows: np.ndarray
    block: np.ndarray
    rates: np.ndarray
    rows_block: np.ndarray
    prior: PriorSettings
    units: UnitTables
    posterior: PosteriorWork


@structref.register
class EngineStateType(types.StructRef):
    """numba's type of `EngineState`."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class EngineState(structref.StructRefProxy):
    """All of a batch's groups in one compiled struct: the kernels take it as one argument,
    so that a call from Python unboxes one pointer instead of every group's arrays (about
    15 us a call with the groups passed one by one). The arrays are the groups' own: the
    Python side reads and writes them through the groups."""

    def __new__(cls, consts, tables, body, estimator, estimates, information, truth, record, out):
        return structref.StructRefProxy.__new__(
            cls, consts, tables, body, estimator, estimates, information, truth, record, out
        )


structref.define_proxy(
    EngineState,
    EngineStateType,
    ["consts", "tables", "body", "estimator", "estimates", "information", "truth", "record", "out"],
)


# ----------------------------------------------------------------------------------------------
# The compiled step
# ----------------------------------------------------------------------------------------------


@njit(cache=True, inline="always")
def jets_allowed(budget, jet_seconds, interval):
    """Jets the remaining propellant allows for one interval, 0-4 (the one definition the
    kernel and the action masks share)."""
    left = max(budget - jet_seconds, 0.0)
    return min(int(np.floor(left / interval + 1e-9)), MAX_JETS_PER_CYCLE)


INFO_SCALARS = (
    ("eps_I", float, "always"),
    ("cond", float, "always"),
    ("rank_deficient", bool, "always"),
    ("jet_seconds_used", float, "always"),
    ("jets_fired", int, "always"),
    ("firing_refused", bool, "always"),
    ("jet_select_dropped", bool, "always"),
    ("peak_rate_deg_s", float, "always"),
    ("rate_limit_exceeded", bool, "always"),
    ("eps_R", float, "com"),
    ("compensated", bool, "compensate"),
    ("information_retained", float, "compensate"),
    ("crlb_I", float, "information"),
    ("crlb_R", float, "information_com"),
    ("_jets_allowed", int, "never"),
)
"""The info's scalar entries, in the order `_info_scalars` writes them: (key, Python type,
when present: always, in the full env, with the bias compensation, with the information
tracked, or never (the budget's jets allowed, for the action mask))."""
_ALLOWED = len(INFO_SCALARS) - 1


@njit(cache=True)
def _info_scalars(state, index, out):
    """`INFO_SCALARS` of the bodies ``index`` (n,) into ``out`` (n, len(INFO_SCALARS)), as
    floats (booleans 0/1): one compiled call instead of a numpy scalar per entry."""
    consts, body, estimates = state.consts, state.body, state.estimates
    flags, fired, crlb = state.out.flags, state.out.fired, state.information.crlb
    sv = estimates.sv
    last = sv.shape[1] - 1
    for i in range(index.shape[0]):
        b = index[i]
        row = out[i]
        row[0] = estimates.eps[b, 0]
        row[1] = estimates.cond[b]
        row[2] = 1.0 if sv[b, last] <= consts.rank_tol * sv[b, 0] else 0.0
        row[3] = body.jet_seconds[b]
        row[4] = fired[b]
        row[5] = 1.0 if flags[b, 2] else 0.0
        row[6] = 1.0 if flags[b, 3] else 0.0
        row[7] = body.peak_rate[b] * RAD_TO_DEG
        row[8] = 1.0 if flags[b, 0] else 0.0
        row[9] = estimates.eps[b, 1]
        row[10] = 1.0 if estimates.status[b, 1] > 0.5 else 0.0
        row[11] = estimates.status[b, 0]
        row[12] = crlb[b, 0]
        row[13] = crlb[b, 1]
        row[14] = jets_allowed(consts.jet_budget, body.jet_seconds[b], consts.interval)


@njit(cache=True)
def _jets_allowed_of(state, index):
    """`jets_allowed` of ``state``'s bodies ``index`` (n,)."""
    consts, jet_seconds = state.consts, state.body.jet_seconds
    out = np.empty(index.shape[0], dtype=np.int64)
    for i in range(index.shape[0]):
        out[i] = jets_allowed(consts.jet_budget, jet_seconds[index[i]], consts.interval)
    return out


@njit(cache=True, inline="always")
def _observe_body(b, consts, tables, body, estimates, obs):
    """Body ``b``'s observation (see `observation_names`) into ``obs`` (n_obs,)."""
    rate_limit = consts.rate_limit
    rates_obs = body.rates_obs
    k = 0
    for which in range(2):
        for c in range(3):
            v = rates_obs[b, which, c] / rate_limit
            obs[k] = min(max(v, -OBS_RATE_BOUND), OBS_RATE_BOUND)
            k += 1
    obs[6] = body.steps[b] / consts.max_steps
    budget = consts.jet_budget
    obs[7] = min(max(1.0 - body.jet_seconds[b] / budget, 0.0), 1.0) if budget > 0 else 0.0
    if consts.observe_estimator:
        cap = consts.log_cond_cap
        obs[8] = min(np.log10(estimates.cond[b]), cap) / cap
        n = estimates.theta.shape[1]
        scale = tables.theta_scale
        for i in range(n):
            v = estimates.theta[b, i] / scale[i]
            obs[9 + i] = min(max(v, -OBS_ESTIMATE_BOUND), OBS_ESTIMATE_BOUND)
            obs[9 + n + i] = min(estimates.sd[b, i] / scale[i], OBS_ESTIMATE_BOUND)


@njit(cache=True, inline="always")
def _clipped_log_mean(consts, first, second):
    """Mean over the estimated groups of log10 value clipped to [error floor, error cap]."""
    lo, hi = consts.log_error_floor, consts.log_error_cap
    acc = min(max(np.log10(max(first, 1e-300)), lo), hi)
    if consts.estimate_com:
        acc += min(max(np.log10(max(second, 1e-300)), lo), hi)
        return acc / 2
    return acc / 1


@njit(cache=True, inline="always")
def _score_body(b, consts, estimates, score):
    """[capped log10 cond, clipped log10 eps] of body ``b`` into score[b, :2]."""
    sv = estimates.sv
    if sv[b, sv.shape[1] - 1] <= consts.rank_tol * sv[b, 0]:
        score[b, 0] = consts.log_cond_cap
        score[b, 1] = consts.log_error_cap
        return
    score[b, 0] = min(np.log10(estimates.cond[b]), consts.log_cond_cap)
    score[b, 1] = _clipped_log_mean(consts, estimates.eps[b, 0], estimates.eps[b, 1])


@njit(cache=True, inline="always")
def _moment_about(m_origin, force, com):
    """M_origin - R x F: the moment about the c.m. R of jets with these (N m, N, m), each a
    3-tuple."""
    return (
        m_origin[0] - (com[1] * force[2] - com[2] * force[1]),
        m_origin[1] - (com[2] * force[0] - com[0] * force[2]),
        m_origin[2] - (com[0] * force[1] - com[1] * force[0]),
    )


@njit(cache=True, inline="always")
def _triple(array, i, j):
    """array[i, j, :3] as a tuple (no view)."""
    return array[i, j, 0], array[i, j, 1], array[i, j, 2]


@njit(cache=True, inline="always")
def _step_body(
    b, row, consts, tables, body, estimator, estimates, information, truth, record, out, work
):
    """One decision interval of body ``b`` under action row ``row`` (see the groups' and the
    module's docstrings; ``work`` is the chunk's `StepWork`).

    The true plant's errors (flags in ``consts``): its jets' table drives the dynamics while
    the estimator gets the nominal commands (the record's ``true_commands`` receive the true
    ones), the constant disturbance torque joins the jets' moment about the c.m., and the
    gyro senses G w, rounded to ``consts.quantization``.
    """
    block, rates, rows_block = work.block, work.rates, work.rows_block
    estimate_com = consts.estimate_com
    interval = consts.interval
    # Jet selection under the budget: what the action asks for, as far as propellant allows.
    allowed = jets_allowed(consts.jet_budget, body.jet_seconds[b], interval)
    fired = tables.n_jets[row, allowed]
    m_origin = _triple(tables.moment_origin, row, allowed)
    force = _triple(tables.force, row, allowed)
    m_true, f_true = m_origin, force
    if consts.jet_errors:
        m_true = (
            truth.true_moment[b, row, allowed, 0],
            truth.true_moment[b, row, allowed, 1],
            truth.true_moment[b, row, allowed, 2],
        )
        f_true = (
            truth.true_force[b, row, allowed, 0],
            truth.true_force[b, row, allowed, 1],
            truth.true_force[b, row, allowed, 2],
        )
    com = (body.com[b, 0], body.com[b, 1], body.com[b, 2])
    # Dynamics take the moment about the c.m., sum (r_i - R) x F_i = M_origin - R x F, of the
    # true jets plus any disturbance; the estimator the nominal moment its model needs (about
    # the c.m. if known, else about the origin).
    jets_cm = _moment_about(m_true, f_true, com)
    moment_est = m_origin if estimate_com else jets_cm
    if consts.jet_errors and not estimate_com:
        moment_est = _moment_about(m_origin, force, com)
    moment_cm = jets_cm
    if consts.torque:
        moment_cm = (
            jets_cm[0] + truth.torque[b, 0],
            jets_cm[1] + truth.torque[b, 1],
            jets_cm[2] + truth.torque[b, 2],
        )
    inertia, inertia_inv = body.inertia[b], body.inertia_inv[b]
    samples = body.noise.shape[2]
    step = body.steps[b]
    noise = body.noise[b, min(step, body.noise.shape[1] - 1)]  # this interval's (K, 3)
    interval_samples = out.samples[b]
    gyro_matrix = truth.gyro_matrix[b]
    dt, n_substeps = consts.dt, consts.n_substeps
    w0, w1, w2 = body.w[b, 0], body.w[b, 1], body.w[b, 2]
    peak = 0.0
    mean0, mean1, mean2 = 0.0, 0.0, 0.0
    tracked = consts.information
    if tracked:  # the interval's rates with their sensitivities, in one call
        moment_cm_array = np.empty(3)
        f_true_array = np.empty(3)
        for c in range(3):
            moment_cm_array[c] = moment_cm[c]
            f_true_array[c] = f_true[c]
        if consts.posterior:
            _posterior_interval(
                b,
                tables.slot_set[row, allowed],
                consts,
                tables,
                body,
                information,
                truth,
                moment_cm_array,
                f_true_array,
                work,
            )
        else:
            integrate_with_sensitivities(
                body.w[b],
                information.sens_momentum[b],
                inertia,
                inertia_inv,
                moment_cm_array,
                f_true_array,
                dt,
                n_substeps,
                3 if estimate_com else 0,
                rates,
                rows_block,
            )
            add_gram(rows_block, 3 * samples, information.fisher[b])
    quantization = consts.quantization
    gyro_axes = consts.gyro_axes
    inertia_t, inertia_inv_t = matrix_entries(inertia), matrix_entries(inertia_inv)
    # The interval's motion and gyro samples; the estimator then folds the whole interval.
    for k in range(samples):
        if tracked:
            w0, w1, w2 = rates[k, 0], rates[k, 1], rates[k, 2]
        else:
            w0, w1, w2 = rk4_rates(
                (w0, w1, w2), inertia_t, inertia_inv_t, moment_cm, dt, n_substeps
            )
        peak = max(peak, np.sqrt(w0**2 + w1**2 + w2**2))
        for c in range(3):
            if gyro_axes:
                sensed = gyro_matrix[c, 0] * w0 + gyro_matrix[c, 1] * w1
                value = sensed + gyro_matrix[c, 2] * w2 + noise[k, c]
            else:
                true_c = w0 if c == 0 else (w1 if c == 1 else w2)
                value = true_c + noise[k, c]
            if quantization > 0:
                value = quantization * np.floor(value / quantization + 0.5)
            interval_samples[k, c] = value
        mean0 += interval_samples[k, 0] / samples
        mean1 += interval_samples[k, 1] / samples
        mean2 += interval_samples[k, 2] / samples
    moments, forces = work.moments, work.forces
    for k in range(samples):
        for c in range(3):
            moments[k, c] = moment_est[c]
            forces[k, c] = force[c]
    interval_rows(
        interval_samples,
        moments,
        forces,
        work.window,
        work.rows,
        work.layout,
        estimator,
        b,
        work.no_rows,
        block,
    )
    if not tracked:
        body.w[b, 0], body.w[b, 1], body.w[b, 2] = w0, w1, w2
    if record.samples.shape[1] > 0:
        for k in range(samples):
            for c in range(3):
                record.samples[b, step, k, c] = interval_samples[k, c]
        for c in range(3):
            record.commands[b, step, 0, c] = m_origin[c]
            record.commands[b, step, 1, c] = force[c]
            record.true_commands[b, step, 0, c] = m_true[c]
            record.true_commands[b, step, 1, c] = f_true[c]
    householder_fold(estimator.r_aug[b], block, samples)  # the interval's rows in one block
    estimator.n_rows[b] += samples
    estimates.cond[b] = solve_body(
        estimator.r_aug[b],
        estimator.n_rows[b],
        estimator.corr[b],
        tables.reduction,
        work.solve,
        estimates.theta[b],
        estimates.sd[b],
        estimates.sv[b],
        estimates.status[b],
    )
    theta, theta_true = estimates.theta, body.theta_true
    n_params = theta_true.shape[1]
    for part in range(2):
        lo, hi = (0, 6) if part == 0 else (6, n_params)
        num, den = 0.0, 0.0
        for i in range(lo, hi):
            num += (theta[b, i] - theta_true[b, i]) ** 2
            den += theta_true[b, i] ** 2
        estimates.eps[b, part] = 100.0 * np.sqrt(num / den) if den > 0.0 else 0.0
    last = samples - 1
    body.rates_obs[b, 0, 0] = interval_samples[last, 0]
    body.rates_obs[b, 0, 1] = interval_samples[last, 1]
    body.rates_obs[b, 0, 2] = interval_samples[last, 2]
    body.rates_obs[b, 1, 0], body.rates_obs[b, 1, 1], body.rates_obs[b, 1, 2] = mean0, mean1, mean2
    body.steps[b] += 1
    body.jet_seconds[b] += fired * interval
    body.peak_rate[b] = max(body.peak_rate[b], peak)
    score = body.score
    previous0, previous1, previous2 = score[b, 0], score[b, 1], score[b, 2]
    _score_body(b, consts, estimates, score)
    if tracked:
        norms = np.zeros(2)
        for i in range(n_params):
            norms[tables.info_group[i]] += theta_true[b, i] * theta_true[b, i]
        norms[0], norms[1] = np.sqrt(norms[0]), np.sqrt(norms[1])
        relative_bounds(
            information.fisher[b],
            tables.theta_scale,
            tables.info_group,
            consts.gyro_sd,
            norms,
            information.crlb[b],
        )
        if consts.posterior:
            posterior_figures(
                _body_posterior(information, b),
                theta_true[b],
                inertia_inv,
                work.units,
                work.prior,
                work.posterior,
            )
        if consts.reward_posterior:
            score[b, 2] = _posterior_score(consts, information.posterior[b])
        else:
            score[b, 2] = _clipped_log_mean(consts, information.crlb[b, 0], information.crlb[b, 1])
    violated = peak > consts.rate_limit
    if consts.reward_information or consts.reward_posterior:
        progress = consts.error_weight * (previous2 - score[b, 2])
    else:
        progress = consts.cond_weight * (previous0 - score[b, 0]) + consts.error_weight * (
            previous1 - score[b, 1]
        )
    out.reward[b] = (
        progress
        - consts.propellant_cost * fired * interval
        - (consts.rate_limit_penalty if violated else 0.0)
    )
    out.flags[b, 0] = violated
    out.flags[b, 1] = body.steps[b] >= consts.max_steps and not violated
    out.flags[b, 2] = fired < tables.requested[row]
    out.fired[b] = fired
    _observe_body(b, consts, tables, body, estimates, out.obs[b])


@njit(cache=True, inline="always")
def _body_posterior(information, b):
    """Body ``b``'s `running_posterior.BodyPosterior` (views into ``information``)."""
    return BodyPosterior(
        information.posterior_gram[b],
        information.posterior_rate_cross[b],
        information.posterior_sens_sum[b],
        information.posterior_rate_gram[b],
        information.posterior_rate_sum[b],
        information.posterior_count[b : b + 1],
        information.slot_state[b],
        information.slot_unit[b],
        information.unit_slot[b],
        information.n_slots[b : b + 1],
        information.unit_factor[b],
        information.set_fired[b],
        information.set_moment[b],
        information.set_force[b],
        information.posterior[b],
        information.posterior_rank[b : b + 1],
    )


@njit(cache=True)
def _posterior_interval(
    b, set_index, consts, tables, body, information, truth, moment, force, work
):
    """Body ``b``'s interval with the posterior followed, under the true ``moment`` about the
    c.m. (torque included) and ``force`` (3,): the rates with the sensitivities of the
    parameters and the interval's unit response Y and transition Phi (restarted here: Y = 0,
    Phi = I, held as I S), in one call; the Fisher information of the parameters' columns
    (the Cramér–Rao bounds', as without the posterior); the running posterior's sums
    (`running_posterior.interval_posterior`), jet set ``set_index`` (-1 coast) fired."""
    post = _body_posterior(information, b)
    open_units(post, set_index, tables.set_units)
    momentum = information.sens_momentum[b]
    n_theta = information.fisher.shape[1]
    inertia = body.inertia[b]
    for r in range(3):
        for c in range(3):
            momentum[r, n_theta + c] = 0.0
            momentum[r, n_theta + 3 + c] = inertia[r, c]
    rows = work.rows_block
    rk4_sensitivity_samples(
        body.w[b],
        momentum,
        inertia,
        body.inertia_inv[b],
        Held(moment, force, np.eye(3)),
        Integration(consts.dt, consts.n_substeps),
        3 if consts.estimate_com else 0,
        work.rates,
        rows,
        np.empty((4, 3, momentum.shape[1] + 3)),
    )
    add_gram(rows[:n_theta], rows.shape[1], information.fisher[b])
    interval_posterior(
        rows,
        work.rates,
        truth.gyro_matrix[b],
        n_theta,
        set_index,
        work.units,
        work.prior,
        post,
        work.posterior,
    )


@njit(cache=True, inline="always")
def _posterior_score(consts, figures):
    """Mean of log10 posterior_I, posterior_shape (and posterior_R with the c.m.), each
    clipped to [error floor, error cap] (the "posterior" reward's e)."""
    lo, hi = consts.log_error_floor, consts.log_error_cap
    acc = min(max(np.log10(max(figures[0], 1e-300)), lo), hi)
    acc += min(max(np.log10(max(figures[1], 1e-300)), lo), hi)
    if consts.estimate_com:
        acc += min(max(np.log10(max(figures[2], 1e-300)), lo), hi)
        return acc / 3
    return acc / 2


@njit(cache=True)
def _step_chunk(
    lo, hi, rows, consts, tables, body, estimator, estimates, information, truth, record, out
):
    """Step bodies lo..hi-1 (one compiled function per chunk: the groups change hands once per
    chunk, and the stores happen here, not in a prange body; see `_make_step_kernel`)."""
    n_red = estimator.r_aug.shape[1]
    n_lin = estimator.lin.shape[1]
    samples = body.noise.shape[2]
    n = information.sens_momentum.shape[2]
    posterior = consts.posterior
    n_theta = information.fisher.shape[1]
    n_slots = information.slot_state.shape[1]
    work = StepWork(
        RowSettings(consts.dt, consts.estimate_com, consts.compensate, consts.noise_var),
        SolveSettings(consts.compensate, consts.rank_tol, consts.trust_threshold, COND_CAP),
        RowLayout(tables.free_idx, tables.known_idx, tables.chi_exponents, tables.chi_coefficients),
        np.empty((samples, 3)), np.empty((samples, 3)), np.ones(samples, dtype=np.bool_),
        np.empty((0, 6 + n_lin)), np.empty((n_red, samples)), np.empty((samples, 3)),
        np.empty((n, 3 * samples)),
        PriorSettings(
            consts.prior_gyro_scale, consts.prior_gyro_misalignment, consts.prior_bias,
            consts.prior_torque, consts.prior_jet_free, consts.gyro_sd**2,
            3 if consts.estimate_com else 0,
        ),
        UnitTables(tables.set_units, tables.unit_jet_count, tables.unit_rank),
        new_posterior_work(
            n if posterior else 0, samples, n_slots, 12 + 3 * n_slots + n_theta if posterior else 0
        ),
    )  # fmt: skip
    for b in range(lo, hi):
        _step_body(
            b, rows[b], consts, tables, body, estimator, estimates, information, truth, record,
            out, work,
        )  # fmt: skip


@njit(cache=True, parallel=True)
def _step_chunks_in_parallel(
    rows, chunks, consts, tables, body, estimator, estimates, information, truth, record, out
):
    """``chunks`` chunks of bodies on all threads. The groups come in as arguments (numba's
    prange takes no tuple reached through another struct), and the loop body only calls
    `_step_chunk`: numba's prange loses stores made in its own body into arrays reached
    through a tuple (seen with numba 0.68)."""
    n = rows.shape[0]
    for c in prange(chunks):
        _step_chunk(
            c * n // chunks,
            (c + 1) * n // chunks,
            rows,
            consts,
            tables,
            body,
            estimator,
            estimates,
            information,
            truth,
            record,
            out,
        )


@njit(cache=True)
def _step_serial(state, rows):
    """Step every body of the `EngineState` ``state`` under action rows ``rows`` (B,), on
    this thread."""
    _step_chunk(
        0,
        rows.shape[0],
        rows,
        state.consts,
        state.tables,
        state.body,
        state.estimator,
        state.estimates,
        state.information,
        state.truth,
        state.record,
        state.out,
    )


@njit(cache=True)
def _step_parallel(state, rows, chunks):
    """Step every body of ``state`` under ``rows`` in ``chunks`` chunks on all threads."""
    _step_chunks_in_parallel(
        rows,
        chunks,
        state.consts,
        state.tables,
        state.body,
        state.estimator,
        state.estimates,
        state.information,
        state.truth,
        state.record,
        state.out,
    )


PARALLEL_MIN_BATCH = 16
"""Batches at least this large are stepped on all cores."""
CHUNKS_PER_THREAD = 4
"""The parallel kernel's chunks of bodies per thread (a few, so that a thread that finishes
early takes another)."""


@njit(cache=True)
def _restart_body(b, initial, consts, tables, body, estimator, estimates, information, obs):
    """Start body ``b``'s episode over at rest, its first gyro sample ``initial`` (3,) rad/s,
    keeping its plant and noise (drawn by the caller), and write its first observation into
    ``obs`` (n_obs,). The one reset of the state: `EpisodeBatch.reset` and the benchmark's
    compiled floor loop both call it."""
    for c in range(3):
        body.w[b, c] = 0.0
        estimator.w_prev[b, c] = initial[c]
        body.rates_obs[b, 0, c] = initial[c]
        body.rates_obs[b, 1, c] = initial[c]
    body.steps[b], body.jet_seconds[b], body.peak_rate[b] = 0, 0.0, 0.0
    body.score[b, 0] = consts.log_cond_cap
    body.score[b, 1] = consts.log_error_cap
    body.score[b, 2] = consts.log_error_cap
    estimator.lin[b, :] = 0.0
    estimator.g_prev[b, :, :] = 0.0
    estimator.q[b, :, :] = 0.0
    estimator.r_aug[b, :, :] = 0.0
    estimator.corr[b, :, :] = 0.0
    estimator.n_rows[b] = 0
    estimates.theta[b, :] = 0.0
    estimates.sd[b, :] = 0.0
    estimates.sv[b, :] = 0.0
    estimates.status[b, :] = 0.0
    estimates.cond[b] = COND_CAP
    estimates.eps[b, :] = 100.0  # the zero estimate is 100 % off
    information.sens_momentum[b, :, :] = 0.0
    information.sens[b, :, :] = 0.0
    information.fisher[b, :, :] = 0.0
    information.crlb[b, :] = np.inf
    if consts.posterior:
        restart_posterior(_body_posterior(information, b), consts.prior_torque > 0.0)
    _observe_body(b, consts, tables, body, estimates, obs)


@njit(cache=True)
def _restart_kernel(state, index, initial, obs):
    """`_restart_body` of ``state``'s bodies ``index`` (n,), with their first samples
    ``initial`` (n, 3) and observations ``obs`` (n, n_obs)."""
    for i in range(index.shape[0]):
        _restart_body(
            index[i],
            initial[i],
            state.consts,
            state.tables,
            state.body,
            state.estimator,
            state.estimates,
            state.information,
            obs[i],
        )


@dataclass(frozen=True, eq=False)
class EpisodeRecording:
    """One episode's gyro samples and jet commands, and its true plant: what any estimator
    can be run on afterwards (`stack_recordings` turns a list into `GyroData`).

    Attributes:
        measured: gyro samples at t_0..t_K, rad/s (K+1, 3).
        moment_origin: the fired jets' moment about the body origin over each sample
            interval, N m (K, 3).
        force: their net force over each interval, N (K, 3).
        inertia: the true inertia matrix, kg m^2 (3, 3).
        com: the true c.m., m (3,) (known to the estimator in the inertia env).
        dt: gyro sample interval, s.
        noise_sd: gyro noise SD, rad/s.
        n_substeps: RK4 steps per sample of the simulation.
        estimate_com: the env estimated the c.m.
        true_moment_origin, true_force: what the true jets did over each interval (K, 3)
            (the same as the nominal ``moment_origin`` and ``force`` without jet errors).
        errors: the episode's true-plant errors (`errors.EpisodeErrors`), None without any.
    """

    measured: np.ndarray
    moment_origin: np.ndarray
    force: np.ndarray
    inertia: np.ndarray
    com: np.ndarray
    dt: float
    noise_sd: float
    n_substeps: int
    estimate_com: bool
    true_moment_origin: np.ndarray | None = None
    true_force: np.ndarray | None = None
    errors: EpisodeErrors | None = None

    @property
    def true_theta(self) -> np.ndarray:
        """[I11 I22 I33 I12 I13 I23 Rx Ry Rz]."""
        return np.concatenate([inertia_to_theta(self.inertia), self.com])


def stack_recordings(recordings: Sequence[EpisodeRecording]) -> GyroData:
    """Recordings of equal length as one batch of `GyroData` (the true c.m. as the known one).

    Raises ValueError for an empty list or recordings of different lengths or settings.
    """
    if not recordings:
        raise ValueError("no recordings to stack")
    first = recordings[0]
    for r in recordings:
        if r.measured.shape != first.measured.shape:
            raise ValueError(
                f"recordings differ in length ({r.measured.shape[0]} and "
                f"{first.measured.shape[0]} samples); stack episodes of one length"
            )
        if (r.dt, r.noise_sd, r.n_substeps) != (first.dt, first.noise_sd, first.n_substeps):
            raise ValueError("recordings differ in gyro rate, noise or substeps")
    return GyroData(
        measured=np.stack([r.measured for r in recordings]),
        moment_origin=np.stack([r.moment_origin for r in recordings]),
        force=np.stack([r.force for r in recordings]),
        com=np.stack([r.com for r in recordings]),
        dt=first.dt,
        noise_sd=first.noise_sd,
        n_substeps=first.n_substeps,
    )


@dataclass(frozen=True, eq=False)
class StepOutput:
    """What a step (or reset) of B bodies gives: arrays with leading axis B (the info comes
    from `EpisodeBatch.info` or `EpisodeBatch.info_one`)."""

    obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    truncated: np.ndarray


def observation_names(params: EpisodeParams) -> list[str]:
    """Names of the observation's entries, in order."""
    names = [f"w{a}_last" for a in "xyz"] + [f"w{a}_mean" for a in "xyz"]
    names += ["elapsed_fraction", "propellant_left_fraction"]
    if params.observe_estimator:
        estimated = params.estimator.names
        names += ["log10_cond_scaled"]
        names += [f"{p}_hat" for p in estimated] + [f"{p}_sd" for p in estimated]
    return names


def observation_bounds(params: EpisodeParams) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) of the observation Box."""
    n_params = params.estimator.n_params
    low = [-OBS_RATE_BOUND] * 6 + [0.0, 0.0]
    high = [OBS_RATE_BOUND] * 6 + [1.0, 1.0]
    if params.observe_estimator:
        low += [0.0] + [-OBS_ESTIMATE_BOUND] * n_params + [0.0] * n_params
        high += [1.0] + [OBS_ESTIMATE_BOUND] * n_params + [OBS_ESTIMATE_BOUND] * n_params
    return np.array(low, dtype=np.float32), np.array(high, dtype=np.float32)


def _per_body(array, batch: int) -> bool:
    return isinstance(array, np.ndarray) and array.ndim >= 1 and array.shape[0] == batch


def step_consts(params: EpisodeParams) -> StepConsts:
    """The kernel's typed constants of ``params``."""
    reward, spec, gyro, errors = params.reward, params.estimator, params.model.gyro, params.errors
    priors = params.priors if params.posterior else Priors()
    return StepConsts(
        dt=gyro.dt,
        n_substeps=params.n_substeps,
        interval=params.decision_interval,
        jet_budget=params.jet_budget,
        rate_limit=params.rate_limit,
        max_steps=params.max_steps,
        gyro_sd=gyro.noise_sd,
        observe_estimator=params.observe_estimator,
        information=params.information,
        estimate_com=spec.estimate_com,
        compensate=spec.compensate_bias,
        noise_var=spec.noise_sd**2,
        rank_tol=spec.rank_tol,
        trust_threshold=spec.trust_threshold,
        reward_information=reward.mode == "information",
        posterior=params.posterior,
        reward_posterior=reward.mode == "posterior",
        prior_gyro_scale=priors.gyro_scale,
        prior_gyro_misalignment=priors.gyro_misalignment,
        prior_bias=priors.gyro_bias,
        prior_torque=priors.torque,
        prior_jet_free=priors.jet_free,
        cond_weight=reward.cond_weight,
        error_weight=reward.error_weight,
        propellant_cost=reward.propellant_cost,
        rate_limit_penalty=reward.rate_limit_penalty,
        log_cond_cap=reward.log10_cond_cap,
        log_error_floor=float(np.log10(reward.error_floor_percent)),
        log_error_cap=float(np.log10(reward.error_cap_percent)),
        jet_errors=errors.jets,
        gyro_axes=errors.gyro_axes,
        quantization=errors.gyro_quantization,
        torque=errors.torque,
    )


POSTERIOR_INFO_KEYS = POSTERIOR_FIGURES
"""The posterior bounds the full env's info carries with the posterior followed (percent),
beside ``posterior_rank``."""
POSTERIOR_INFO_KEYS_INERTIA = tuple(k for k in POSTERIOR_FIGURES if k != "posterior_R")
"""The same in the inertia env (no c.m. estimated)."""


def _posterior_units(params: EpisodeParams, table) -> ResponseUnits | None:
    """The posterior's response units of the action ``table`` (none without the jets'
    calibration: the jet sets are then tracked for posterior_Iinv_m only), or None when the
    posterior is not followed."""
    if not params.posterior:
        return None
    units = response_units(table.jet_mask)
    if params.priors.jets:
        return units
    n_sets, n_jets = units.set_jets.shape
    return ResponseUnits(
        units.kind, units.slot_set, units.set_jets, np.zeros((n_sets, 0)), np.zeros((0, n_jets))
    )


def set_vectors(
    units: ResponseUnits, moments: np.ndarray, forces: np.ndarray, com: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Each jet set's moment about the c.m. ``com`` (m), N m, and net force, N (S, 3), from
    its jets' ``moments`` about the origin and ``forces`` (n_jets, 3)."""
    return units.set_jets @ (moments - np.cross(com, forces)), units.set_jets @ forces


def _posterior_tables(units: ResponseUnits | None, params: EpisodeParams) -> dict:
    """`StepTables`' posterior fields of ``units`` (empty when None)."""
    if units is None:
        return {
            "slot_set": np.zeros((0, 0), dtype=np.int64),
            "set_units": np.zeros((0, 0)),
            "unit_jet_count": np.zeros(0, dtype=np.int64),
            "unit_rank": np.zeros(0, dtype=np.int64),
        }
    return {
        "slot_set": units.slot_set,
        "set_units": units.set_units,
        "unit_jet_count": units.unit_jets.sum(axis=1).astype(np.int64),
        "unit_rank": unit_ranks(params.priors, units.unit_jets),
    }


def _information_state(params: EpisodeParams, b: int, units: ResponseUnits | None):
    """The `InformationState` of B = ``b`` bodies (see its docstring for the shapes)."""
    q = params.estimator.n_params if params.information else 0
    on = units is not None
    n_units = units.n_units if on else 0
    n_sets = units.n_sets if on else 0
    slots = n_units + int(params.priors.torque > 0) if on else 0
    width = q + 3 * slots if on else 0
    return InformationState(
        sens_momentum=np.zeros((b, 3, q + 6 if on else q)),
        sens=np.zeros((b, 3, q)),
        fisher=np.zeros((b, q, q)),
        crlb=np.full((b, 2), np.inf),
        posterior_gram=np.zeros((b, width, width)),
        posterior_rate_cross=np.zeros((b, 9 if on else 0, width)),
        posterior_sens_sum=np.zeros((b, 3 if on else 0, width)),
        posterior_rate_gram=np.zeros((b, 3, 3)),
        posterior_rate_sum=np.zeros((b, 3)),
        posterior_count=np.zeros(b),
        slot_state=np.zeros((b, slots, 3, 3)),
        slot_unit=np.full((b, slots), -1, dtype=np.int64),
        unit_slot=np.full((b, n_units), -1, dtype=np.int64),
        n_slots=np.zeros(b, dtype=np.int64),
        unit_factor=np.zeros((b, n_units, 3, 3)),
        set_fired=np.zeros((b, n_sets), dtype=np.bool_),
        set_moment=np.zeros((b, n_sets, 3)),
        set_force=np.zeros((b, n_sets, 3)),
        posterior=np.full((b, 4), np.inf),
        posterior_rank=np.zeros(b, dtype=np.int64),
    )


class EpisodeBatch:
    """The state of B episodes and the step that advances them.

    The state lives in the kernel's named groups (`BodyState` ``body``, the estimator's
    ``estimator.state``, `Estimates` ``estimates``, `InformationState` ``information``,
    `TruthState` ``truth``, `RecordState` ``record``; see the module docstring), built once
    here; the attributes below name their arrays for the Python side.

    With ``params.rate_shield`` the engine holds a `shield.RateShield` (``shield``) over the
    configured plants (``params.plant``'s `PlantEnvelope`, built once here). Before every
    step it masks, from each simulated body's |H| = |I w| and |w| (``inertia``, ``w_true``),
    the commands that could take any of those plants past the rate limit; a body whose action
    is masked flies a coast instead, and ``shielded`` (B,) says which did in the last step.

    Args:
        params: what the episodes are (validated).
        batch: number of bodies B.
    """

    def __init__(self, params: EpisodeParams, batch: int):
        self.params = params
        self.batch = b = int(batch)
        self.model = params.model
        self.gyro = self.model.gyro
        self.table = build_action_table(params.action_mode, self.model)
        self.spec = params.estimator
        self.distribution = params.plants
        self.samples_per_step = k = params.samples_per_step
        self.rate_limit = params.rate_limit
        self.obs_size = len(observation_names(params))
        n_params = self.spec.n_params
        # Estimates are observed relative to the nominal parameter norms.
        theta_nominal = self.model.nominal.theta[:n_params]
        theta_scale = np.full(n_params, np.linalg.norm(theta_nominal[:6]))
        if self.spec.estimate_com:
            theta_scale[6:] = np.linalg.norm(theta_nominal[6:])
        self.consts = step_consts(params)
        self.units = _posterior_units(params, self.table)
        layout = row_layout(self.spec)
        self.tables = StepTables(
            moment_origin=self.table.moment_origin,
            force=self.table.force,
            n_jets=self.table.n_jets,
            requested=self.table.requested_jets,
            free_idx=layout.free_idx,
            known_idx=layout.known_idx,
            chi_exponents=layout.chi_exponents,
            chi_coefficients=layout.chi_coefficients,
            reduction=_reduction_matrix(self.spec, np.zeros((1, 0)))[0],
            theta_scale=theta_scale,
            info_group=np.array([0] * 6 + [1] * (n_params - 6), dtype=np.int64),
            **_posterior_tables(self.units, params),
        )
        self.body = BodyState(
            inertia=np.zeros((b, 3, 3)),
            inertia_inv=np.zeros((b, 3, 3)),
            com=np.zeros((b, 3)),
            theta_true=np.zeros((b, n_params)),
            noise=np.zeros((b, params.max_steps, k, 3)),
            w=np.zeros((b, 3)),
            steps=np.zeros(b, dtype=np.int64),
            jet_seconds=np.zeros(b),
            peak_rate=np.zeros(b),
            score=np.zeros((b, 3)),  # [log10 cond, log10 eps, log10 bound], as rewarded
            rates_obs=np.zeros((b, 2, 3)),
        )
        self.estimator = EstimatorBatch(self.spec, b, self.gyro.dt, np.zeros((b, 3)))
        p = len(self.spec.free_idx)
        self.estimates = Estimates(
            theta=np.zeros((b, n_params)),
            sd=np.zeros((b, n_params)),
            sv=np.zeros((b, p)),
            cond=np.full(b, COND_CAP),
            status=np.zeros((b, 2)),
            eps=np.full((b, 2), 100.0),
        )
        self.information = _information_state(params, b, self.units)
        # The true plant's errors (the jets' table is per body only when the jets err).
        errors = params.errors
        rows = self.table.n_actions if errors.jets else 0
        self.truth = TruthState(
            true_moment=np.zeros((b, rows, MAX_JETS_PER_CYCLE + 1, 3)),
            true_force=np.zeros((b, rows, MAX_JETS_PER_CYCLE + 1, 3)),
            gyro_matrix=np.broadcast_to(np.eye(3), (b, 3, 3)).copy(),
            torque=np.zeros((b, 3)),
        )
        kept = params.max_steps if params.record else 0
        self.record = RecordState(
            samples=np.zeros((b, kept, k, 3)),
            commands=np.zeros((b, kept, 2, 3)),
            true_commands=np.zeros((b, kept, 2, 3)),
        )
        self.initial_sample = np.zeros((b, 3))
        self.errors: list[EpisodeErrors | None] = [None] * b
        self.population = params.population
        self.plant_list = params.plant_list
        # The rate shield over the configured plants, and which bodies it coasted last step.
        self.shield = None
        if params.rate_shield:
            self.shield = RateShield.build(
                self.model,
                self.table,
                self.plant_envelope(),
                params.errors,
                params.rate_limit,
                params.decision_interval,
                params.duration,
            )
        self.shielded = np.zeros(b, dtype=bool)
        self._shield_cache: np.ndarray | None = None  # every body's mask until a step or reset
        self.fired = np.zeros(b, dtype=np.int64)  # jets fired in the last step
        # Last step's [rate limit exceeded, time up, firing refused, jet-select dropped part].
        self.flags = np.zeros((b, 4), dtype=np.bool_)
        self.samples = np.zeros((b, k, 3))  # the last interval's gyro samples
        self.out = StepOutputs(
            np.zeros(b),
            self.flags,
            self.fired,
            np.zeros((b, self.obs_size), dtype=np.float32),
            self.samples,
        )
        self._bind()
        when = {
            "always": True,
            "com": self.spec.estimate_com,
            "compensate": self.spec.compensate_bias,
            "information": params.information,
            "information_com": params.information and self.spec.estimate_com,
            "never": False,
        }
        self._info_present = tuple(
            (j, (key, kind, where))
            for j, (key, kind, where) in enumerate(INFO_SCALARS)
            if when[where]
        )
        self._everyone = np.arange(b)
        self._axis_jets = np.array([2 if a in ROTATION_AXES else 1 for a in AXES])
        self._jet_positions = np.array([jet.position for jet in self.model.jets])
        self._jet_directions = np.array([jet.direction for jet in self.model.jets])
        # The groups' arrays by name (the same arrays).
        self.theta_scale = self.tables.theta_scale
        (
            self.inertia,
            self.inertia_inv,
            self.com,
            self.theta_true,
            self.noise,
            self.w_true,
            self.steps,
            self.jet_seconds,
            self.peak_rate,
            self.score,
            self.rates_obs,
        ) = self.body
        self.theta_hat, self.theta_sd, self.sv, self.cond, self.status, self.eps = self.estimates
        self.sens_momentum, self.sens, self.fisher, self.crlb = self.information[:4]
        self.true_moment, self.true_force, self.gyro_matrix, self.torque = self.truth

    def _bind(self) -> None:
        """(Re)build the compiled `EngineState` from the groups (after replacing one)."""
        self.state = EngineState(*self.kernel_groups())

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["state"]  # the compiled struct does not pickle; its groups do
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._bind()

    # ------------------------------------------------------------------ reset
    def draw_plant(self, rng: np.random.Generator, plant=None) -> tuple[np.ndarray, np.ndarray]:
        """(inertia, c.m.) of a new episode's plant: ``plant`` if given ("nominal",
        "randomized", "population", "list" or a MassProperties), else the params' choice.
        A draw takes its numbers from ``rng`` only: "randomized" and "population" draw the
        plant, "list" one index (uniform); "nominal" and a MassProperties draw nothing."""
        plant = self.params.plant if plant is None else plant
        if isinstance(plant, MassProperties):
            return plant.inertia, plant.com
        if plant == "nominal":
            return self.model.nominal.inertia, self.model.nominal.com
        if plant == "randomized":
            return self.distribution.sample_arrays(rng)
        if plant == "population":
            return self._crew_population().sample_arrays(rng)
        if plant == "list" and self.plant_list:
            chosen = self.plant_list[int(rng.integers(len(self.plant_list)))]
            return chosen.inertia, chosen.com
        raise ValueError(
            "plant must be 'nominal', 'randomized', 'population', 'list' (with a plant list) "
            f"or a MassProperties, got {plant!r}"
        )

    def _crew_population(self) -> CrewPopulation:
        if self.population is None:
            raise ValueError(
                'plant="population": these episodes have no crew population (EpisodeParams'
                ".population)"
            )
        return self.population

    def plant_envelope(self, plant=None) -> PlantEnvelope:
        """What the rate shield knows of a plant choice (``plant`` as in `draw_plant`; the
        params' by default): its `PlantEnvelope`. ValueError naming it if its plants are not
        provably positive definite."""
        plant = self.params.plant if plant is None else plant
        if isinstance(plant, MassProperties):
            return PlantEnvelope.from_plants([plant], name="reset plant")
        if plant == "nominal":
            return PlantEnvelope.from_plants([self.model.nominal], name="nominal plant")
        if plant == "randomized":
            return PlantEnvelope.from_distribution(self.distribution, name="randomized plants")
        if plant == "population":
            return PlantEnvelope.from_population(self._crew_population(), name="crew population")
        if plant == "list" and self.plant_list:
            return PlantEnvelope.from_plants(self.plant_list, name="plant list")
        raise ValueError(
            "plant must be 'nominal', 'randomized', 'population', 'list' (with a plant list) "
            f"or a MassProperties, got {plant!r}"
        )

    def _check_shielded_plant(self, plant) -> None:
        """With the shield on, a plant asked for at reset must be one its guarantee covers."""
        if (
            self.shield is None
            or plant is None
            or (isinstance(plant, str) and plant == self.params.plant)
        ):
            return
        if not self.shield.envelope.covers(self.plant_envelope(plant)):
            envelope = self.shield.envelope
            name = plant if isinstance(plant, str) else "a MassProperties"
            raise ValueError(
                f"reset plant {name!r} is outside the rate shield's plants ({envelope.name}: "
                f"smallest principal moment >= {envelope.lambda_min:.6g} kg m^2, c.m. in "
                f"{envelope.com_lo.tolist()} .. {envelope.com_hi.tolist()} m), so the shield "
                "could not guarantee the rate limit for it; configure the shield over it"
            )

    def reset(
        self, index: Sequence[int], rngs: Sequence[np.random.Generator], plants=None
    ) -> StepOutput:
        """Start new episodes for the bodies ``index``, each drawing from its own ``rngs[i]``.

        Draw order per body (a seed reproduces it): the plant, then the gyro's first sample,
        then the gyro noise of the whole episode, then (only if any is on) the true plant's
        errors (`errors.draw_errors`).
        """
        index = np.asarray(index, dtype=np.int64)
        plants = [None] * index.size if plants is None else list(plants)
        if len(plants) != index.size:
            raise ValueError(
                f"reset needs one plant (or None) per body: {len(plants)} for {index.size} bodies"
            )
        if self.shield is not None:
            checked: list = []
            for plant in plants:
                if not any(plant is c for c in checked):
                    self._check_shielded_plant(plant)
                    checked.append(plant)
        initial = np.zeros((index.size, 3))
        self._shield_cache = None
        for i, b in enumerate(index):
            self.inertia[b], self.com[b] = self.draw_plant(rngs[i], plants[i])
            initial[i] = gyro_noise(rngs[i], (3,), self.gyro)
            self.noise[b] = gyro_noise(rngs[i], self.noise.shape[1:], self.gyro)
            if self.params.errors.any:
                initial[i] = self._apply_errors(b, rngs[i], initial[i])
        self.inertia_inv[index] = np.linalg.inv(self.inertia[index])
        self.theta_true[index, :6] = inertia_to_theta(self.inertia[index])
        if self.spec.estimate_com:
            self.theta_true[index, 6:] = self.com[index]
        if self.params.posterior:
            self._posterior_constants(index)
        self.initial_sample[index] = initial
        obs = np.empty((index.size, self.obs_size), dtype=np.float32)
        _restart_kernel(self.state, index, initial, obs)
        self.fired[index] = 0
        self.flags[index] = False
        self.shielded[index] = False
        zeros = np.zeros(index.size)
        return StepOutput(obs, zeros, zeros.astype(bool), zeros.astype(bool))

    def _posterior_constants(self, index: np.ndarray) -> None:
        """The new episodes' constants of the posterior bound: each response unit's W at the
        body's true c.m. (`running_posterior.unit_factors`), and each jet set's true moment
        about the true c.m. and force (the drawn jets', else the nominal ones)."""
        units, information = self.units, self.information
        geometry = jet_geometry(self.model)
        for b in index:
            com = self.com[b]
            information.unit_factor[b] = unit_factors(
                self.params.priors, geometry, com, units.unit_jets
            )
            errors = self.errors[b]
            if errors is not None and self.params.errors.jets:
                moments, forces = true_jet_vectors(self._jet_positions, self.model.thrust, errors)
            else:
                forces = geometry.forces
                moments = np.cross(geometry.positions, forces)
            information.set_moment[b], information.set_force[b] = set_vectors(
                units, moments, forces, com
            )

    def _apply_errors(self, b: int, rng: np.random.Generator, initial: np.ndarray) -> np.ndarray:
        """Draw body ``b``'s errors into its true jets, gyro and torque; its first gyro
        sample (taken at rest, so only bias, noise and rounding) with them."""
        errors = draw_errors(self.params.errors, rng, self._jet_directions)
        self.errors[b] = errors
        if self.params.errors.jets:
            jet_moments, jet_forces = true_jet_vectors(
                self._jet_positions, self.model.thrust, errors
            )
            self.true_moment[b], self.true_force[b] = self.table.true_vectors(
                jet_moments, jet_forces
            )
        self.gyro_matrix[b] = errors.gyro_matrix
        self.torque[b] = errors.torque
        self.noise[b] += errors.gyro_bias
        return quantize(initial + errors.gyro_bias, errors.quantization)

    # ------------------------------------------------------------------ step
    def step(self, actions, hold: np.ndarray | None = None) -> StepOutput:
        """Advance all B bodies by one decision interval under ``actions`` (B,) or (B, 6).

        ``hold``: indices of bodies that keep their state (a NEXT_STEP autoreset's reset
        step); their outputs are then meaningless. The step's info is then `info` (batched,
        or one body's).

        With the rate shield, a body whose action the shield masks (`shield_masks`) flies a
        coast instead (``shielded``).
        """
        rows = self.table.flat_index(actions)
        if self.shield is not None:
            allowed = self.shield.allows(self.shield_masks(), actions)
            np.logical_not(allowed, out=self.shielded)
            rows = np.where(allowed, rows, COAST_ROW)
        b = self.batch
        held = None
        if hold is not None and len(hold):
            # Every per-body array the kernel may write, saved for the held rows (the kernel
            # steps all B bodies; one that is held is simply put back afterwards).
            held = [(a, a[hold].copy()) for a in self._state_arrays()]
        self._shield_cache = None
        if b >= PARALLEL_MIN_BATCH:
            _step_parallel(self.state, rows, min(b, CHUNKS_PER_THREAD * get_num_threads()))
        else:
            _step_serial(self.state, rows)
        self.flags[:, 3] = self.table.rule_dropped[rows]
        if held is not None:
            for array, saved in held:
                array[hold] = saved
            self.shielded[hold] = False
        return StepOutput(
            self.out.obs.copy(),
            self.out.reward.copy(),
            self.flags[:, 0].copy(),
            self.flags[:, 1].copy(),
        )

    def kernel_groups(self) -> tuple:
        """The groups the compiled step (`_step_chunk`) takes after the chunk's bounds and the
        action rows: (consts, tables, body, estimator state, estimates, information, truth,
        record, outputs); the same as `state`'s fields."""
        return (
            self.consts,
            self.tables,
            self.body,
            self.estimator.state,
            self.estimates,
            self.information,
            self.truth,
            self.record,
            self.out,
        )

    def _state_arrays(self) -> list[np.ndarray]:
        """Every per-body array a step writes."""
        groups = (self.body, self.estimator.state, self.estimates, self.information, self.record)
        arrays = [a for group in groups for a in group if _per_body(a, self.batch)]
        return [*arrays, *self.out]

    def jets_allowed(self, index=None) -> np.ndarray:
        """Jets the remaining propellant allows for one interval, 0-4, of the bodies
        ``index`` (all by default) (n,)."""
        index = self._everyone if index is None else np.asarray(index, dtype=np.int64)
        return _jets_allowed_of(self.state, np.atleast_1d(index))

    def action_masks(self, index=None) -> np.ndarray:
        """Valid actions given the propellant left and, with the rate shield, the shield's
        mask too (both must allow an action): (n, 13) for discrete, (n, 18) for
        multidiscrete (per-axis masks concatenated, the form sb3_contrib.MaskablePPO takes),
        of the bodies ``index`` (all by default)."""
        allowed = self.jets_allowed(index)
        if self.table.mode == "discrete":
            mask = self.table.requested_jets[None, :] <= allowed[:, None]
        else:
            ok = self._axis_jets[None, :] <= allowed[:, None]
            mask = np.stack([np.ones_like(ok), ok, ok], axis=-1).reshape(allowed.size, 18)
        if self.shield is not None:
            mask &= self.shield_masks(index)
        return mask

    def shield_masks(self, index=None) -> np.ndarray:
        """The rate shield's mask alone before the next interval, of the bodies ``index``
        (all by default): (n, 13) or (n, 18) bool, from each body's |H| = |I w| (N m s), |w|
        (rad/s), the jets the propellant allows and the time left in its episode
        (`shield.RateShield.masks`). Computed for every body at once and kept until the
        next `step` or `reset` (the only calls that change the state it reads)."""
        if self.shield is None:
            raise ValueError("these episodes have no rate shield (params.rate_shield)")
        if self._shield_cache is None:
            w = self.w_true
            h_norm = np.linalg.norm(np.einsum("bij,bj->bi", self.inertia, w), axis=1)
            steps_left = np.maximum(self.params.max_steps - self.steps, 0)
            self._shield_cache = self.shield.masks(
                h_norm,
                np.linalg.norm(w, axis=1),
                self.jets_allowed(),
                steps_left * self.params.decision_interval,
            )
        if index is None:
            return self._shield_cache.copy()
        return self._shield_cache[np.atleast_1d(np.asarray(index, dtype=np.int64))]

    def actions_allowed(self, candidates, index=None) -> np.ndarray:
        """Whether the propellant and the rate shield (if on) allow each of C candidate
        actions ((C,) discrete, (C, 6) multidiscrete) for the bodies ``index`` (all by
        default): (n, C) bool (a multidiscrete action is allowed if each axis's choice is)."""
        mask = self.action_masks(index)
        if self.table.mode == "discrete":
            return mask[:, np.asarray(candidates, dtype=np.int64).reshape(-1)]
        candidates = np.asarray(candidates, dtype=np.int64).reshape(-1, len(AXES))
        columns = 3 * np.arange(len(AXES))[None, :] + candidates  # (C, 6)
        return np.all(mask[:, columns], axis=2)

    def rank_deficient(self) -> np.ndarray:
        """Phi's numerical rank is below the parameter count (B,)."""
        return self.sv[:, -1] <= self.spec.rank_tol * self.sv[:, 0]

    def info(self, index) -> dict:
        """The last step's (or reset's) info: of the bodies ``index`` as batched fresh
        arrays, or of one body (an int ``index``) as Python scalars and fresh arrays (the
        single env's), from the one table of entries `INFO_SCALARS` (gathered by one compiled
        call) and the per-body arrays."""
        one = isinstance(index, (int, np.integer))
        at = np.array([index], dtype=np.int64) if one else np.asarray(index, dtype=np.int64)
        values = np.empty((at.size, len(INFO_SCALARS)))
        _info_scalars(self.state, at, values)
        allowed = values[:, _ALLOWED].astype(np.int64)
        if self.table.mode == "discrete":
            mask = self.table.requested_jets[None, :] <= allowed[:, None]
        else:
            ok = self._axis_jets[None, :] <= allowed[:, None]
            mask = np.stack([np.ones_like(ok), ok, ok], axis=-1).reshape(at.size, 18)
        if self.shield is not None:
            mask &= self.shield_masks(at)
        present = self._info_present
        if one:
            row = values[0].tolist()
            info = {key: kind(row[j]) for j, (key, kind, _) in present}
            b = int(index)
            arrays = (self.theta_hat[b].copy(), self.theta_sd[b].copy(), self.theta_true[b].copy())
            mask = mask[0]
        else:
            info = {key: values[:, j].astype(kind) for j, (key, kind, _) in present}
            arrays = (self.theta_hat[at], self.theta_sd[at], self.theta_true[at])
        info["estimate"], info["estimate_sd"], info["true_theta"] = arrays
        info["action_mask"] = mask
        if self.shield is not None:
            info["shielded"] = bool(self.shielded[at[0]]) if one else self.shielded[at]
        if self.params.posterior:
            info.update(self._posterior_info(at, one))
        return info

    def _posterior_info(self, at: np.ndarray, one: bool) -> dict:
        """The posterior bounds' info entries of the bodies ``at``: `POSTERIOR_INFO_KEYS`'s
        figures (percent; posterior_R in the full env) and ``posterior_rank``."""
        figures, rank = self.information.posterior[at], self.information.posterior_rank[at]
        keys = POSTERIOR_INFO_KEYS if self.spec.estimate_com else POSTERIOR_INFO_KEYS_INERTIA
        columns = [POSTERIOR_FIGURES.index(key) for key in keys]
        if one:
            values = figures[0].tolist()
            out = {key: values[c] for key, c in zip(keys, columns, strict=True)}
            out["posterior_rank"] = int(rank[0])
            return out
        out = {key: figures[:, c] for key, c in zip(keys, columns, strict=True)}
        out["posterior_rank"] = rank
        return out

    def info_one(self, b: int) -> dict:
        """Body ``b``'s `info` (Python scalars and fresh arrays)."""
        return self.info(int(b))

    def recording(self, b: int) -> EpisodeRecording:
        """Body ``b``'s episode so far: its gyro samples, commands and true plant (the
        params must keep the record)."""
        if not self.params.record:
            raise ValueError("this engine keeps no record of its episodes (params.record)")
        steps = int(self.steps[b])
        k = self.samples_per_step
        measured = np.concatenate(
            [self.initial_sample[b][None], self.record.samples[b, :steps].reshape(-1, 3)]
        )
        commands = np.repeat(self.record.commands[b, :steps], k, axis=0)  # per sample
        true = np.repeat(self.record.true_commands[b, :steps], k, axis=0)
        return EpisodeRecording(
            measured=measured,
            moment_origin=commands[:, 0].copy(),
            force=commands[:, 1].copy(),
            inertia=self.inertia[b].copy(),
            com=self.com[b].copy(),
            dt=self.gyro.dt,
            noise_sd=self.gyro.noise_sd,
            n_substeps=self.params.n_substeps,
            estimate_com=self.spec.estimate_com,
            true_moment_origin=true[:, 0].copy(),
            true_force=true[:, 1].copy(),
            errors=self.errors[b],
        )
