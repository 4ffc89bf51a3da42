"""A planner's prediction of the posterior (Van Trees) bound: nominal twins of the env's bodies
that carry the running posterior of `running_posterior`, advanced under candidate commands.

A twin is the nominal plant (Table 2's inertia, c.m. and jets, no calibration error) from
rest, flown under the commands its env fired, with the same running sums the env's step
keeps for the true plant (`state.InformationState`'s posterior arrays): so its bound is
what the data so far would bound if the plant were nominal. A planner copies the twins once
per candidate command (`repeat_twins`), advances each copy over the interval under its
command and over the coast to the episode's end (`advance_twins`, the coast sampled sparsely,
each sample standing for ``weight`` gyro samples), and scores the copies' bounds
(`twin_figures`). Nothing here reads the true plant or the true rates.

A weak Gaussian prior on the mass properties themselves (relative SD ``prior_sd`` of each
group's norm, added to the sums' inertia and c.m. block by `restart_twins`) keeps J_B
invertible before the data determine the inertia, so that every candidate has a finite
score from the first step, and is weak enough to leave the bound of informative data as it is.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import numpy as np
from numba import njit

from massprops_env.core.engine.posterior import (
    INTERVAL_COLUMNS,
    IntervalBuffers,
    IntervalPlant,
    PosteriorStep,
    advance_posterior,
    body_posterior,
    information_state,
    posterior_tables,
    posterior_units,
    posterior_work,
    set_vectors,
)
from massprops_env.core.engine.state import INERTIA_ENTRIES, InformationState
from massprops_env.core.information.running_posterior import (
    PriorSettings,
    UnitTables,
    posterior_figures,
    restart_posterior,
    unit_factors,
)
from massprops_env.core.physics.dynamics import Held, Integration
from massprops_env.core.world.calibration import Priors, jet_geometry


class TwinModel(NamedTuple):
    """What the twins share: the nominal plant, its jet sets and the priors.

    Attributes:
        theta: the nominal inertia entries (and c.m.) (6 + n_com,), SI units.
        inertia, inertia_inv: the nominal inertia and its inverse, kg m^2 (3, 3).
        slot_set: the jet set each action-table slot [row, jets allowed] fires, -1 coast (A, 5).
        set_moment, set_force: each jet set's nominal moment about the nominal c.m., N m, and
            net force, N (S, 3).
        units: `running_posterior.UnitTables`; prior: `running_posterior.PriorSettings`.
        theta_prior: the information the mass-property prior adds to the sums' diagonal,
            noise_var / (prior_sd |group|)^2 (6 + n_com,).
    """

    theta: np.ndarray
    inertia: np.ndarray
    inertia_inv: np.ndarray
    slot_set: np.ndarray
    set_moment: np.ndarray
    set_force: np.ndarray
    units: UnitTables
    prior: PriorSettings
    theta_prior: np.ndarray


class Twins(NamedTuple):
    """B twins: their rates (B, 3), rad/s, and their `state.InformationState` (the
    sensitivity integrator's state and the running posterior)."""

    w: np.ndarray
    information: InformationState


def make_twins(
    params, table, priors: Priors, prior_sd: float, batch: int
) -> tuple[TwinModel, Twins]:
    """The `TwinModel` of episodes ``params`` (`params.EpisodeParams`) with action ``table``
    (`jet_select.ActionTable`) under ``priors``, and ``batch`` twins at rest. Raises
    ValueError if no prior is nonzero or ``prior_sd`` is not positive."""
    if not priors.any:
        raise ValueError("the posterior planner needs priors on the calibration (some nonzero SD)")
    if not (np.isfinite(prior_sd) and prior_sd > 0):
        raise ValueError(f"prior_sd={prior_sd!r}: must be positive")
    params = dataclasses.replace(params, priors=priors, track_information=True)
    units = posterior_units(params, table)
    tables = posterior_tables(units, params)
    nominal = params.model.nominal
    n_com = 3 if params.estimator.estimate_com else 0
    theta = np.asarray(nominal.theta[: 6 + n_com], dtype=float)
    inertia = np.asarray(nominal.inertia, dtype=float)
    geometry = jet_geometry(params.model)
    com = np.asarray(nominal.com, dtype=float)
    set_moment, set_force = set_vectors(
        units, np.cross(geometry.positions, geometry.forces), geometry.forces, com
    )
    noise_var = params.model.gyro.noise_sd**2
    norms = np.array([np.linalg.norm(theta[:6])] * 6 + [np.linalg.norm(theta[6:])] * n_com)
    model = TwinModel(
        theta=theta,
        inertia=inertia,
        inertia_inv=np.linalg.inv(inertia),
        slot_set=np.ascontiguousarray(tables["slot_set"]),
        set_moment=set_moment,
        set_force=set_force,
        units=UnitTables(tables["set_units"], tables["unit_jet_count"], tables["unit_rank"]),
        prior=PriorSettings(
            priors.gyro_scale_error,
            priors.gyro_misalignment,
            priors.gyro_bias,
            priors.torque,
            priors.jet_free,
            noise_var,
            n_com,
        ),
        theta_prior=noise_var / (prior_sd * norms) ** 2,
    )
    information = information_state(params, batch, units)
    information.unit_factor[:] = unit_factors(priors, geometry, com, units.unit_jets)
    information.set_moment[:] = set_moment
    information.set_force[:] = set_force
    twins = Twins(np.zeros((batch, 3)), information)
    restart_twins(twins, model)
    return model, twins


def restart_twins(twins: Twins, model: TwinModel) -> None:
    """Every twin at rest at t_0, its sums holding the sample at rest and the mass-property
    prior."""
    twins.w[:] = 0.0
    twins.information.sens_momentum[:] = 0.0
    _restart(twins.information, model.prior.torque > 0.0, model.theta_prior)


@njit(cache=True)
def _restart(information, torque, theta_prior):
    for b in range(information.posterior_gram.shape[0]):
        post = body_posterior(information, b)
        restart_posterior(post, torque)
        for i in range(theta_prior.shape[0]):
            post.gram[i, i] += theta_prior[i]


def repeat_twins(twins: Twins, repeats: int) -> Twins:
    """Each twin ``repeats`` times in a row (one copy per candidate)."""
    return Twins(
        np.repeat(twins.w, repeats, axis=0),
        InformationState(*(np.repeat(a, repeats, axis=0) for a in twins.information)),
    )


def advance_twins(
    twins: Twins,
    model: TwinModel,
    set_index: np.ndarray,
    samples: np.ndarray,
    dt: float,
    n_substeps: int,
    weight: float = 1.0,
) -> np.ndarray:
    """Advance every twin by its ``samples`` (B,) samples of ``dt`` s (``n_substeps`` RK4
    steps each) under jet set ``set_index`` (B,) (-1: coast), each sample counted ``weight``
    times in the sums. Returns each twin's peak |w| over them, rad/s (B,)."""
    peak = np.zeros(twins.w.shape[0])
    _advance(
        twins,
        model,
        np.ascontiguousarray(set_index, dtype=np.int64),
        np.ascontiguousarray(samples, dtype=np.int64),
        Integration(float(dt), int(n_substeps)),
        float(weight),
        peak,
    )
    return peak


@njit(cache=True)
def _advance(twins, model, set_index, samples, integration, weight, peak):
    w, information = twins.w, twins.information
    n_theta = model.theta.shape[0]
    n = n_theta + INTERVAL_COLUMNS
    most = max(samples.max(), 1) if samples.shape[0] > 0 else 1
    step = PosteriorStep(
        integration,
        n_theta - INERTIA_ENTRIES,
        model.units,
        model.prior,
        posterior_work(n_theta, most, information.slot_state.shape[1]),
        weight,
    )
    plant = IntervalPlant(model.inertia, model.inertia_inv, np.eye(3))
    zero = np.zeros(3)
    forcing = np.eye(3)
    scratch = np.empty((4, 3, n + 3))
    for b in range(w.shape[0]):
        k = samples[b]
        if k <= 0:
            continue
        s = set_index[b]
        held = (
            Held(model.set_moment[s], model.set_force[s], forcing)
            if s >= 0
            else Held(zero, zero, forcing)
        )
        rates = np.empty((k, 3))
        buffers = IntervalBuffers(rates, np.empty((n, 3 * k)), scratch)
        advance_posterior(w[b], information, b, s, plant, held, buffers, step)
        top = 0.0
        for i in range(k):
            top = max(top, np.sqrt(rates[i, 0] ** 2 + rates[i, 1] ** 2 + rates[i, 2] ** 2))
        peak[b] = top


def twin_figures(twins: Twins, model: TwinModel) -> np.ndarray:
    """Every twin's posterior bounds now: `information.POSTERIOR_FIGURES`, percent (B, 4)."""
    _figures(twins.information, model)
    return twins.information.posterior.copy()


@njit(cache=True)
def _figures(information, model):
    work = posterior_work(model.theta.shape[0], 1, information.slot_state.shape[1])
    for b in range(information.posterior_gram.shape[0]):
        posterior_figures(
            body_posterior(information, b),
            model.theta,
            model.inertia_inv,
            model.units,
            model.prior,
            work,
        )
