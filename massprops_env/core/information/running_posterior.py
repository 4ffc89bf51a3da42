"""The posterior (Van Trees) bounds as an episode runs: what the env's step keeps per body,
and the four figures of `posterior.POSTERIOR_FIGURES` from it every decision interval. Used by
the engine's step (`engine.kernel`, `engine.posterior`, `engine.state`, `engine.batch`) and
`engine.planning` (the planner's twins and lookahead).

The bound is that of `posterior.posterior` (read the `data` and `posterior` module
docstrings: the calibrated output-error model, J_B = F + P, the Schur complement over the
calibration): at the true plant and the episode's true calibration, under the priors
`calibration.Priors`, with the jets fired so far free. Two exact rewritings make it cheap
enough to follow every step.

Response units, and a few integrated columns per interval
---------------------------------------------------------
Every jet parameter p of jet j forces the moment by the constant g_p = (r_j - R) x dF_j/dp
while j fires (`calibration.jet_forcing`), so its sensitivity is psi_u g_p, psi_u = dw/dm_u
(3 x 3) the response of the rates to a unit moment held whenever its *response unit* u is
active (`passes` module docstring). The units here (`ResponseUnits`) are the action
table's jet sets when no two of them share a jet (the discrete table: its 12 commands fire
disjoint jets, so a couple's two jets share one unit and its three columns), else the jets
themselves (the multidiscrete table, whose jet sets overlap and of which an episode may fire
up to one a step). A constant disturbance torque is one more unit, active always.

Within one decision interval the command, hence the forcing, is held. The RK4 of the
variational equations is affine in its state, so every unit's response over the interval is

    psi_u(t_k) = Phi(t_k) psi_u(t_s) + a_u Y(t_k),

with Phi the rates' sensitivity to their value at the interval's start t_s (identity there,
no forcing) and Y the response to a unit moment held from t_s (zero there, forcing the
identity), both integrated by the same RK4 (`dynamics.rk4_sensitivity_samples`) beside the
inertia's (and c.m.'s) own columns; a_u is 1 for the active units (the torque and the fired
jet set's), else 0. So the step integrates 6 + n_com + 6 columns whatever the number of units,
adds their (gyro-matrix weighted) Gram and output-side sums over the interval (the basis
sums), and maps those onto the per-unit sums with each unit's 6 x 3 coefficients [a_u I;
psi_u(t_s)] (`interval_posterior`): the running `sums.InformationSums` of the columns
psi = [inertia | c.m. | torque | 3 per fired unit] (in order of first firing).

The calibration in the units' moment space
------------------------------------------
The data depend on unit u's jet parameters only through its moment error mu_u = sum_p g_p nu_p,
whose prior is N(0, K_u), K_u = sum_{j in u} (s_s^2 g_s g_s^T + s_a^2 (g_a1 g_a1^T + g_a2 g_a2^T))
(the note's covariance of a command's moment error). With mu_u = W_u z_u, W_u W_u^T = K_u
(`unit_factors`), z_u ~ N(0, I_3), the posterior of (theta, z) is the marginal of the posterior
of (theta, jet parameters): the same J_B^-1 on the inertia and c.m., and on every fired command's
I^-1 m (its jets enter through mu only). The gyro matrix and bias are scaled by their prior SDs
the same way, so that every nuisance parameter has the unit prior. The bound is then taken
(`posterior_figures`) over

    phi = [D / s_D (9) | b / s_b (3) | z_torque (3) | z_u (3 per fired unit) | theta (6 or 9)],

J_B(phi) = T^T Gamma T / s^2 + diag(1 .. 1, 0 .. 0), with Gamma the extended Gram of the sums
(`sums` module docstring) and T the map from phi to the extended columns: 12 + 3 (1 +
units) + 6 or 9 unknowns instead of 21 + 3 per jet (57 against 75 for the discrete table's 12
commands with the torque). One Cholesky factor with theta last gives the inertia's (and c.m.'s)
covariance from its trailing block (the Schur complement), and each fired command's I^-1 m
bound by one forward substitution. Singular information (the inertia not yet determined) is
reported as rank (counted in the calibrated model's parameters, `posterior.posterior`'s
``rank``) and infinity, never NaN.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from massprops_env.core.information.fisher import FISHER_RANK_TOL
from massprops_env.core.information.linalg import cholesky_in_place, pivoted_rank
from massprops_env.core.information.passes import jet_forcing_at
from massprops_env.core.information.posterior import (
    com_lever,
    inertia_bound_figures,
    inertia_lever,
)
from massprops_env.core.world.calibration import JetGeometry, Priors

UNIT_KINDS = ("jet sets", "jets")
"""What a response unit stands for: one of the action table's jet sets, or one jet."""


