"""The registered worlds: one Gymnasium id per world a number can be reported on.

A world is a registered id's defaults: which parameters are estimated (the inertia env, or
the inertia and c.m.), which plants the episodes fly, which errors the true plant carries,
which reward the env pays, whether the rate shield is on, and which estimator judges an
episode (the paper's LSE in the ideal world, maximum likelihood on the crew, MAP under the
calibration priors in the flight world). Everything here is plain data: importing it
imports nothing else, so registration stays cheap (`massprops_env/__init__.py`).

A changed reward, estimator, plant model or limit is a new version of a world's id; an old
id keeps its meaning. Each world's ``history`` is its Version History.

`massprops_env.config.ENV_DEFAULTS` holds each id's defaults as a validated `EnvConfig`,
``import massprops_env`` registers every id (its single env and its vector entry point), and
`environment_table` is the docs' environment table (``docs/environments.md``, held to it by
a test).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

INERTIA_ENV_ID = "MassProps/SaferInertia-v0"
FULL_ENV_ID = "MassProps/SaferMassProps-v0"
INERTIA_CREW_ID = "MassProps/SaferInertiaCrew-v0"
FULL_CREW_ID = "MassProps/SaferMassPropsCrew-v0"
INERTIA_FLIGHT_ID = "MassProps/SaferInertiaFlight-v0"
FULL_FLIGHT_ID = "MassProps/SaferMassPropsFlight-v0"

WORLD_ESTIMATORS = ("lse", "ml", "map")
"""The estimators a world can be judged by: the onboard LSE, output-error maximum likelihood
(`massprops_env.core.estimation.ml`) and MAP under the calibration priors
(`massprops_env.core.estimation.map`)."""
WORLD_BOUNDS = ("crlb", "posterior")
"""The information figures a world's limit is stated in: the Cramér–Rao bound of the data on
the true plant, or the posterior (Van Trees) bound under the calibration priors."""

_INERTIA = {"estimate_com": False, "episode_duration": 60.0, "jet_budget": 30.0}
_FULL = {"estimate_com": True, "episode_duration": 64.0, "jet_budget": 68.0}
_CREW = {"plant": "population", "rate_shield": True, "reward_mode": "crlb"}
FLIGHT_ERRORS = MappingProxyType(
    {
        "thrust_error": 0.05,
        "jet_misalignment_deg": 1.0,
        "gyro_bias_range_deg_s": 0.05,
        "gyro_scale_error": 0.01,
        "gyro_misalignment_deg": 0.5,
        "gyro_quantization_deg_s": 0.025,
        "gravity_gradient_torque_nm": 7.6e-5,
        "aero_torque_nm": 7.0e-4,
        "solar_torque_nm": 5.0e-6,
    }
)
"""The flight world's error bounds: ``configs/env/flight.yaml``'s (a test checks that they
agree; that file says where each value comes from)."""
_FLIGHT = {**FLIGHT_ERRORS, "reward_mode": "posterior"}


@dataclass(frozen=True)
class World:
    """One registered world.

    Attributes:
        env_id: the Gymnasium id (``gym.make("massprops_env:" + env_id)``).
        kwargs: the id's `EnvConfig` defaults (every field not named keeps `EnvConfig`'s).
        estimator: the estimator that judges an episode (`WORLD_ESTIMATORS`).
        bound: the information figure the world's limit is stated in (`WORLD_BOUNDS`).
        summary: one line saying what the world is.
        history: the id's Version History, one entry per version.
    """

    env_id: str
    kwargs: Mapping[str, Any]
    estimator: str
    bound: str
    summary: str
    history: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        if self.estimator not in WORLD_ESTIMATORS:
            raise ValueError(
                f"World {self.env_id!r}: estimator={self.estimator!r} must be one of "
                f"{', '.join(WORLD_ESTIMATORS)}"
            )
        if self.bound not in WORLD_BOUNDS:
            raise ValueError(
                f"World {self.env_id!r}: bound={self.bound!r} must be one of "
                f"{', '.join(WORLD_BOUNDS)}"
            )
        object.__setattr__(self, "kwargs", MappingProxyType(dict(self.kwargs)))

    @property
    def estimate_com(self) -> bool:
        """The c.m. is estimated too (the full env)."""
        return bool(self.kwargs["estimate_com"])


WORLDS: Mapping[str, World] = MappingProxyType(
    {
        world.env_id: world
        for world in (
            World(
                INERTIA_ENV_ID,
                _INERTIA,
                "lse",
                "crlb",
                "The ideal world of the paper: the inertia (c.m. known) of plants drawn about "
                "Table 2, an ideal gyro and jets, the onboard LSE.",
                ("v0: the paper's SAFER model (Tanygin & Williams 1997), the LSE reward.",),
            ),
            World(
                FULL_ENV_ID,
                _FULL,
                "lse",
                "crlb",
                "The ideal world with the c.m. estimated too (9 parameters).",
                ("v0: the paper's SAFER model with the c.m. unknown, the LSE reward.",),
            ),
            World(
                INERTIA_CREW_ID,
                {**_INERTIA, **_CREW},
                "ml",
                "crlb",
                "The crew: plants drawn from the crew population (sizes, postures, tools), "
                "the rate shield on, the Cramér–Rao reward, judged by maximum likelihood.",
                ("v0: the crew population of 0.3, the provable rate shield, the crlb reward.",),
            ),
            World(
                FULL_CREW_ID,
                {**_FULL, **_CREW},
                "ml",
                "crlb",
                "The crew world with the c.m. estimated too.",
                ("v0: as SaferInertiaCrew-v0, with the c.m. unknown.",),
            ),
            World(
                INERTIA_FLIGHT_ID,
                {**_INERTIA, **_FLIGHT},
                "map",
                "posterior",
                "The flight world: the real jetpack's jet, gyro and environment errors drawn "
                "every episode (configs/env/flight.yaml), the posterior reward under their "
                "bounds as priors, judged by MAP.",
                ("v0: the flight errors of 0.3, the posterior reward, the MAP estimator.",),
            ),
            World(
                FULL_FLIGHT_ID,
                {**_FULL, **_FLIGHT},
                "map",
                "posterior",
                "The flight world with the c.m. estimated too.",
                ("v0: as SaferInertiaFlight-v0, with the c.m. unknown.",),
            ),
        )
    }
)
"""Every registered world by id, in the order of the docs' environment table."""


