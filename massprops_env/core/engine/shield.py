"""The rate shield: the commands that can take no plant of a population past the rate limit.

Before each decision interval the shield masks every jet command that could take any plant it
protects past |w| <= w_max, during the firing or in any coast after it. It knows of the
plants only a `PlantEnvelope`: a lower bound lambda of every plant's smallest principal moment
and a box holding every plant's c.m.; of the jets, their nominal geometry and the bounds of
their errors (`errors.ErrorSources`).

The guarantee
-------------
Let a rigid body have inertia I about its c.m. with smallest principal moment
lambda_min(I) >= lambda > 0, rates w (rad/s), angular momentum H = I w (N m s) and kinetic
energy T = w^T I w / 2 (J). Euler's equations I w' + w x I w = m (m the moment about the c.m.)
give:

(a) |w| <= |H| / lambda_min(I) <= |H| / lambda, since |I w| >= lambda_min(I) |w|.
(b) lambda |w|^2 <= w^T I w = 2 T, so |w| <= E / sqrt(lambda) with E = sqrt(2 T).
(c) In a coast (m = 0) T and |H| are constant (H's magnitude is the same in body and inertial
    axes, and H is constant in inertial axes).
(d) dT/dt = w^T I w' = w^T m (the gyroscopic term w . (w x I w) vanishes), so
    d(E^2)/dt = 2 w . m <= 2 |w| |m| <= 2 E |m| / sqrt(lambda) by (b); by comparison
    E(t) <= E(t_k) + |m|_max (t - t_k) / sqrt(lambda) while a command with |m| <= |m|_max
    fires from t_k (and d|H|/dt = (H / |H|) . m <= |m| likewise gives |H(t)| <= |H_k| +
    |m|_max (t - t_k)).
(e) E_k^2 = w_k . H_k <= |w_k| |H_k|, so E_k <= sqrt(|w_k| |H_k|): plant-independent given
    |w_k| and |H_k|.

Define the certificate C_k = sqrt(lambda |w_k| |H_k|) (N m s; it is at most |H_k|, since
|w_k| <= |H_k| / lambda_min(I) <= |H_k| / lambda). The shield allows a command c at t_k iff

    C_k + |m_c|_max dt + tau_max (t_end - t_k) <= lambda w_max,                          (S)

where |m_c|_max bounds the command's moment over the envelope's c.m. box and the jet errors
(`command_moment_bounds`), dt is the interval and tau_max bounds any disturbance torque until
the horizon t_end (0 without one: then the horizon is unbounded). A coast is always allowed.

Theorem. For every plant in the envelope, starting from rest (or from any state with
E_0 sqrt(lambda) + tau_max t_end <= lambda w_max), if every interval flies an allowed command
or a coast, then |w(t)| <= w_max for all t <= t_end (all t when tau_max = 0).

Proof. sqrt(lambda) E(t) grows by at most |m| + tau_max per second while a command fires and
by at most tau_max in a coast (d with the disturbance's moment added; c when it is zero). Take
t and the last interval k before it that fired a command (t_k <= t). By (e) and (d),
sqrt(lambda) E(t) <= C_k + |m_c|_max dt + tau_max (t - t_k) <= lambda w_max by (S); if no
interval fired, sqrt(lambda) E(t) <= sqrt(lambda) E_0 + tau_max t <= lambda w_max. Then (b)
gives |w(t)| <= E(t) / sqrt(lambda) <= w_max.

With C_k replaced by |H_k| the same argument runs on (a) and the |H| half of (d); since
C_k <= |H_k| the energy form is never less permissive. `shield_mask` uses it when given
|w_k| (``rate_norm``), |H_k| alone otherwise. The difference is large: on Table 2 with the
default crew population's lambda (12.06 kg m^2), the energy form lets the whole triple
spin-up through (30 of 30 jet-seconds, its peak 40.2 deg/s unchanged), |H| alone only its
first 4 s of roll (8 of 30); on the population's smallest member the energy form passes
14 of 30 (the roll and 2 s of pitch, peak 28.8 deg/s).

What the shield needs at each decision: |H_k| and |w_k| of the body at the interval's start.
The env simulates the body and knows both. In flight, |w_k| is the gyro's (less its noise and
bias bounds) and |H_k| = |integral of the jets' moment in inertial axes|, plant-independent
but for the attitude history (integrated from the gyro) and, for single jets, the c.m.:
bound it with the nominal c.m.'s moment plus |R - R_nom| |F| per jet-second.

Moment bounds. A set of jets fires forces F_i = T (1 + e_i) d_i' at points r_i (nominal
points; the misaligned direction d_i' is within jet_misalignment of d_i, |e_i| <=
thrust_error), so about a c.m. R

    m = sum_i (r_i - R) x F_i = (M_o - R x F_bar) + sum_i (r_i - R) x dF_i,
    |dF_i| <= T sqrt((1 + e)^2 + 1 - 2 (1 + e) cos(alpha)) = dF_max,

with (M_o, F_bar) the nominal moment about the origin and net force. Hence
|m| <= |M_o - R x F_bar| + dF_max sum_i |r_i - R|, a convex function of R, whose maximum over
the c.m. box is at one of its 8 vertices. A couple of nominal jets has F_bar = 0 and its
moment does not depend on R; a single jet's does.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from massprops_env.core.physics.jet_select import AXES, ActionTable
from massprops_env.core.physics.params import MassProperties, check_physical_inertia
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.world.errors import ErrorSources
from massprops_env.core.world.plants import PlantDistribution
from massprops_env.core.world.population import CrewPopulation


def _vector(value, name: str) -> np.ndarray:
    array = np.array(value, dtype=float)
    if array.shape != (3,) or not np.all(np.isfinite(array)):
        raise ValueError(f"{name} must be three finite numbers (m), got {value!r}")
    array.setflags(write=False)
    return array


@dataclass(frozen=True, eq=False)
class PlantEnvelope:
    """What the shield knows of the plants it protects.

    Attributes:
        name: what the envelope covers (named in errors).
        lambda_min: a lower bound of every plant's smallest principal moment, kg m^2 (> 0).
        com_lo, com_hi: a box holding every plant's c.m., body frame, m (3,).
    """

    name: str
    lambda_min: float
    com_lo: np.ndarray
    com_hi: np.ndarray

    def __post_init__(self) -> None:
        value = self.lambda_min
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
            raise ValueError(
                f"plant envelope {self.name!r}: lambda_min={value!r} kg m^2 is not a positive "
                "lower bound of the smallest principal moment: its plants are not all positive "
                "definite (or not provably so), and the shield needs one"
            )
        object.__setattr__(self, "lambda_min", float(value))
        object.__setattr__(self, "com_lo", _vector(self.com_lo, f"{self.name}: com_lo"))
        object.__setattr__(self, "com_hi", _vector(self.com_hi, f"{self.name}: com_hi"))
        if np.any(self.com_lo > self.com_hi):
            raise ValueError(
                f"plant envelope {self.name!r}: com_lo {self.com_lo.tolist()} exceeds com_hi "
                f"{self.com_hi.tolist()}"
            )

    def covers(self, other: PlantEnvelope) -> bool:
        """Whether every plant of ``other`` is one this envelope's guarantee holds for: its
        lambda_min is at least this one's and its c.m. box lies inside this one's."""
        return bool(
            other.lambda_min >= self.lambda_min
            and np.all(other.com_lo >= self.com_lo)
            and np.all(other.com_hi <= self.com_hi)
        )

    @property
    def com_vertices(self) -> np.ndarray:
        """The c.m. box's 8 vertices (8, 3), m."""
        grid = np.meshgrid(*zip(self.com_lo, self.com_hi, strict=True), indexing="ij")
        return np.stack([g.reshape(-1) for g in grid], axis=-1)

    @classmethod
    def from_population(cls, population: CrewPopulation, name: str = "population"):
        """The certified bounds of a crew population (`CrewPopulation.lambda_min`,
        `CrewPopulation.com_bounds`). ValueError naming it if they are not positive."""
        lo, hi = population.com_bounds()
        return cls(name, population.lambda_min, lo, hi)

    @classmethod
    def from_distribution(cls, distribution: PlantDistribution, name: str = "randomized"):
        """A `PlantDistribution`: a draw's principal moments are the nominal's times factors
        of at least 1 - moment_spread (a rotation keeps them), so lambda_min =
        (1 - spread) lambda_1(nominal); its c.m. lies within nominal +- com_offset."""
        moments = np.linalg.eigvalsh(distribution.nominal.inertia)
        offset = distribution.com_offset
        com = distribution.nominal.com
        return cls(
            name, float((1.0 - distribution.moment_spread) * moments[0]), com - offset, com + offset
        )

    @classmethod
    def from_plants(
        cls, plants: Sequence, names: Sequence[str] | None = None, name: str = "plants"
    ):
        """A finite set of plants: each a `MassProperties` or an (inertia (3, 3), c.m. (3,))
        pair. Every inertia must be physical: a ValueError names the plant (index and name)
        and the problem otherwise. lambda_min is the smallest principal moment of all."""
        plants = list(plants)
        if not plants:
            raise ValueError(f"plant envelope {name!r}: no plants")
        if names is not None and len(names) != len(plants):
            raise ValueError(
                f"plant envelope {name!r}: {len(names)} names for {len(plants)} plants"
            )
        smallest, coms = math.inf, []
        for i, plant in enumerate(plants):
            label = f"plant {i}" + (f" ({names[i]!r})" if names is not None else "")
            if isinstance(plant, MassProperties):
                inertia, com = plant.inertia, plant.com
            else:
                try:
                    inertia, com = plant
                except (TypeError, ValueError):
                    raise ValueError(
                        f"{name}: {label} must be a MassProperties or an "
                        f"(inertia, com) pair, got {plant!r}"
                    ) from None
            moments = check_physical_inertia(inertia, f"{name}: {label} inertia")
            coms.append(_vector(com, f"{name}: {label} com"))
            smallest = min(smallest, float(moments[0]))
        coms = np.array(coms)
        return cls(name, smallest, coms.min(axis=0), coms.max(axis=0))