@dataclass(frozen=True, eq=False)
class ResponseUnits:
    """The response units of an action table and the jet sets its slots fire.

    Attributes:
        kind: "jet sets" (the table's jet sets are disjoint: each is a unit) or "jets".
        slot_set: the jet set each table slot [action row, jets allowed] fires, -1 for coast
            (A, 5) int64.
        set_jets: the jets of each jet set, 0/1 (S, n_jets).
        set_units: the units each jet set activates, 0/1 (S, U).
        unit_jets: the jets each unit stands for, 0/1 (U, n_jets).
    """

    kind: str
    slot_set: np.ndarray
    set_jets: np.ndarray
    set_units: np.ndarray
    unit_jets: np.ndarray

    @property
    def n_units(self) -> int:
        return self.unit_jets.shape[0]

    @property
    def n_sets(self) -> int:
        return self.set_jets.shape[0]


def response_units(jet_mask: np.ndarray) -> ResponseUnits:
    """The `ResponseUnits` of an action table's ``jet_mask`` (A, 5, n_jets) 0/1
    (`jet_select.ActionTable.jet_mask`): its distinct non-empty jet sets in order of first
    appearance; the sets themselves as units if no two share a jet, else the jets."""
    mask = np.asarray(jet_mask) > 0.5
    n_jets = mask.shape[-1]
    slot_set = np.full(mask.shape[:2], -1, dtype=np.int64)
    sets: dict[tuple[int, ...], int] = {}
    for row in range(mask.shape[0]):
        for allowed in range(mask.shape[1]):
            key = tuple(int(j) for j in np.flatnonzero(mask[row, allowed]))
            if key:
                slot_set[row, allowed] = sets.setdefault(key, len(sets))
    set_jets = np.zeros((len(sets), n_jets))
    for key, s in sets.items():
        set_jets[s, list(key)] = 1.0
    disjoint = bool(np.all(set_jets.sum(axis=0) <= 1.0))
    if disjoint:
        return ResponseUnits("jet sets", slot_set, set_jets, np.eye(len(sets)), set_jets.copy())
    used = np.flatnonzero(set_jets.sum(axis=0) > 0)
    unit_jets = np.zeros((used.size, n_jets))
    unit_jets[np.arange(used.size), used] = 1.0
    return ResponseUnits("jets", slot_set, set_jets, set_jets[:, used].copy(), unit_jets)


def unit_factors(
    priors: Priors, geometry: JetGeometry, com: np.ndarray, unit_jets: np.ndarray
) -> np.ndarray:
    """W_u (U, 3, 3) with W_u W_u^T = K_u, the prior covariance of unit u's moment error
    about the c.m. ``com`` (m), N^2 m^2 (module docstring): K_u's eigenvectors scaled by the
    square roots of its eigenvalues, the largest first (a zero one, along a single jet's
    lever arm, gives a zero column: that direction of the moment is known exactly, and
    `unit_ranks` leaves it out)."""
    sd = np.array([priors.thrust_error, priors.jet_misalignment, priors.jet_misalignment])
    out = np.empty((np.asarray(unit_jets).shape[0], 3, 3))
    _unit_factors(
        geometry, np.asarray(com, dtype=float), sd, np.ascontiguousarray(unit_jets, float), out
    )
    return out


@njit(cache=True)
def _unit_factors(geometry, com, sd, unit_jets, out):
    """`unit_factors` compiled (one body's reset): K_u summed jet by jet from the forcing
    (`passes.jet_forcing_at`), then its eigenvectors, largest first."""
    n_jets = unit_jets.shape[1]
    forcing = np.empty((n_jets, 3, 3))
    jet_forcing_at(geometry, com, forcing)
    for u in range(unit_jets.shape[0]):
        k = np.zeros((3, 3))
        for j in range(n_jets):
            if unit_jets[u, j] == 0.0:
                continue
            for p in range(3):
                var = sd[p] * sd[p]
                for r in range(3):
                    for c in range(3):
                        k[r, c] += var * forcing[j, p, r] * forcing[j, p, c]
        values, vectors = np.linalg.eigh(k)  # ascending
        for c in range(3):
            root = math.sqrt(max(values[2 - c], 0.0))
            for r in range(3):
                out[u, r, c] = vectors[r, 2 - c] * root


class UnitTables(NamedTuple):
    """The response units as the compiled bound takes them (`ResponseUnits`).

    Attributes:
        set_units: the units each jet set activates, 0/1 (S, U).
        unit_jet_count: the jets of each unit (U,).
        unit_rank: the rank of each unit's moment-error covariance K_u: the unknowns z_u it
            needs (`unit_ranks`) (U,).
    """

    set_units: np.ndarray
    unit_jet_count: np.ndarray
    unit_rank: np.ndarray


