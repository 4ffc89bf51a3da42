"""The step kernel's state: named groups of arrays and scalars (`typing.NamedTuple`, which
numba compiles as structs), each defined once here and built once by `batch.EpisodeBatch`:

- `StepConsts`: the typed constants of the episodes (floats, ints and real booleans), with
  the estimator's settings, the reward's weights and the flags of the true plant's errors;
- `StepTables`: what every body shares: the action table (moment, force and jets by action
  and budget), the estimator's `lse.RowLayout` and reduction, the parameter scales;
- `BodyState`: each body's true plant (inertia, c.m., the episode's gyro noise) and its
  motion and score so far;
- `lse.EstimatorState`: each body's running regressor sums and square-root information
  factor;
- `Estimates`: each body's solved estimate, its SDs, cond(Phi) and errors;
- `InformationState`: each body's sensitivities, Fisher information and bounds (empty
  arrays unless the information is tracked);
- `TruthState`: each body's true jets, gyro matrix and disturbance torque (the errors the
  estimators are not told; empty or identity unless on);
- `RecordState`: each body's whole episode of gyro samples and commands (empty unless kept);
- `StepOutputs`: what a step returns: reward, end flags, jets fired, observation, and the
  interval's gyro samples.

`KernelGroups` holds the nine in the order the kernels take them, and `EngineState` wraps
them in one compiled struct. Every per-body array has the bodies on its leading axis. The
columns of the small per-body arrays are named by the index constants below.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba.core import types
from numba.experimental import structref

from massprops_env.core.engine.params import EpisodeParams
from massprops_env.core.estimation.lse import (
    COND_CAP,
    EstimatorSpec,
    EstimatorState,
    RowLayout,
    RowSettings,
    reduction_matrix,
    row_layout,
)
from massprops_env.core.estimation.sqrt_information import SolveSettings
from massprops_env.core.information.running_posterior import (
    PosteriorWork,
    PriorSettings,
    UnitTables,
)
from massprops_env.core.physics.params import INERTIA_PARAMETER_NAMES
from massprops_env.core.physics.safer import MAX_JETS_PER_CYCLE, SaferModel
from massprops_env.core.world.calibration import Priors

INERTIA_ENTRIES = len(INERTIA_PARAMETER_NAMES)
"""The inertia's entries lead every parameter vector; the c.m.'s (if estimated) follow."""

# Columns of `StepOutputs.flags`.
FLAG_RATE_LIMIT = 0
"""The interval passed the rate limit (the episode terminates)."""
FLAG_TIME_UP = 1
"""The episode's last interval, within the rate limit (it is truncated)."""
FLAG_REFUSED = 2
"""The propellant left allowed fewer jets than the action asked for."""
FLAG_DROPPED = 3
"""The jet-select logic dropped part of the command."""
N_FLAGS = 4

# Columns of `BodyState.score`: the quantities the reward differences, as rewarded.
SCORE_COND = 0
"""Capped log10 cond(Phi)."""
SCORE_ERROR = 1
"""Clipped log10 eps (mean over the estimated groups)."""
SCORE_BOUND = 2
"""Clipped log10 of the tracked bound (Cramér–Rao or posterior)."""
N_SCORES = 3

# Columns of `Estimates.status` (as the estimator's ``solve_body`` writes them).
STATUS_RETAINED = 0
"""The information retained by the bias compensation."""
STATUS_COMPENSATED = 1
"""1 when the compensated solution was used."""
N_STATUS = 2

# Rows of `BodyState.rates_obs`.
RATES_LAST = 0
RATES_MEAN = 1
N_RATES_OBSERVED = 2

# Columns of `Estimates.eps` and `InformationState.crlb`, and `StepTables.info_group`'s values.
GROUP_INERTIA = 0
GROUP_COM = 1
N_GROUPS = 2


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
        reward_information: the reward is on the Cramér–Rao bound ("crlb" mode).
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
    """Each body's solved estimate (leading axis B): theta_hat and its SDs theta_sd (B, P)
    (kg m^2, m), Phi's singular values (B, p), cond(Phi) (B,), [information retained,
    compensated used] (B, 2), and eps [inertia, c.m.] percent (B, 2)."""

    theta_hat: np.ndarray
    theta_sd: np.ndarray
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
    """What `kernel.step_chunk` steps its bodies in (`kernel.new_step_work`): the
    estimator's settings and layout (from `StepConsts` and `StepTables`) and the interval's
    buffers: the estimator's commands held over each sample (K, 3), its window (K,) (all rows
    enter), an empty full-row output (0, P+1), the rows' block (p+1, K), and the rates (K, 3)
    and sensitivity rows (n, 3K) of the tracked information; the posterior's
    `running_posterior.PriorSettings`, `running_posterior.UnitTables` and
    `running_posterior.PosteriorWork` (empty when off). Scratch: every body's step rewrites
    the buffers it reads."""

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


class KernelGroups(NamedTuple):
    """The nine groups the compiled step takes, in this order (the one list of them)."""

    consts: StepConsts
    tables: StepTables
    body: BodyState
    estimator: EstimatorState
    estimates: Estimates
    information: InformationState
    truth: TruthState
    record: RecordState
    out: StepOutputs


@structref.register
class EngineStateType(types.StructRef):
    """numba's type of `EngineState`."""

    def preprocess_fields(self, fields):
        return tuple((name, types.unliteral(typ)) for name, typ in fields)