def as_envelope(plants) -> PlantEnvelope:
    """``plants`` as a `PlantEnvelope`: an envelope as is, a `CrewPopulation` or a
    `PlantDistribution` through their constructors, a sequence of plants through
    `PlantEnvelope.from_plants`."""
    if isinstance(plants, PlantEnvelope):
        return plants
    if isinstance(plants, CrewPopulation):
        return PlantEnvelope.from_population(plants)
    if isinstance(plants, PlantDistribution):
        return PlantEnvelope.from_distribution(plants)
    if isinstance(plants, MassProperties):
        return PlantEnvelope.from_plants([plants], name="plant")
    if isinstance(plants, Sequence) and not isinstance(plants, str):
        return PlantEnvelope.from_plants(plants)
    raise ValueError(
        "the shield's plants must be a PlantEnvelope, a CrewPopulation, a PlantDistribution, "
        f"a MassProperties or a sequence of plants, got {plants!r}"
    )


def jet_force_error(thrust: float, errors: ErrorSources) -> float:
    """The largest |F_true - F_nominal| of one jet, N: T sqrt((1 + e)^2 + 1 - 2 (1 + e)
    cos(alpha)) with e = thrust_error and alpha = jet_misalignment (the square is convex in
    the thrust factor, so its largest value is at 1 + e, and it grows with the angle)."""
    e, alpha = errors.thrust_error, errors.jet_misalignment
    return float(thrust * math.sqrt(max((1 + e) ** 2 + 1 - 2 * (1 + e) * math.cos(alpha), 0.0)))