def unit_ranks(priors: Priors, unit_jets: np.ndarray) -> np.ndarray:
    """The rank of each unit's K_u at any c.m. (U,): a jet's moment error has none along its
    lever arm, so its own rank is at most 2 (1 with a thrust prior alone), and a unit of n
    jets has at most min(3, n x that); `unit_factors` puts those columns first."""
    per_jet = min(2, priors.jet_free)
    jets = np.asarray(unit_jets).sum(axis=1).astype(np.int64)
    return np.minimum(3, jets * per_jet).astype(np.int64)


class PriorSettings(NamedTuple):
    """The priors and the noise as the compiled bound takes them.

    Attributes:
        gyro_scale_error, gyro_misalignment: prior SDs of D's diagonal and off-diagonal entries.
        bias: prior SD of each gyro bias, rad/s.
        torque: prior SD of each axis's constant torque, N m.
        jet_free: free parameters per fired jet (3, or fewer with a zero SD).
        noise_var: the gyro's noise variance, rad^2/s^2.
        n_com: 3 if the c.m. is a parameter, else 0.
    """

    gyro_scale_error: float
    gyro_misalignment: float
    bias: float
    torque: float
    jet_free: int
    noise_var: float
    n_com: int


class BodyPosterior(NamedTuple):
    """One body's running posterior (views into the env's per-body arrays).

    Attributes:
        gram, rate_cross, sens_sum, rate_gram, rate_sum: the running sums of the columns psi
            (`sums.InformationSums`; Q = 6 + n_com + 3 x slots columns allocated).
        count: samples summed (1,) (the sample at rest counts).
        slot_state: psi of each slot at the current time (slots, 3, 3).
        slot_unit: the unit of each slot, -1 for the torque (slots,).
        unit_slot: the slot of each unit, -1 before it first fires (U,).
        n_slots: slots in use (1,).
        unit_factor: W_u of every unit (U, 3, 3) (`unit_factors`).
        set_fired: the jet sets fired so far (S,) bool.
        set_moment: each jet set's true moment about the true c.m., N m (S, 3).
        set_force: its true net force, N (S, 3).
        figures: receives `posterior.POSTERIOR_FIGURES`, percent (4,).
        rank: receives the rank of J_B (1,).
    """

    gram: np.ndarray
    rate_cross: np.ndarray
    sens_sum: np.ndarray
    rate_gram: np.ndarray
    rate_sum: np.ndarray
    count: np.ndarray
    slot_state: np.ndarray
    slot_unit: np.ndarray
    unit_slot: np.ndarray
    n_slots: np.ndarray
    unit_factor: np.ndarray
    set_fired: np.ndarray
    set_moment: np.ndarray
    set_force: np.ndarray
    figures: np.ndarray
    rank: np.ndarray


class PosteriorWork(NamedTuple):
    """Scratch of the running posterior, built once per chunk of bodies.

    Attributes:
        gs: G S of the interval's samples by output axis (n, 3, K), n = 6 + n_com + 6
            integrated columns; rates_t: the interval's rates by axis (3, K).
        gram: the interval's Gram of G S (n, n).
        rate_cross, sens_sum: the interval's output-side sums of G S (9, n), (3, n).
        slot_terms: each slot's basis Gram times its coefficients (slots, 6, 3).
        active: 1 for the slots forced over the interval (slots,).
        factors: every slot's W (slots, 3, 3); offsets: where each slot's unknowns start
            among the slots' (slots + 1,).
        jb: J_B in phi (p, p), p = 12 + 3 slots + 6 + n_com at most, then its factor.
        scale: J_B's diagonal scaling (p,).
        block: the inertia's (and c.m.'s) covariance (9, 9).
        inverse: the inverse of the factor's inertia (and c.m.) block, transposed (9, 9).
    """

    gs: np.ndarray
    rates_t: np.ndarray
    gram: np.ndarray
    rate_cross: np.ndarray
    sens_sum: np.ndarray
    slot_terms: np.ndarray
    active: np.ndarray
    factors: np.ndarray
    offsets: np.ndarray
    jb: np.ndarray
    scale: np.ndarray
    block: np.ndarray
    inverse: np.ndarray


@njit(cache=True)
def new_posterior_work(n_integrated, samples, n_slots, n_phi):
    """`PosteriorWork` for ``n_integrated`` columns over ``samples`` samples, ``n_slots``
    slots and ``n_phi`` unknowns (all 0 when off)."""
    return PosteriorWork(
        np.empty((n_integrated, 3, samples)), np.empty((3, samples)),
        np.empty((n_integrated, n_integrated)),
        np.empty((9, n_integrated)), np.empty((3, n_integrated)), np.empty((n_slots, 6, 3)),
        np.empty(n_slots), np.empty((n_slots, 3, 3)), np.empty(n_slots + 1, dtype=np.int64),
        np.empty((n_phi, n_phi)), np.empty(n_phi), np.empty((9, 9)), np.empty((9, 9)),
    )  # fmt: skip