TABLE_DEFAULTS = MappingProxyType(
    {"plant": "randomized", "rate_shield": False, "reward_mode": "lse"}
)
"""`EnvConfig`'s defaults of the fields the environment table shows, for the worlds that do
not name them (a test checks them against `massprops_env.config.EnvConfig`)."""
_ESTIMATED = {False: "inertia (c.m. known)", True: "inertia and c.m."}
_PLANTS = {
    "randomized": "randomized about Table 2",
    "nominal": "Table 2",
    "population": "crew population",
}
_ESTIMATOR_NAMES = {"lse": "LSE", "ml": "ML", "map": "MAP"}
_BOUND_NAMES = {"crlb": "Cramér–Rao bound", "posterior": "posterior (Van Trees) bound"}
TABLE_COLUMNS = (
    "id",
    "estimates",
    "plants",
    "errors",
    "reward",
    "shield",
    "judged by",
    "limit figure",
    "version",
)
"""The environment table's columns (`environment_table`)."""


def _errors_cell(kwargs: Mapping[str, Any]) -> str:
    """The errors cell of a world's kwargs: none, the flight errors (every one at its
    bound) or the error fields set."""
    given = {name: kwargs[name] for name in FLIGHT_ERRORS if kwargs.get(name, 0)}
    if not given:
        return "none"
    if given == dict(FLIGHT_ERRORS):
        return "flight (`configs/env/flight.yaml`)"
    return ", ".join(f"`{name}={value:g}`" for name, value in given.items())


def table_row(entry: World) -> tuple[str, ...]:
    """``entry``'s row of the environment table, one cell per `TABLE_COLUMNS`."""
    settings = {**TABLE_DEFAULTS, **entry.kwargs}
    plant = str(settings["plant"])
    return (
        f"`{entry.env_id}`",
        _ESTIMATED[entry.estimate_com],
        _PLANTS.get(plant, f"plant file `{plant}`"),
        _errors_cell(entry.kwargs),
        f'`"{settings["reward_mode"]}"`',
        "on" if settings["rate_shield"] else "off",
        _ESTIMATOR_NAMES[entry.estimator],
        _BOUND_NAMES[entry.bound],
        entry.env_id.rsplit("-", 1)[1],
    )


def environment_table() -> str:
    """The docs' environment table (``docs/environments.md``, which a test holds to it): one
    Markdown row per registered world, in `WORLDS` order."""
    lines = [
        "| " + " | ".join(TABLE_COLUMNS) + " |",
        "|" + "---|" * len(TABLE_COLUMNS),
    ]
    lines += ["| " + " | ".join(table_row(w)) + " |" for w in WORLDS.values()]
    return "\n".join(lines) + "\n"


def world(env_id: str) -> World:
    """The registered world ``env_id`` (a ``massprops_env:`` prefix is allowed); ValueError
    naming the id and the known ones otherwise."""
    key = env_id.split(":", 1)[1] if env_id.startswith("massprops_env:") else env_id
    if key not in WORLDS:
        import difflib

        close = difflib.get_close_matches(key, list(WORLDS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown world id {env_id!r}{hint}; known: {', '.join(WORLDS)}")
    return WORLDS[key]