def disturbance_torque_bound(errors: ErrorSources) -> float:
    """The largest disturbance torque `errors.draw_errors` can give, N m (the sum of the
    three magnitudes: each is a constant torque along its own direction)."""
    return float(errors.gravity_gradient_torque + errors.aero_torque + errors.solar_torque)


def _jet_geometry(model: SaferModel) -> tuple[np.ndarray, np.ndarray]:
    positions = np.array([jet.position for jet in model.jets])
    forces = np.array([jet.direction for jet in model.jets]) * model.thrust
    return positions, forces


def _set_moment_bounds(
    jet_mask: np.ndarray, model: SaferModel, envelope: PlantEnvelope, errors: ErrorSources
) -> np.ndarray:
    """Moment bounds (...) of jet sets given as 0/1 masks (..., n_jets), N m."""
    positions, forces = _jet_geometry(model)
    moment_origin = jet_mask @ np.cross(positions, forces)  # (..., 3)
    force = jet_mask @ forces
    vertices = envelope.com_vertices  # (8, 3)
    nominal = np.linalg.norm(
        moment_origin[..., None, :] - np.cross(vertices, force[..., None, :]), axis=-1
    )  # (..., 8)
    lever = np.linalg.norm(positions[:, None, :] - vertices[None, :, :], axis=-1)  # (n, 8)
    error = jet_force_error(model.thrust, errors) * (jet_mask @ lever)
    return np.max(nominal + error, axis=-1)