@njit(cache=True)
def restart_posterior(post, torque):
    """A body's running posterior at rest at t_0: sums zero but for the sample at rest (it
    informs the bias), no unit fired, the torque's slot open if ``torque``; figures inf."""
    post.gram[:, :] = 0.0
    post.rate_cross[:, :] = 0.0
    post.sens_sum[:, :] = 0.0
    post.rate_gram[:, :] = 0.0
    post.rate_sum[:] = 0.0
    post.count[0] = 1.0
    post.slot_state[:, :, :] = 0.0
    post.slot_unit[:] = -1
    post.unit_slot[:] = -1
    post.n_slots[0] = 1 if torque else 0
    post.set_fired[:] = False
    post.figures[:] = np.inf
    post.rank[0] = 0


@njit(cache=True)
def open_units(post, set_index, set_units):
    """Mark jet set ``set_index`` (-1: coast) fired and give each of its units that has not
    fired before a slot (its response zero so far)."""
    if set_index < 0:
        return
    post.set_fired[set_index] = True
    for u in range(set_units.shape[1]):
        if set_units[set_index, u] > 0.0 and post.unit_slot[u] < 0:
            s = post.n_slots[0]
            post.unit_slot[u] = s
            post.slot_unit[s] = u
            post.slot_state[s, :, :] = 0.0
            post.n_slots[0] = s + 1


