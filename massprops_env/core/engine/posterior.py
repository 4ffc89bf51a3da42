"""The running posterior (Van Trees) bound inside the engine: each body's
`running_posterior.BodyPosterior` as views into `state.InformationState`, the tables and
state the posterior needs, and the one interval advance that the step kernel (on the true
plant) and the planner's nominal twins (`planning`) both run.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from massprops_env.core.engine.params import EpisodeParams
from massprops_env.core.engine.state import N_GROUPS, InformationState
from massprops_env.core.information.posterior import POSTERIOR_FIGURES
from massprops_env.core.information.running_posterior import (
    BodyPosterior,
    IntervalSamples,
    PosteriorWork,
    PriorSettings,
    ResponseUnits,
    UnitTables,
    interval_posterior,
    new_posterior_work,
    open_units,
    response_units,
    unit_ranks,
)
from massprops_env.core.physics.dynamics import (
    Integration,
    RigidBody,
    VariationalState,
    rk4_sensitivity_samples,
)

CALIBRATION_UNKNOWNS = 12
"""The posterior's unknowns of the gyro (its matrix G, 9, and its bias, 3)."""
INTERVAL_COLUMNS = 6
"""Columns the sensitivity integrator carries beside the parameters' with the posterior
followed: the interval's unit response Y (3) and the rates' transition Phi (3)."""


@njit(cache=True, inline="always")
def posterior_unknowns(n_slots, n_theta):
    """The posterior's unknowns at most: the gyro's, 3 per slot and the ``n_theta`` mass
    properties (`running_posterior.new_posterior_work`'s ``n_phi``)."""
    return CALIBRATION_UNKNOWNS + 3 * n_slots + n_theta


@njit(cache=True, inline="always")
def posterior_work(n_theta, samples, n_slots):
    """`running_posterior.PosteriorWork` for bodies with ``n_theta`` mass properties over
    intervals of ``samples`` gyro samples and ``n_slots`` slots."""
    return new_posterior_work(
        n_theta + INTERVAL_COLUMNS, samples, n_slots, posterior_unknowns(n_slots, n_theta)
    )


@njit(cache=True, inline="always")
def body_posterior(information, b):
    """Body ``b``'s `running_posterior.BodyPosterior` (views into the
    `state.InformationState` ``information``)."""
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


class IntervalPlant(NamedTuple):
    """The plant an interval is flown on: its inertia and inverse, kg m^2 (3, 3), and its
    gyro matrix G (3, 3)."""

    inertia: np.ndarray
    inertia_inv: np.ndarray
    gyro_matrix: np.ndarray


class IntervalBuffers(NamedTuple):
    """An interval's outputs and scratch: the rates after each sample (K, 3) rad/s, the
    sensitivity rows (n, 3K) and the integrator's scratch (4, 3, n + 3)."""

    rates: np.ndarray
    rows: np.ndarray
    scratch: np.ndarray


class PosteriorStep(NamedTuple):
    """How an interval is added to the running posterior: its `dynamics.Integration`, 3 if
    the c.m. is estimated else 0, the `running_posterior.UnitTables`, `PriorSettings` and
    `PosteriorWork`, and how many gyro samples each integrated sample stands for."""

    integration: Integration
    n_com: int
    units: UnitTables
    prior: PriorSettings
    work: PosteriorWork
    weight: float


@njit(cache=True)
def advance_posterior(w, information, b, set_index, plant, held, buffers, step):
    """Advance body ``b`` (rates ``w`` (3,), in place) over one interval of
    ``buffers.rates.shape[0]`` samples under the `dynamics.Held` jets ``held``, jet set
    ``set_index`` fired (-1 coast), on the `IntervalPlant` ``plant``: its rates with the
    sensitivities of the parameters, of the interval's unit response Y and of its transition
    Phi (restarted here: Y = 0, Phi = I, held as I Phi) into ``buffers``, and the running
    posterior's sums (`running_posterior.interval_posterior`) under the `PosteriorStep`
    ``step``."""
    post = body_posterior(information, b)
    open_units(post, set_index, step.units.set_units)
    momentum = information.sens_momentum[b]
    n_theta = information.fisher.shape[1]
    inertia = plant.inertia
    for r in range(3):
        for c in range(3):
            momentum[r, n_theta + c] = 0.0
            momentum[r, n_theta + 3 + c] = inertia[r, c]
    rk4_sensitivity_samples(
        VariationalState(w, momentum),
        RigidBody(inertia, plant.inertia_inv),
        held,
        step.integration,
        step.n_com,
        buffers.rates,
        buffers.rows,
        buffers.scratch,
    )
    interval_posterior(
        IntervalSamples(buffers.rows, buffers.rates, step.weight),
        plant.gyro_matrix,
        n_theta,
        set_index,
        step.units,
        step.prior,
        post,
        step.work,
    )


def posterior_units(params: EpisodeParams, table) -> ResponseUnits | None:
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


def posterior_tables(units: ResponseUnits | None, params: EpisodeParams) -> dict:
    """`state.StepTables`' posterior fields of ``units`` (empty when None)."""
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


def information_state(params: EpisodeParams, b: int, units: ResponseUnits | None):
    """The `state.InformationState` of B = ``b`` bodies (see its docstring for the shapes)."""
    q = params.estimator.n_params if params.track_information else 0
    on = units is not None
    n_units = units.n_units if on else 0
    n_sets = units.n_sets if on else 0
    slots = n_units + int(params.priors.torque > 0) if on else 0
    width = q + 3 * slots if on else 0
    return InformationState(
        sens_momentum=np.zeros((b, 3, q + INTERVAL_COLUMNS if on else q)),
        sens=np.zeros((b, 3, q)),
        fisher=np.zeros((b, q, q)),
        crlb=np.full((b, N_GROUPS), np.inf),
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
        posterior=np.full((b, len(POSTERIOR_FIGURES)), np.inf),
        posterior_rank=np.zeros(b, dtype=np.int64),
    )