def command_moment_bounds(
    model: SaferModel,
    table: ActionTable,
    plants,
    errors: ErrorSources | None = None,
) -> np.ndarray:
    """|m|_max of every action row of ``table`` and every "jets allowed" column (A, 5), N m:
    the largest moment about any c.m. in the envelope's box, with any jet errors within
    ``errors``, of the jets that fire (see the module docstring; 0 where nothing fires).
    ``plants``: anything `as_envelope` takes."""
    errors = ErrorSources() if errors is None else errors
    return _set_moment_bounds(table.jet_mask, model, as_envelope(plants), errors)


def axis_moment_bounds(model: SaferModel, plants, errors: ErrorSources | None = None) -> np.ndarray:
    """|m|_max of the elementary commands per multidiscrete axis (6, 2): rows roll, pitch,
    yaw, x, y, z; columns "+" and "-", N m. ``plants``: anything `as_envelope` takes."""
    errors = ErrorSources() if errors is None else errors
    envelope = as_envelope(plants)
    masks = np.zeros((len(AXES), 2, len(model.jets)))
    for a, axis in enumerate(AXES):
        for s, sign in enumerate("+-"):
            masks[a, s, list(model.jets_of(f"{sign}{axis}"))] = 1.0
    return _set_moment_bounds(masks, model, envelope, errors)


def momentum_certificate(
    h_norm: np.ndarray, lambda_min: float, rate_norm: np.ndarray | None = None
) -> np.ndarray:
    """C = sqrt(lambda |w| |H|) (N m s) if the rates' magnitudes are given, else |H|: an upper
    bound of sqrt(lambda 2 T) for every plant with smallest principal moment >= lambda
    (module docstring, (e)). ``h_norm``, ``rate_norm``: (B,) N m s, rad/s."""
    h_norm = np.asarray(h_norm, dtype=float)
    if rate_norm is None:
        return h_norm
    return np.sqrt(lambda_min * np.asarray(rate_norm, dtype=float) * h_norm)