@njit(cache=True)
def _slot_factors(post, torque_sd, unit_rank, factors, offsets) -> int:
    """Every slot's W into ``factors`` (L, 3, 3) (the torque's s_tau I, else its unit's W_u,
    of which the first `unit_rank` columns count) and where its unknowns start among the
    slots' into ``offsets`` (L + 1,); returns their number."""
    at = 0
    for s in range(post.n_slots[0]):
        u = post.slot_unit[s]
        offsets[s] = at
        at += 3 if u < 0 else unit_rank[u]
        for x in range(3):
            for k in range(3):
                if u < 0:
                    factors[s, x, k] = torque_sd if x == k else 0.0
                else:
                    factors[s, x, k] = post.unit_factor[u, x, k]
    offsets[post.n_slots[0]] = at
    return at


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _interval_basis(rows, rates, gyro_matrix, work):
    """G S by output axis into ``work.gs`` (gs[i, r, k] = (G S_k)[r, i], so that every sum
    runs along contiguous samples) and the rates by axis into ``work.rates_t``."""
    n, samples = rows.shape[0], rows.shape[1] // 3
    gs = work.gs
    g00, g01, g02 = gyro_matrix[0, 0], gyro_matrix[0, 1], gyro_matrix[0, 2]
    g10, g11, g12 = gyro_matrix[1, 0], gyro_matrix[1, 1], gyro_matrix[1, 2]
    g20, g21, g22 = gyro_matrix[2, 0], gyro_matrix[2, 1], gyro_matrix[2, 2]
    for i in range(n):
        for k in range(samples):
            s0, s1, s2 = rows[i, 3 * k], rows[i, 3 * k + 1], rows[i, 3 * k + 2]
            gs[i, 0, k] = g00 * s0 + g01 * s1 + g02 * s2
            gs[i, 1, k] = g10 * s0 + g11 * s1 + g12 * s2
            gs[i, 2, k] = g20 * s0 + g21 * s1 + g22 * s2
    rates_t = work.rates_t
    for k in range(samples):
        for c in range(3):
            rates_t[c, k] = rates[k, c]


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _interval_sums(n, samples, weight, work):
    """The interval's Gram and output-side sums of its n basis columns into ``work.gram``,
    ``work.rate_cross`` and ``work.sens_sum``, times ``weight``."""
    gs, rates_t = work.gs, work.rates_t
    gram, cross, ssum = work.gram, work.rate_cross, work.sens_sum
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for r in range(3):
                for k in range(samples):
                    acc += gs[i, r, k] * gs[j, r, k]
            gram[i, j] = acc
            gram[j, i] = acc
        for r in range(3):
            acc, a0, a1, a2 = 0.0, 0.0, 0.0, 0.0
            for k in range(samples):
                v = gs[i, r, k]
                acc += v
                a0 += rates_t[0, k] * v
                a1 += rates_t[1, k] * v
                a2 += rates_t[2, k] * v
            ssum[r, i] = acc
            cross[3 * r, i], cross[3 * r + 1, i], cross[3 * r + 2, i] = a0, a1, a2
    if weight != 1.0:
        for i in range(n):
            for j in range(n):
                gram[i, j] *= weight
            for r in range(3):
                ssum[r, i] *= weight
            for e in range(9):
                cross[e, i] *= weight


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _add_rate_sums(samples, weight, work, post):
    """The interval's sums of the rates alone (and its sample count), times ``weight``, into
    the body's running sums."""
    rates_t = work.rates_t
    for r in range(3):
        if weight == 1.0:
            for k in range(samples):
                post.rate_sum[r] += rates_t[r, k]
        else:
            acc = 0.0
            for k in range(samples):
                acc += rates_t[r, k]
            post.rate_sum[r] += weight * acc
        for c in range(r, 3):
            acc = 0.0
            for k in range(samples):
                acc += rates_t[r, k] * rates_t[c, k]
            post.rate_gram[r, c] += weight * acc
            if c != r:
                post.rate_gram[c, r] += weight * acc
    post.count[0] += weight * samples


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _add_theta_columns(t, work, post):
    """The inertia's (and c.m.'s) own t columns of the interval's sums into the body's.
    (Arrays are indexed, never sliced into views, in the loops: a view's reference count
    costs more than its arithmetic here.)"""
    gram, cross, ssum = work.gram, work.rate_cross, work.sens_sum
    sums_gram, sums_cross, sums_ssum = post.gram, post.rate_cross, post.sens_sum
    for i in range(t):
        for j in range(t):
            sums_gram[i, j] += gram[i, j]
        for e in range(9):
            sums_cross[e, i] += cross[e, i]
        for r in range(3):
            sums_ssum[r, i] += ssum[r, i]


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _slot_activity(post, set_index, units, prior, work):
    """Every slot's W and unknowns (`_slot_factors`) into ``work``, and which slots the
    interval forces (the torque's always, a unit's when jet set ``set_index`` has it)."""
    _slot_factors(post, prior.torque, units.unit_rank, work.factors, work.offsets)
    for s in range(post.n_slots[0]):
        u = post.slot_unit[s]
        forced = u < 0 or (set_index >= 0 and units.set_units[set_index, u] > 0.0)
        work.active[s] = 1.0 if forced else 0.0


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _add_slot_columns(t, n, work, post):
    """Each slot's unknowns z_s: the basis [Y | Phi] times its coefficients P_s W_s =
    [a_s W_s; psi_s W_s] (basis rows: Y_x at t + x, Phi_x at t + 3 + x; the state holds
    psi_s W_s): their sums with the inertia's columns and the output side into the body's,
    their Gram terms with the basis into ``work.slot_terms``."""
    gram, cross, ssum = work.gram, work.rate_cross, work.sens_sum
    sums_gram, sums_cross, sums_ssum = post.gram, post.rate_cross, post.sens_sum
    state, active, factors, offsets = post.slot_state, work.active, work.factors, work.offsets
    terms = work.slot_terms
    y, f = t, t + 3
    for s in range(post.n_slots[0]):
        a = active[s]
        col = t + offsets[s]
        for c in range(offsets[s + 1] - offsets[s]):
            w0, w1, w2 = a * factors[s, 0, c], a * factors[s, 1, c], a * factors[s, 2, c]
            z0, z1, z2 = state[s, 0, c], state[s, 1, c], state[s, 2, c]
            for i in range(n):
                acc = gram[i, y] * w0 + gram[i, y + 1] * w1 + gram[i, y + 2] * w2
                acc += gram[i, f] * z0 + gram[i, f + 1] * z1 + gram[i, f + 2] * z2
                if i < t:
                    sums_gram[i, col + c] += acc
                    sums_gram[col + c, i] += acc
                else:
                    terms[s, i - t, c] = acc
            for e in range(9):
                acc = cross[e, y] * w0 + cross[e, y + 1] * w1 + cross[e, y + 2] * w2
                acc += cross[e, f] * z0 + cross[e, f + 1] * z1 + cross[e, f + 2] * z2
                sums_cross[e, col + c] += acc
            for r in range(3):
                acc = ssum[r, y] * w0 + ssum[r, y + 1] * w1 + ssum[r, y + 2] * w2
                acc += ssum[r, f] * z0 + ssum[r, f + 1] * z1 + ssum[r, f + 2] * z2
                sums_ssum[r, col + c] += acc


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _add_slot_pairs(t, work, post):
    """The Gram of every pair of slots' unknowns from ``work.slot_terms`` into the body's."""
    state, active, factors, offsets = post.slot_state, work.active, work.factors, work.offsets
    terms, sums_gram, n_slots = work.slot_terms, post.gram, post.n_slots[0]
    for s in range(n_slots):
        a = active[s]
        for c in range(offsets[s + 1] - offsets[s]):
            w0, w1, w2 = a * factors[s, 0, c], a * factors[s, 1, c], a * factors[s, 2, c]
            z0, z1, z2 = state[s, 0, c], state[s, 1, c], state[s, 2, c]
            for s2 in range(s, n_slots):
                for c2 in range(offsets[s2 + 1] - offsets[s2]):
                    acc = w0 * terms[s2, 0, c2] + w1 * terms[s2, 1, c2] + w2 * terms[s2, 2, c2]
                    acc += z0 * terms[s2, 3, c2] + z1 * terms[s2, 4, c2] + z2 * terms[s2, 5, c2]
                    sums_gram[t + offsets[s] + c, t + offsets[s2] + c2] += acc
                    if s2 != s:
                        sums_gram[t + offsets[s2] + c2, t + offsets[s] + c] += acc


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _advance_slots(rows, t, samples, work, post):
    """psi_s W_s at the interval's end: Phi_K (psi_s W_s) + a_s Y_K W_s, into the state."""
    state, active, factors, offsets = post.slot_state, work.active, work.factors, work.offsets
    y, f = t, t + 3
    last = 3 * (samples - 1)
    new = np.empty((3, 3))
    for s in range(post.n_slots[0]):
        a = active[s]
        for r in range(3):
            y0, y1, y2 = rows[y, last + r], rows[y + 1, last + r], rows[y + 2, last + r]
            p0, p1, p2 = rows[f, last + r], rows[f + 1, last + r], rows[f + 2, last + r]
            for c in range(offsets[s + 1] - offsets[s]):
                acc = a * (y0 * factors[s, 0, c] + y1 * factors[s, 1, c] + y2 * factors[s, 2, c])
                acc += p0 * state[s, 0, c] + p1 * state[s, 1, c] + p2 * state[s, 2, c]
                new[r, c] = acc
        for r in range(3):
            for c in range(offsets[s + 1] - offsets[s]):
                state[s, r, c] = new[r, c]