class EngineState(structref.StructRefProxy):
    """A batch's `KernelGroups` in one compiled struct (field ``groups``), with the serial
    step's `StepWork` (field ``work``): the kernels take it as one argument, so that a call
    from Python unboxes one pointer instead of every group's arrays, and a parallel loop can
    take it (numba's parallel loops take no nested tuples; the functions they call read
    ``state.groups``). The arrays are the groups' own: the Python side reads and writes them
    through the groups."""

    def __new__(cls, groups: KernelGroups, work: StepWork):
        return structref.StructRefProxy.__new__(cls, groups, work)


structref.define_proxy(EngineState, EngineStateType, ["groups", "work"])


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
        information=params.track_information,
        estimate_com=spec.estimate_com,
        compensate=spec.compensate_bias,
        noise_var=spec.noise_sd**2,
        rank_tol=spec.rank_tol,
        trust_threshold=spec.trust_threshold,
        reward_information=reward.mode == "crlb",
        posterior=params.posterior,
        reward_posterior=reward.mode == "posterior",
        prior_gyro_scale=priors.gyro_scale_error,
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


def per_body(array, batch: int) -> bool:
    """``array`` is a per-body array of a batch of ``batch`` bodies."""
    return isinstance(array, np.ndarray) and array.ndim >= 1 and array.shape[0] == batch


def theta_scale(model: SaferModel, spec: EstimatorSpec) -> np.ndarray:
    """Each estimated parameter's nominal group norm (P,): estimates are observed relative to
    it."""
    n_params = spec.n_params
    theta_nominal = model.nominal.theta[:n_params]
    scale = np.full(n_params, np.linalg.norm(theta_nominal[:INERTIA_ENTRIES]))
    if spec.estimate_com:
        scale[INERTIA_ENTRIES:] = np.linalg.norm(theta_nominal[INERTIA_ENTRIES:])
    return scale


def step_tables(params: EpisodeParams, table, posterior_fields: dict) -> StepTables:
    """The `StepTables` of ``params`` with the action ``table`` (`jet_select.ActionTable`)
    and the posterior's fields (`posterior.posterior_tables`)."""
    spec = params.estimator
    layout = row_layout(spec)
    n_com = spec.n_params - INERTIA_ENTRIES
    return StepTables(
        moment_origin=table.moment_origin,
        force=table.force,
        n_jets=table.n_jets,
        requested=table.requested_jets,
        free_idx=layout.free_idx,
        known_idx=layout.known_idx,
        chi_exponents=layout.chi_exponents,
        chi_coefficients=layout.chi_coefficients,
        reduction=reduction_matrix(spec, np.zeros((1, 0)))[0],
        theta_scale=theta_scale(params.model, spec),
        info_group=np.array(
            [GROUP_INERTIA] * INERTIA_ENTRIES + [GROUP_COM] * n_com, dtype=np.int64
        ),
        **posterior_fields,
    )


def body_state(params: EpisodeParams, b: int) -> BodyState:
    """The `BodyState` of B = ``b`` bodies, all zero."""
    k = params.samples_per_step
    return BodyState(
        inertia=np.zeros((b, 3, 3)),
        inertia_inv=np.zeros((b, 3, 3)),
        com=np.zeros((b, 3)),
        theta_true=np.zeros((b, params.estimator.n_params)),
        noise=np.zeros((b, params.max_steps, k, 3)),
        w=np.zeros((b, 3)),
        steps=np.zeros(b, dtype=np.int64),
        jet_seconds=np.zeros(b),
        peak_rate=np.zeros(b),
        score=np.zeros((b, N_SCORES)),
        rates_obs=np.zeros((b, N_RATES_OBSERVED, 3)),
    )


def initial_estimates(spec: EstimatorSpec, b: int) -> Estimates:
    """The `Estimates` of B = ``b`` bodies before any data: zero, cond(Phi) at its cap and
    100 % off."""
    n_params, p = spec.n_params, len(spec.free_idx)
    return Estimates(
        theta_hat=np.zeros((b, n_params)),
        theta_sd=np.zeros((b, n_params)),
        sv=np.zeros((b, p)),
        cond=np.full(b, COND_CAP),
        status=np.zeros((b, N_STATUS)),
        eps=np.full((b, N_GROUPS), 100.0),
    )


def truth_state(params: EpisodeParams, b: int, n_actions: int) -> TruthState:
    """The `TruthState` of B = ``b`` bodies, no errors yet (the jets' table is per body only
    when the jets err: ``n_actions`` rows, else none)."""
    rows = n_actions if params.errors.jets else 0
    return TruthState(
        true_moment=np.zeros((b, rows, MAX_JETS_PER_CYCLE + 1, 3)),
        true_force=np.zeros((b, rows, MAX_JETS_PER_CYCLE + 1, 3)),
        gyro_matrix=np.broadcast_to(np.eye(3), (b, 3, 3)).copy(),
        torque=np.zeros((b, 3)),
    )


def record_state(params: EpisodeParams, b: int) -> RecordState:
    """The `RecordState` of B = ``b`` bodies (empty unless the params keep the record)."""
    kept = params.max_steps if params.record_episode else 0
    k = params.samples_per_step
    return RecordState(
        samples=np.zeros((b, kept, k, 3)),
        commands=np.zeros((b, kept, 2, 3)),
        true_commands=np.zeros((b, kept, 2, 3)),
    )


def step_outputs(params: EpisodeParams, b: int, obs_size: int) -> StepOutputs:
    """The `StepOutputs` of B = ``b`` bodies with observations of ``obs_size`` entries."""
    return StepOutputs(
        reward=np.zeros(b),
        flags=np.zeros((b, N_FLAGS), dtype=np.bool_),
        fired=np.zeros(b, dtype=np.int64),
        obs=np.zeros((b, obs_size), dtype=np.float32),
        samples=np.zeros((b, params.samples_per_step, 3)),
    )