def _margin(h_norm, lambda_min, rate_limit, interval, rate_norm, disturbance_torque, time_left):
    for name, value in (
        ("lambda_min", lambda_min),
        ("rate_limit", rate_limit),
        ("interval", interval),
    ):
        if not (np.isfinite(value) and value > 0):
            raise ValueError(f"{name} must be positive and finite, got {value!r}")
    for name, value in (("disturbance_torque", disturbance_torque), ("time_left", time_left)):
        if not (np.all(np.isfinite(value)) and np.all(np.asarray(value) >= 0)):
            raise ValueError(f"{name} must be non-negative and finite, got {value!r}")
    certificate = momentum_certificate(h_norm, lambda_min, rate_norm)
    slack = lambda_min * rate_limit - certificate - disturbance_torque * np.asarray(time_left)
    return slack / interval  # the moment bound a command may have, N m (B,)


def shield_mask(
    h_norm: np.ndarray,
    bounds: np.ndarray,
    lambda_min: float,
    rate_limit: float,
    interval: float,
    *,
    rate_norm: np.ndarray | None = None,
    jets_allowed: np.ndarray | None = None,
    disturbance_torque: float = 0.0,
    time_left: float | np.ndarray = 0.0,
) -> np.ndarray:
    """The commands allowed before an interval (B, A) bool: condition (S) of the module
    docstring, C + |m|_max dt + tau (t_end - t) <= lambda w_max, or nothing fires.

    Args:
        h_norm: |H| of each body at the interval's start (B,), N m s.
        bounds: `command_moment_bounds` (A, 5) (then ``jets_allowed`` picks the column) or
            (A,), N m.
        lambda_min: the envelope's lower bound of the smallest principal moment, kg m^2.
        rate_limit: w_max, rad/s.
        interval: dt, s.
        rate_norm: |w| of each body (B,), rad/s; gives the energy certificate (never less
            permissive than |H| alone). None: C = |H|.
        jets_allowed: the column of ``bounds`` per body (B,), 0-4.
        disturbance_torque: tau_max, N m (`disturbance_torque_bound`).
        time_left: t_end - t (s), scalar or (B,); only matters with a disturbance.
    """
    h_norm = np.atleast_1d(np.asarray(h_norm, dtype=float))
    bounds = np.asarray(bounds, dtype=float)
    if bounds.ndim == 2:
        if jets_allowed is None:
            raise ValueError("bounds per budget column (A, 5) need jets_allowed (B,)")
        per_body = bounds[:, np.asarray(jets_allowed, dtype=np.int64)].T  # (B, A)
    elif bounds.ndim == 1:
        per_body = np.broadcast_to(bounds, (h_norm.shape[0], bounds.shape[0]))
    else:
        raise ValueError(f"bounds must have shape (A,) or (A, 5), got {bounds.shape}")
    allowed = _margin(
        h_norm, lambda_min, rate_limit, interval, rate_norm, disturbance_torque, time_left
    )
    return (per_body <= 0.0) | (per_body <= allowed[:, None])


