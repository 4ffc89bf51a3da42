"""The step's info: the table of its scalar entries (`INFO_SCALARS`), the compiled call that
gathers them for many bodies at once, which of them an episode set carries, and the
posterior bounds' entries.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit

from massprops_env.core.engine.kernel import jets_allowed
from massprops_env.core.engine.params import EpisodeParams
from massprops_env.core.engine.state import (
    FLAG_DROPPED,
    FLAG_RATE_LIMIT,
    FLAG_REFUSED,
    GROUP_COM,
    GROUP_INERTIA,
    STATUS_COMPENSATED,
    STATUS_RETAINED,
)
from massprops_env.core.information.posterior import POSTERIOR_FIGURES

RAD_TO_DEG = 180.0 / math.pi


class InfoScalar(NamedTuple):
    """One scalar entry of the info: its key, its Python type, and when it is present:
    "always", "com" (in the full env), "compensate" (with the bias compensation),
    "information" (with the information tracked), "information_com" (both) or "never"."""

    key: str
    kind: type
    when: str


INFO_SCALARS = (
    InfoScalar("eps_I", float, "always"),
    InfoScalar("cond", float, "always"),
    InfoScalar("rank_deficient", bool, "always"),
    InfoScalar("jet_seconds_used", float, "always"),
    InfoScalar("jets_fired", int, "always"),
    InfoScalar("firing_refused", bool, "always"),
    InfoScalar("jet_select_dropped", bool, "always"),
    InfoScalar("peak_rate_deg_s", float, "always"),
    InfoScalar("rate_limit_exceeded", bool, "always"),
    InfoScalar("cost", float, "always"),
    InfoScalar("cost_excess_deg_s", float, "always"),
    InfoScalar("eps_R", float, "com"),
    InfoScalar("compensated", bool, "compensate"),
    InfoScalar("information_retained", float, "compensate"),
    InfoScalar("crlb_I", float, "information"),
    InfoScalar("crlb_R", float, "information_com"),
    InfoScalar("_jets_allowed", int, "never"),
)
"""The info's scalar entries, in the order of `info_scalars`' columns (the last, the jets
the budget allows, feeds the action mask and is never an entry itself). ``cost`` is
Safety-Gymnasium's cost signal: 1 on the step whose peak |w| passed the rate limit, else 0;
``cost_excess_deg_s`` is by how much it passed, deg/s (0 when it did not)."""


def _column(key: str) -> int:
    return next(j for j, entry in enumerate(INFO_SCALARS) if entry.key == key)


INFO_EPS_I = _column("eps_I")
INFO_COND = _column("cond")
INFO_RANK_DEFICIENT = _column("rank_deficient")
INFO_JET_SECONDS = _column("jet_seconds_used")
INFO_JETS_FIRED = _column("jets_fired")
INFO_FIRING_REFUSED = _column("firing_refused")
INFO_JET_SELECT_DROPPED = _column("jet_select_dropped")
INFO_PEAK_RATE = _column("peak_rate_deg_s")
INFO_RATE_LIMIT_EXCEEDED = _column("rate_limit_exceeded")
INFO_COST = _column("cost")
INFO_COST_EXCESS = _column("cost_excess_deg_s")
INFO_EPS_R = _column("eps_R")
INFO_COMPENSATED = _column("compensated")
INFO_RETAINED = _column("information_retained")
INFO_CRLB_I = _column("crlb_I")
INFO_CRLB_R = _column("crlb_R")
INFO_JETS_ALLOWED = _column("_jets_allowed")
N_INFO_SCALARS = len(INFO_SCALARS)

POSTERIOR_INFO_KEYS = POSTERIOR_FIGURES
"""The posterior bounds the full env's info carries with the posterior followed (percent),
beside ``posterior_rank``."""
POSTERIOR_INFO_KEYS_INERTIA = tuple(k for k in POSTERIOR_FIGURES if k != "posterior_R")
"""The same in the inertia env (no c.m. estimated)."""


@njit(cache=True)
def info_scalars(state, index, out):
    """`INFO_SCALARS` of the `state.EngineState` ``state``'s bodies ``index`` (n,) into
    ``out`` (n, `N_INFO_SCALARS`), as floats (booleans 0/1): one compiled call instead of a
    numpy scalar per entry."""
    groups = state.groups
    consts, body, estimates = groups.consts, groups.body, groups.estimates
    flags, fired, crlb = groups.out.flags, groups.out.fired, groups.information.crlb
    sv = estimates.sv
    last = sv.shape[1] - 1
    for i in range(index.shape[0]):
        b = index[i]
        row = out[i]
        row[INFO_EPS_I] = estimates.eps[b, GROUP_INERTIA]
        row[INFO_COND] = estimates.cond[b]
        row[INFO_RANK_DEFICIENT] = 1.0 if sv[b, last] <= consts.rank_tol * sv[b, 0] else 0.0
        row[INFO_JET_SECONDS] = body.jet_seconds[b]
        row[INFO_JETS_FIRED] = fired[b]
        row[INFO_FIRING_REFUSED] = 1.0 if flags[b, FLAG_REFUSED] else 0.0
        row[INFO_JET_SELECT_DROPPED] = 1.0 if flags[b, FLAG_DROPPED] else 0.0
        row[INFO_PEAK_RATE] = body.peak_rate[b] * RAD_TO_DEG
        violated = flags[b, FLAG_RATE_LIMIT]
        row[INFO_RATE_LIMIT_EXCEEDED] = 1.0 if violated else 0.0
        # The cost (Safety-Gymnasium's indicator) of the step that passed the limit, which
        # ended the episode: its peak is the episode's, every earlier one was within it.
        row[INFO_COST] = 1.0 if violated else 0.0
        row[INFO_COST_EXCESS] = (
            (body.peak_rate[b] - consts.rate_limit) * RAD_TO_DEG if violated else 0.0
        )
        row[INFO_EPS_R] = estimates.eps[b, GROUP_COM]
        row[INFO_COMPENSATED] = 1.0 if estimates.status[b, STATUS_COMPENSATED] > 0.5 else 0.0
        row[INFO_RETAINED] = estimates.status[b, STATUS_RETAINED]
        row[INFO_CRLB_I] = crlb[b, GROUP_INERTIA]
        row[INFO_CRLB_R] = crlb[b, GROUP_COM]
        row[INFO_JETS_ALLOWED] = jets_allowed(
            consts.jet_budget, body.jet_seconds[b], consts.interval
        )


def present_info_scalars(params: EpisodeParams) -> tuple[tuple[int, InfoScalar], ...]:
    """(column, entry) of the `INFO_SCALARS` that episodes ``params`` carry."""
    estimate_com = params.estimator.estimate_com
    when = {
        "always": True,
        "com": estimate_com,
        "compensate": params.estimator.compensate_bias,
        "information": params.track_information,
        "information_com": params.track_information and estimate_com,
        "never": False,
    }
    return tuple((j, entry) for j, entry in enumerate(INFO_SCALARS) if when[entry.when])


def scalar_info(values: np.ndarray, present, one: bool) -> dict:
    """The info's scalar entries ``present`` (`present_info_scalars`) from `info_scalars`'
    ``values`` (n, `N_INFO_SCALARS`): of one body (``one``, n = 1) as Python scalars, else
    as batched arrays."""
    if one:
        row = values[0].tolist()
        return {entry.key: entry.kind(row[j]) for j, entry in present}
    return {entry.key: values[:, j].astype(entry.kind) for j, entry in present}


def posterior_info(figures: np.ndarray, rank: np.ndarray, estimate_com: bool, one: bool) -> dict:
    """The posterior bounds' info entries of some bodies' `information.POSTERIOR_FIGURES`
    ``figures`` (n, 4) (percent; posterior_R only with ``estimate_com``) and J_B's ``rank``
    (n,) (``posterior_rank``): of one body (``one``) as Python scalars, else batched."""
    keys = POSTERIOR_INFO_KEYS if estimate_com else POSTERIOR_INFO_KEYS_INERTIA
    columns = [POSTERIOR_FIGURES.index(key) for key in keys]
    if one:
        values = figures[0].tolist()
        out = {key: values[c] for key, c in zip(keys, columns, strict=True)}
        out["posterior_rank"] = int(rank[0])
        return out
    out = {key: figures[:, c] for key, c in zip(keys, columns, strict=True)}
    out["posterior_rank"] = rank
    return out