class IntervalSamples(NamedTuple):
    """One decision interval's samples as `interval_posterior` adds them.

    Attributes:
        rows: S of every sample (`dynamics.rk4_sensitivity_samples`'s layout, (n, 3K)) for the
            columns [inertia | c.m. | Y | Phi], n = n_theta + 6.
        rates: the true rates at the samples, rad/s (K, 3).
        weight: how many samples each one stands for (a planner's sparsely sampled coast
            lookahead; 1 in the env).
    """

    rows: np.ndarray
    rates: np.ndarray
    weight: float


@njit(cache=True, fastmath={"reassoc", "contract"})
def interval_posterior(interval, gyro_matrix, n_theta, set_index, units, prior, post, work):
    """Add one decision interval's samples to a body's running sums (module docstring).

    Args:
        interval: the interval's `IntervalSamples`.
        gyro_matrix: G (3, 3).
        n_theta: 6 + n_com.
        set_index: the jet set fired over the interval (-1 coast); its units already have
            slots (`open_units`).
        units: `UnitTables`; prior: `PriorSettings` (the torque's SD).
        post: the body's `BodyPosterior`; work: `PosteriorWork`.
    """
    rows, rates, weight = interval
    n, samples = rows.shape[0], rows.shape[1] // 3
    _interval_basis(rows, rates, gyro_matrix, work)
    _interval_sums(n, samples, weight, work)
    _add_rate_sums(samples, weight, work, post)
    _add_theta_columns(n_theta, work, post)
    _slot_activity(post, set_index, units, prior, work)
    _add_slot_columns(n_theta, n, work, post)
    _add_slot_pairs(n_theta, work, post)
    _advance_slots(rows, n_theta, samples, work, post)


@njit(cache=True, fastmath={"reassoc", "contract"})
def _assemble(post, t, n_d, n_b, unit_rank, prior, work, jb) -> float:
    """J_B over phi (module docstring) of a body's running sums (held in the columns [theta
    | z]) into ``jb`` (p, p), scaled to a unit diagonal (the scaling into ``work.scale``);
    returns its largest diagonal entry. phi = [D (n_d) | b (n_b) | z | theta (t)]."""
    n_z = _slot_factors(post, prior.torque, unit_rank, work.factors, work.offsets)
    gram, cross, ssum = post.gram, post.rate_cross, post.sens_sum
    at_z = n_d + n_b
    at_theta = at_z + n_z
    p = at_theta + t
    # Where column c of the sums goes in phi: theta (c < t) last, z after the output side.
    for c in range(t + n_z):
        at = at_theta + c if c < t else at_z + c - t
        for c2 in range(c, t + n_z):
            at2 = at_theta + c2 if c2 < t else at_z + c2 - t
            value = gram[c, c2]
            if at <= at2:
                jb[at, at2] = value
            else:
                jb[at2, at] = value
        for e in range(n_d):
            r, col = e // 3, e % 3
            sd_e = prior.gyro_scale_error if r == col else prior.gyro_misalignment
            jb[e, at] = sd_e * cross[e, c]
        for r in range(n_b):
            jb[n_d + r, at] = prior.bias * ssum[r, c]
    for e in range(n_d):
        r, c = e // 3, e % 3
        sd_e = prior.gyro_scale_error if r == c else prior.gyro_misalignment
        for e2 in range(e, 9):
            r2, c2 = e2 // 3, e2 % 3
            sd_e2 = prior.gyro_scale_error if r2 == c2 else prior.gyro_misalignment
            jb[e, e2] = sd_e * sd_e2 * post.rate_gram[c, c2] if r == r2 else 0.0
        for r2 in range(n_b):
            jb[e, n_d + r2] = sd_e * prior.bias * post.rate_sum[c] if r == r2 else 0.0
    for r in range(n_b):
        for r2 in range(r, 3):
            jb[n_d + r, n_d + r2] = prior.bias**2 * post.count[0] if r == r2 else 0.0
    # / s^2, + the unit priors on the nuisance, scaled to a unit diagonal
    # (`posterior.free_bounds`); mirrored: the factor reads the lower triangle.
    inverse_var = 1.0 / prior.noise_var
    scale = work.scale
    for i in range(p):
        d = jb[i, i] * inverse_var + (1.0 if i < at_theta else 0.0)
        scale[i] = 1.0 / math.sqrt(d) if d > 0.0 else 1.0
    top = 0.0
    for i in range(p):
        row = inverse_var * scale[i]
        for j in range(i, p):
            jb[i, j] *= row * scale[j]
        if i < at_theta:
            jb[i, i] += scale[i] * scale[i]
        top = max(top, jb[i, i])
    for i in range(p):
        for j in range(i + 1, p):
            jb[j, i] = jb[i, j]
    return top