def _descending(values: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The three columns of ``values`` (..., 3) in descending order, row by row: the values
    np.sort gives, by a sorting network of minima and maxima (faster for three)."""
    a, b, c = values[..., 0], values[..., 1], values[..., 2]
    low, high = np.minimum(a, b), np.maximum(a, b)
    return np.maximum(high, c), np.maximum(low, np.minimum(high, c)), np.minimum(low, c)


def _fired_set_bound(couples: np.ndarray, translations: np.ndarray) -> np.ndarray:
    """The largest sum of part bounds over the part sets the jet-select rules can fire
    (at most 4 jets: two couples, one couple and two translations, or three translations),
    given each axis's largest allowed bound (B, 3) and (B, 3) (0: not allowed)."""
    c0, c1, _ = _descending(couples)
    t0, t1, t2 = _descending(translations)
    return np.maximum(np.maximum(c0 + c1, c0 + t0 + t1), t0 + t1 + t2)


def multidiscrete_shield_mask(
    h_norm: np.ndarray,
    axis_bounds: np.ndarray,
    lambda_min: float,
    rate_limit: float,
    interval: float,
    *,
    rate_norm: np.ndarray | None = None,
    disturbance_torque: float = 0.0,
    time_left: float | np.ndarray = 0.0,
) -> np.ndarray:
    """A per-axis mask for the multidiscrete action space (B, 18), in the env's layout
    [axis * 3 + choice], choice 0 none, 1 "+", 2 "-": every action built from allowed
    choices satisfies (S).

    A multidiscrete action fires a subset of its parts (the jet-select rules and the budget
    only drop parts), at most 4 jets: two couples, one couple and two translations, or the
    three translations. The moment of a set of parts is at most the sum of their bounds, so
    the largest such sum over the allowed choices (`_fired_set_bound`) bounds any action
    built from them. Axes are admitted greedily in the jet-select priority order (roll,
    pitch, yaw, x, y, z): a sign is allowed if, with it, that largest sum still fits in the
    allowance (lambda w_max - C - tau (t_end - t)) / dt. "None" is always allowed.
    """
    h_norm = np.atleast_1d(np.asarray(h_norm, dtype=float))
    axis_bounds = np.asarray(axis_bounds, dtype=float)
    if axis_bounds.shape != (len(AXES), 2):
        raise ValueError(f"axis_bounds must have shape (6, 2), got {axis_bounds.shape}")
    allowance = _margin(
        h_norm, lambda_min, rate_limit, interval, rate_norm, disturbance_torque, time_left
    )
    batch = h_norm.shape[0]
    chosen = np.zeros((batch, len(AXES)))  # each axis's largest allowed bound so far
    mask = np.ones((batch, len(AXES), 3), dtype=bool)
    for a in range(len(AXES)):
        for s in range(2):
            trial = chosen.copy()
            trial[:, a] = np.maximum(trial[:, a], axis_bounds[a, s])
            fits = _fired_set_bound(trial[:, :3], trial[:, 3:]) <= allowance
            mask[:, a, 1 + s] = fits
        allowed = np.where(mask[:, a, 1:], axis_bounds[a][None, :], 0.0)
        chosen[:, a] = np.max(allowed, axis=1)
    return mask.reshape(batch, 3 * len(AXES))


def guaranteed_rate(
    h_norm: np.ndarray,
    rate_norm: np.ndarray,
    lambda_min: float,
    moment_bound: np.ndarray,
    duration: float,
) -> np.ndarray:
    """The largest |w| (rad/s) that any plant with smallest principal moment >= lambda_min
    can reach while a command with moment <= ``moment_bound`` (N m) fires for ``duration``
    (s) from a state with |H| = h_norm and |w| = rate_norm, and in any coast after:
    (sqrt(lambda |w| |H|) + |m| duration) / lambda (module docstring, b, d and e)."""
    certificate = momentum_certificate(h_norm, lambda_min, rate_norm)
    return (certificate + np.asarray(moment_bound) * duration) / lambda_min


COAST_ROW = 0
"""The action-table row of a coast, in either action mode (action 0; all six choices "none")."""


@dataclass(frozen=True, eq=False)
class RateShield:
    """The rate shield of one set of episodes: condition (S) of the module docstring before
    every decision interval, for every plant of ``envelope``, with the commands' moment bounds
    tabulated once (`build`).

    Attributes:
        envelope: the plants it protects.
        mode: "discrete" (a mask of the 13 commands) or "multidiscrete" (the per-axis masks,
            18 entries, `multidiscrete_shield_mask`).
        bounds: |m|_max by [action row, jets allowed] (A, 5) in the discrete mode
            (`command_moment_bounds`), by [axis, sign] (6, 2) in the multidiscrete one
            (`axis_moment_bounds`), N m.
        rate_limit: w_max, rad/s.
        interval: dt, the decision interval, s.
        horizon: the episode's length t_end, s: the disturbance is budgeted until then.
        disturbance_torque: tau_max (`disturbance_torque_bound`), N m.
    """

    envelope: PlantEnvelope
    mode: str
    bounds: np.ndarray
    rate_limit: float
    interval: float
    horizon: float
    disturbance_torque: float

    def __post_init__(self) -> None:
        if self.mode not in ("discrete", "multidiscrete"):
            raise ValueError(f"mode must be 'discrete' or 'multidiscrete', got {self.mode!r}")
        for name in ("rate_limit", "interval", "horizon"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be positive and finite, got {value!r}")
        budget = self.envelope.lambda_min * self.rate_limit
        drift = self.disturbance_torque * self.horizon
        if not (math.isfinite(drift) and 0.0 <= drift < budget):
            raise ValueError(
                f"rate shield over {self.envelope.name!r}: the disturbance torques "
                f"({self.disturbance_torque!r} N m for {self.horizon:g} s, {drift:.4g} N m s) "
                f"could take a coasting body past the rate limit (lambda_min w_max = "
                f"{budget:.4g} N m s): no command can be guaranteed"
            )

    @classmethod
    def build(
        cls,
        model: SaferModel,
        table: ActionTable,
        plants,
        errors: ErrorSources,
        rate_limit: float,
        interval: float,
        horizon: float,
    ) -> RateShield:
        """The shield of episodes with jets ``model`` and ``table`` (its mode), on the plants
        ``plants`` (anything `as_envelope` takes; ValueError naming them if they are not
        provably positive definite), in a world with ``errors`` (the jets' errors widen the
        moment bounds; the disturbance torques are budgeted until ``horizon``)."""
        envelope = as_envelope(plants)
        if table.mode == "discrete":
            bounds = command_moment_bounds(model, table, envelope, errors)
        else:
            bounds = axis_moment_bounds(model, envelope, errors)
        bounds.setflags(write=False)
        return cls(
            envelope,
            table.mode,
            bounds,
            float(rate_limit),
            float(interval),
            float(horizon),
            disturbance_torque_bound(errors),
        )

    def masks(
        self,
        h_norm: np.ndarray,
        rate_norm: np.ndarray,
        jets_allowed: np.ndarray,
        time_left: np.ndarray,
    ) -> np.ndarray:
        """The commands (S) allows before an interval, (B, 13) or (B, 18) bool.

        Args:
            h_norm: |H| of each body at the interval's start (B,), N m s.
            rate_norm: |w| of each body (B,), rad/s.
            jets_allowed: jets the propellant allows each body (B,), 0-4 (only the discrete
                mode's bounds depend on it; the multidiscrete ones assume every part fires).
            time_left: t_end - t of each body (B,), s.
        """
        limits = (h_norm, self.bounds, self.envelope.lambda_min, self.rate_limit, self.interval)
        state = {"rate_norm": rate_norm, "disturbance_torque": self.disturbance_torque}
        if self.mode == "discrete":
            return shield_mask(*limits, **state, jets_allowed=jets_allowed, time_left=time_left)
        return multidiscrete_shield_mask(*limits, **state, time_left=time_left)

    def allows(self, masks: np.ndarray, actions: np.ndarray) -> np.ndarray:
        """Whether each body's action passes its mask (B,) bool: ``masks`` (B, 13) and
        actions (B,) in the discrete mode; (B, 18) and (B, 6) in the multidiscrete one, where
        an action passes if every axis's choice does."""
        masks = np.asarray(masks, dtype=bool)
        batch = masks.shape[0]
        if self.mode == "discrete":
            actions = np.asarray(actions, dtype=np.int64).reshape(batch)
            return masks[np.arange(batch), actions]
        actions = np.asarray(actions, dtype=np.int64).reshape(batch, len(AXES))
        columns = 3 * np.arange(len(AXES))[None, :] + actions
        return np.all(np.take_along_axis(masks, columns, axis=1), axis=1)