@njit(cache=True, fastmath={"reassoc", "contract"})
def posterior_figures(post, theta, inertia_inv, units, prior, work) -> int:
    """The posterior bounds of a body's running sums into ``post.figures`` and its rank into
    ``post.rank`` (module docstring); returns the rank.

    Args:
        post: the body's `BodyPosterior`.
        theta: the true inertia entries (and c.m.) (6 + n_com,), SI units.
        inertia_inv: the true inertia's inverse (3, 3).
        units: `UnitTables`.
        prior: `PriorSettings`; work: `PosteriorWork`.
    """
    set_units, unit_jet_count, unit_rank = units.set_units, units.unit_jet_count, units.unit_rank
    t = 6 + prior.n_com
    n_d = 9 if (prior.gyro_scale_error > 0.0 or prior.gyro_misalignment > 0.0) else 0
    n_b = 3 if prior.bias > 0.0 else 0
    n_slots = post.n_slots[0]
    jb = work.jb
    top = _assemble(post, t, n_d, n_b, unit_rank, prior, work, jb)
    at_z = n_d + n_b
    p = at_z + work.offsets[n_slots] + t
    at_theta = p - t
    scale = work.scale
    n_free = t + n_b
    if n_d > 0:
        n_free += (3 if prior.gyro_scale_error > 0.0 else 0) + (
            6 if prior.gyro_misalignment > 0.0 else 0
        )
    for s in range(n_slots):
        u = post.slot_unit[s]
        n_free += 3 if u < 0 else prior.jet_free * unit_jet_count[u]
    post.figures[:] = np.inf
    if not (top > 0.0 and cholesky_in_place(jb, p, FISHER_RANK_TOL * top)):
        _assemble(post, t, n_d, n_b, unit_rank, prior, work, jb)  # afresh: the factor failed
        rank = n_free - (p - pivoted_rank(jb[:p, :p].copy(), FISHER_RANK_TOL))
        post.rank[0] = rank
        return rank
    # The inertia's (and c.m.'s) covariance: the Schur complement's inverse from the factor's
    # trailing t x t block L_tt (the complement is L_tt L_tt^T): M^T M, M = L_tt^-1, scaled.
    inverse, block = work.inverse, work.block
    for c in range(t):  # column c of M by forward substitution, held as row c
        for i in range(c):
            inverse[c, i] = 0.0
        for i in range(c, t):
            acc = 1.0 if i == c else 0.0
            for k in range(c, i):
                acc -= jb[at_theta + i, at_theta + k] * inverse[c, k]
            inverse[c, i] = acc / jb[at_theta + i, at_theta + i]
    for i in range(t):
        for j in range(i, t):
            acc = 0.0
            for k in range(j, t):
                acc += inverse[i, k] * inverse[j, k]
            value = acc * scale[at_theta + i] * scale[at_theta + j]
            block[i, j] = value
            block[j, i] = value
    inertia_bound_figures(theta, block, prior.n_com, post.figures)
    post.figures[3] = _acceleration_figure(post, inertia_inv, set_units, prior, at_z, p, work)
    post.rank[0] = n_free
    return n_free


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _inertia_rows(a, inertia_inv, at_theta, start, scale, basis, rows):
    """d a / d theta_e = -I^-1 E_e a of the inertia entries e, times their scaling, into
    ``rows`` from column ``start`` (E_e the symmetric unit matrix of entry e)."""
    for e in range(6):
        inertia_lever(e, a, basis)
        for r in range(3):
            rows[r, start + e] = -scale[at_theta + e] * (
                inertia_inv[r, 0] * basis[0] + inertia_inv[r, 1] * basis[1]
                + inertia_inv[r, 2] * basis[2]
            )  # fmt: skip


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _com_rows(set_force, c, inertia_inv, at_theta, start, scale, basis, rows):
    """d a / d R_k = I^-1 dm/dR_k of jet set c (m = M_origin - R x F: dm/dR_k = -e_k x F),
    times the scaling, into the c.m.'s columns of ``rows`` (after the inertia's)."""
    f0, f1, f2 = set_force[c, 0], set_force[c, 1], set_force[c, 2]
    for k in range(3):
        com_lever(k, f0, f1, f2, basis)
        for r in range(3):
            rows[r, start + 6 + k] = scale[at_theta + 6 + k] * (
                inertia_inv[r, 0] * basis[0] + inertia_inv[r, 1] * basis[1]
                + inertia_inv[r, 2] * basis[2]
            )  # fmt: skip


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _unit_rows(c, inertia_inv, set_units, unit_slot, at_z, lowest, work, rows) -> int:
    """d a / d z_u = I^-1 W_u of jet set c's units, times the scaling, into ``rows``; returns
    the lowest column written (or ``lowest``)."""
    scale, factors, offsets = work.scale, work.factors, work.offsets
    for u in range(set_units.shape[1]):
        if set_units[c, u] == 0.0:
            continue
        s = unit_slot[u]
        at = offsets[s]
        lowest = min(lowest, at)
        for k in range(offsets[s + 1] - at):
            for r in range(3):
                rows[r, at + k] = scale[at_z + at + k] * (
                    inertia_inv[r, 0] * factors[s, 0, k]
                    + inertia_inv[r, 1] * factors[s, 1, k]
                    + inertia_inv[r, 2] * factors[s, 2, k]
                )
    return lowest


@njit(cache=True, fastmath={"reassoc", "contract"}, inline="always")
def _add_substitution(jb, at_z, lowest, m, rows, num) -> float:
    """``num`` plus |L^-1 (S A^T)|_F^2 on [z | theta]: y = L^-1 (S A^T) by forward
    substitution from A's first nonzero ``lowest``, the three columns together (one pass
    along each row of L)."""
    for i in range(lowest, m):
        acc0, acc1, acc2 = rows[0, i], rows[1, i], rows[2, i]
        for k in range(lowest, i):
            value = jb[at_z + i, at_z + k]
            acc0 -= value * rows[0, k]
            acc1 -= value * rows[1, k]
            acc2 -= value * rows[2, k]
        pivot = jb[at_z + i, at_z + i]
        acc0, acc1, acc2 = acc0 / pivot, acc1 / pivot, acc2 / pivot
        rows[0, i], rows[1, i], rows[2, i] = acc0, acc1, acc2
        num += acc0 * acc0 + acc1 * acc1 + acc2 * acc2
    return num


@njit(cache=True, fastmath={"reassoc", "contract"})
def _acceleration_figure(post, inertia_inv, set_units, prior, at_z, p, work):
    """posterior_Iinv_m, percent: 100 sqrt(sum_c trace(A_c C A_c^T) / sum_c |a_c|^2) over the
    fired jet sets c, a_c = I^-1 m_c. With C = S L^-T L^-1 S (L the factor of the scaled J_B
    in ``work.jb``, S its scaling), trace(A C A^T) = |L^-1 S A^T|_F^2, and A_c lives on the
    set's units and theta only: one forward substitution from its first nonzero."""
    set_fired, set_moment, set_force = post.set_fired, post.set_moment, post.set_force
    m = p - at_z
    at_theta = p - 6 - prior.n_com
    rows = np.zeros((3, m))  # A_c S on [z | theta], then L^-1 of it
    num, den = 0.0, 0.0
    basis = np.zeros(3)
    a = np.empty(3)
    for c in range(set_fired.shape[0]):
        if not set_fired[c]:
            continue
        for r in range(3):
            a[r] = (
                inertia_inv[r, 0] * set_moment[c, 0]
                + inertia_inv[r, 1] * set_moment[c, 1]
                + inertia_inv[r, 2] * set_moment[c, 2]
            )
        den += a[0] ** 2 + a[1] ** 2 + a[2] ** 2
        rows[:, :] = 0.0
        start = at_theta - at_z
        _inertia_rows(a, inertia_inv, at_theta, start, work.scale, basis, rows)
        if prior.n_com > 0:
            _com_rows(set_force, c, inertia_inv, at_theta, start, work.scale, basis, rows)
        lowest = _unit_rows(c, inertia_inv, set_units, post.unit_slot, at_z, start, work, rows)
        num = _add_substitution(work.jb, at_z, lowest, m, rows, num)
    return 100.0 * math.sqrt(max(num, 0.0) / den) if den > 0.0 else 0.0
