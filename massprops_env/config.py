"""Env configuration: one frozen, validated dataclass, and the YAML loader that fills it.

Every env kwarg is a field of `EnvConfig`; `gym.make(id, **kwargs)` and the YAML files in
``configs/`` go through the same validation, so an unknown key or a bad value raises a
ValueError naming the field. ``EnvConfig.episode_params()`` hands the core its own
parameters (SI units).
"""

from __future__ import annotations

import difflib
import importlib.resources
import math
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

import yaml

from massprops_env.core.engine.objective import objective_name
from massprops_env.core.physics.jet_select import ACTION_MODES
from massprops_env.core.world.plants import PLANT_CHOICES

# The ids live with their worlds (`massprops_env.worlds`) and stay importable from here.
from massprops_env.worlds import FULL_ENV_ID as FULL_ENV_ID
from massprops_env.worlds import INERTIA_ENV_ID as INERTIA_ENV_ID
from massprops_env.worlds import WORLDS

if TYPE_CHECKING:
    from massprops_env.core.engine.params import EpisodeParams
    from massprops_env.core.world.calibration import Priors
    from massprops_env.core.world.errors import ErrorSources

ESTIMATORS = ("lse", "bias_compensated")


def _config_dir() -> Path:
    """The project's configs: in a source checkout (an editable install) the repository's
    ``configs/`` folder beside this package, else the installed package data
    ``massprops_env.configs`` (a wheel, where pyproject.toml maps that folder)."""
    source = Path(__file__).resolve().parent.parent / "configs"
    if (source / "__init__.py").is_file() and (source / "env").is_dir():
        return source
    return Path(str(importlib.resources.files("massprops_env.configs")))


CONFIG_DIR = _config_dir()
CONFIG_KINDS = ("env", "train", "sweep", "rl_zoo")
"""The folders of `CONFIG_DIR`: env variants and error presets, training runs, sweeps, and
rl-zoo3 hyperparameters."""


def config_names(kind: str) -> tuple[str, ...]:
    """The names of the shipped configs of one kind (``CONFIG_KINDS``), sorted."""
    if kind not in CONFIG_KINDS:
        raise ValueError(f"unknown config kind {kind!r}; known: {', '.join(CONFIG_KINDS)}")
    return tuple(sorted(p.stem for p in (CONFIG_DIR / kind).glob("*.y*ml")))


def config_path(name_or_path: str | Path, kind: str) -> Path:
    """The config file a user means: an existing file as given, else a bare name (no folder,
    no suffix) of the shipped configs of ``kind`` (``configs/<kind>/<name>.yaml``).

    Raises ValueError naming the file or name, with the shipped names (and a close match).
    """
    path = Path(name_or_path)
    if path.is_file():
        return path
    if path.suffix or len(path.parts) != 1:
        raise ValueError(f"{kind} config file {str(path)!r} does not exist")
    known = config_names(kind)
    for suffix in (".yaml", ".yml"):
        shipped = CONFIG_DIR / kind / f"{path}{suffix}"
        if shipped.is_file():
            return shipped
    close = difflib.get_close_matches(str(path), known, n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ValueError(
        f"unknown {kind} config {str(path)!r}{hint}: not a file, nor one of the shipped "
        f"{kind} configs: {', '.join(known)}"
    )


_POSITIVE = (
    "episode_duration",
    "decision_interval",
    "rate_limit_deg_s",
    "gyro_rate_hz",
    "log10_cond_cap",
    "error_cap_percent",
    "error_floor_percent",
)
_NON_NEGATIVE = (
    "jet_budget",
    "rate_limit_penalty",
    "axis_tilt_deg",
    "com_offset_m",
    "gyro_noise_deg_s",
    "cond_weight",
    "error_weight",
    "propellant_cost",
)
ERROR_FIELDS = (
    "thrust_error",
    "jet_misalignment_deg",
    "gyro_bias_range_deg_s",
    "gyro_scale_error",
    "gyro_misalignment_deg",
    "gyro_quantization_deg_s",
    "gravity_gradient_torque_nm",
    "aero_torque_nm",
    "solar_torque_nm",
)
"""The true plant's errors (`core.errors`): all 0 (off) by default, drawn per episode."""
_FRACTIONS = ("thrust_error", "gyro_scale_error")
_ANGLES_DEG = ("jet_misalignment_deg", "gyro_misalignment_deg")


@dataclass(frozen=True)
class EnvConfig:
    """Arguments of the SAFER envs (SI units unless the name says otherwise).

    Attributes:
        estimate_com: estimate the centre of mass too (the full env) instead of knowing it.
        episode_duration: episode length, s (60 for the inertia env, 64 for the full env).
        decision_interval: time one action is held, s; a whole number of gyro samples.
        action_mode: "discrete" (13 elementary commands) or "multidiscrete" (one choice per
            rotation and translation axis, through the jet-select rules).
        jet_budget: propellant, jet-seconds (one jet firing for one second).
        rate_limit_deg_s: body-rate safety limit on |w|, deg/s; exceeding it ends the episode.
        rate_limit_penalty: reward subtracted when the rate limit ends an episode.
        plant: the plants the episodes fly: "randomized" (drawn each episode around Table 2,
            by the three fields below), "nominal" (Table 2 exactly), "population" (drawn each
            episode from the crew population, `massprops_env.core.world.population`), or the path
            of a plant file (YAML, `massprops_env.plant_files`: each episode flies one of its
            plants, drawn uniformly, unless a reset names one).
        moment_spread: principal moments are Table 2's times U(1 - spread, 1 + spread).
        axis_tilt_deg: principal axes are Table 2's turned by up to this angle, deg.
        com_offset_m: c.m. is Table 2's plus U(-offset, offset) per axis, m.
        population_spread: the crew population's ranges scaled by this factor (>= 1) about
            its nominal member (`CrewPopulation.widened`; 1: the population itself, 1.5: the
            out-of-range plants), for ``plant="population"`` (and a reset that asks for the
            population).
        rate_shield: before every decision interval, mask the commands that could take any
            of the plants above past ``rate_limit_deg_s`` (the env's docstring states the
            guarantee); a masked command is flown as a coast (``info["shielded"]``).
        estimator: "lse" (the paper's) or "bias_compensated".
        observe_estimator: add log10 cond, the normalized estimate and its SDs to the observation.
        reward_mode: the objective the reward follows (`massprops_env.core.engine.objective`):
            "lse" (the onboard estimator's progress), "crlb" (the decrease of log10 of the
            Cramér–Rao bound of the data so far on the true plant) or "posterior" (the
            decrease of log10 of its posterior bound under ``priors``). "information", the
            earlier name of "crlb", is accepted with a DeprecationWarning.
        track_information: report the Cramér–Rao bounds (``info["crlb_I"]``, ``"crlb_R"``)
            every step (always on with the "crlb" and "posterior" rewards); with
            priors in play also the posterior bounds (``info["posterior_I"]``, ...).
        priors: what the flight computer assumes about the calibration (its priors, Gaussian
            with the SDs of `massprops_env.core.world.calibration.Priors.from_sources`): None (the
            world's own error bounds, those of the error fields below, when any is on; none in
            the clean world), an error preset's name (``configs/env/<name>.yaml``'s error
            fields, e.g. "flight"), or explicit bounds: a mapping of error fields
            (`ERROR_FIELDS`, in their units; the ones left out are 0). A zero bound means
            known exactly; priors are in play when some bound with a prior is nonzero.
        record_episode: put the episode's gyro samples and commands into its last step's
            info (``info["recording"]``), for running any estimator on them afterwards.
        gyro_noise_deg_s: gyro white noise SD per axis, deg/s.
        gyro_bias_deg_s: constant gyro bias per axis, deg/s.
        gyro_rate_hz: gyro sample rate, Hz.
        n_substeps: RK4 steps per gyro sample.
        cond_weight: reward weight of the decrease of log10 cond(Phi).
        error_weight: reward weight of the decrease of log10 eps (percent).
        propellant_cost: reward subtracted per jet-second fired.
        log10_cond_cap: log10 cond(Phi) is capped here (also while Phi is rank-deficient).
        error_floor_percent: eps below this counts as this in the reward, percent.
        error_cap_percent: eps above this (or while rank-deficient) counts as this, percent.
        thrust_error: each jet's thrust is the nominal times 1 + U(-e, e) per episode,
            fraction in [0, 1).
        jet_misalignment_deg: each jet's direction is turned by U(0, a) about a random axis
            perpendicular to it per episode, deg in [0, 90].
        gyro_bias_range_deg_s: each gyro axis's bias is U(-b, b) per episode (on top of
            ``gyro_bias_deg_s``), deg/s.
        gyro_scale_error: each gyro axis's scale factor is 1 + U(-s, s) per episode,
            fraction in [0, 1).
        gyro_misalignment_deg: each gyro sensing axis is turned by U(0, a) about a random
            axis perpendicular to it per episode, deg in [0, 90].
        gyro_quantization_deg_s: gyro samples are rounded to multiples of this, deg/s per
            count (0: none).
        gravity_gradient_torque_nm: a constant torque of this magnitude in a random body
            direction per episode, N m (Table 6's gravity gradient: 0.76e-4).
        aero_torque_nm: the same for aerodynamic drag, N m (Table 6: 7.0e-4).
        solar_torque_nm: the same for solar radiation pressure, N m (Table 6: 0.05e-4).

    The error fields describe the true plant only: the estimators (the env's and any run
    on a recording) are given the nominal jets and gyro, as a flight computer is.
    """

    estimate_com: bool = False
    episode_duration: float = 60.0
    decision_interval: float = 1.0
    action_mode: str = "discrete"
    jet_budget: float = 30.0
    rate_limit_deg_s: float = 60.0
    rate_limit_penalty: float = 10.0
    plant: str = "randomized"
    moment_spread: float = 0.1
    axis_tilt_deg: float = 10.0
    com_offset_m: float = 0.02
    population_spread: float = 1.0
    rate_shield: bool = False
    estimator: str = "lse"
    observe_estimator: bool = False
    reward_mode: str = "lse"
    track_information: bool = False
    priors: str | dict[str, float] | None = None
    record_episode: bool = False
    gyro_noise_deg_s: float = 0.1
    gyro_bias_deg_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    gyro_rate_hz: float = 50.0
    n_substeps: int = 1
    cond_weight: float = 0.5
    error_weight: float = 1.0
    propellant_cost: float = 0.0
    log10_cond_cap: float = 8.0
    error_floor_percent: float = 1e-3
    error_cap_percent: float = 100.0
    thrust_error: float = 0.0
    jet_misalignment_deg: float = 0.0
    gyro_bias_range_deg_s: float = 0.0
    gyro_scale_error: float = 0.0
    gyro_misalignment_deg: float = 0.0
    gyro_quantization_deg_s: float = 0.0
    gravity_gradient_torque_nm: float = 0.0
    aero_torque_nm: float = 0.0
    solar_torque_nm: float = 0.0

    def __post_init__(self) -> None:
        check_field_types(self, int_minimum=1)
        bias = self.gyro_bias_deg_s
        ok = isinstance(bias, (list, tuple)) and len(bias) == 3
        ok = ok and all(isinstance(b, (int, float)) and math.isfinite(b) for b in bias)
        _require(ok, "gyro_bias_deg_s", bias, "must be three finite numbers (deg/s)")
        object.__setattr__(self, "gyro_bias_deg_s", tuple(float(b) for b in bias))
        _require(isinstance(self.plant, str), "plant", self.plant, "must be a string")
        if self.plant not in PLANT_CHOICES:
            self.plant_file_plants()  # a plant file, or a ValueError naming the field
        _require(
            self.population_spread >= 1,
            "population_spread",
            self.population_spread,
            "must be at least 1",
        )
        if self.population_spread != 1:
            from massprops_env.core.world.plants import crew_population

            crew_population(self.population_spread)  # a valid population, or a ValueError
        object.__setattr__(self, "reward_mode", objective_name(self.reward_mode, "reward_mode"))
        for name, choices in (("action_mode", ACTION_MODES), ("estimator", ESTIMATORS)):
            _require(
                getattr(self, name) in choices,
                name,
                getattr(self, name),
                f"must be one of {choices}",
            )
        for name in _POSITIVE:
            _require(getattr(self, name) > 0, name, getattr(self, name), "must be positive")
        for name in _NON_NEGATIVE + ERROR_FIELDS:
            _require(getattr(self, name) >= 0, name, getattr(self, name), "must be non-negative")
        for name in _FRACTIONS:
            _require(getattr(self, name) < 1, name, getattr(self, name), "must be below 1")
        for name in _ANGLES_DEG:
            _require(getattr(self, name) <= 90, name, getattr(self, name), "must be at most 90")
        _require(
            0 <= self.moment_spread < 0.5,
            "moment_spread",
            self.moment_spread,
            "must lie in [0, 0.5)",
        )
        _require(
            self.axis_tilt_deg <= 90, "axis_tilt_deg", self.axis_tilt_deg, "must be at most 90"
        )
        _require(
            self.error_floor_percent < self.error_cap_percent,
            "error_floor_percent",
            self.error_floor_percent,
            "must be below error_cap_percent",
        )
        samples = self.decision_interval * self.gyro_rate_hz
        _require(
            abs(samples - round(samples)) < 1e-9 and round(samples) >= 1,
            "decision_interval",
            self.decision_interval,
            f"must be a whole number of gyro samples (1/{self.gyro_rate_hz:g} s)",
        )
        steps = self.episode_duration / self.decision_interval
        _require(
            abs(steps - round(steps)) < 1e-9,
            "episode_duration",
            self.episode_duration,
            f"must be a whole number of decision intervals ({self.decision_interval:g} s)",
        )
        object.__setattr__(self, "priors", _checked_priors(self.priors))
        _require(
            self.reward_mode != "posterior" or self.calibration_priors() is not None,
            "reward_mode",
            self.reward_mode,
            f"needs priors on the calibration, and priors={self.priors!r} puts none in play "
            "in this world (give priors a preset name such as 'flight', or nonzero bounds)",
        )

    def plant_file_plants(self):
        """The plants of the plant file ``plant`` names (`massprops_env.plant_files`), as a
        tuple of `MassProperties`; None if ``plant`` is one of the named choices. ValueError
        naming the field for a name that is neither, and the loader's error for a bad file."""
        if self.plant in PLANT_CHOICES:
            return None
        path = Path(self.plant)
        if path.suffix.lower() not in (".yaml", ".yml") and not path.is_file():
            close = difflib.get_close_matches(self.plant, PLANT_CHOICES, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"plant={self.plant!r}: must be one of {PLANT_CHOICES}{hint} or the path of a "
                "plant file (YAML)"
            )
        from massprops_env.plant_files import load_plants

        try:
            return load_plants(path)
        except ValueError as error:
            raise ValueError(f"plant={self.plant!r}: {error}") from None

    @property
    def samples_per_step(self) -> int:
        """Gyro samples per decision interval."""
        return round(self.decision_interval * self.gyro_rate_hz)

    @property
    def max_episode_steps(self) -> int:
        """Decision intervals per episode."""
        return round(self.episode_duration / self.decision_interval)

    @property
    def errors_on(self) -> bool:
        """Any true-plant error is on."""
        return any(getattr(self, name) > 0 for name in ERROR_FIELDS)

    def error_sources(self) -> ErrorSources:
        """The core's `ErrorSources` of these error fields (SI units)."""
        from massprops_env.core.world.errors import ErrorSources

        return ErrorSources(
            thrust_error=self.thrust_error,
            jet_misalignment=math.radians(self.jet_misalignment_deg),
            gyro_bias=math.radians(self.gyro_bias_range_deg_s),
            gyro_scale_error=self.gyro_scale_error,
            gyro_misalignment=math.radians(self.gyro_misalignment_deg),
            gyro_quantization=math.radians(self.gyro_quantization_deg_s),
            gravity_gradient_torque=self.gravity_gradient_torque_nm,
            aero_torque=self.aero_torque_nm,
            solar_torque=self.solar_torque_nm,
        )

    @property
    def information_tracked(self) -> bool:
        """The Fisher information is tracked (asked for, or needed by the reward)."""
        return self.track_information or self.reward_mode in ("crlb", "posterior")

    def calibration_priors(self) -> Priors | None:
        """The core's `calibration.Priors` of ``priors`` (module docstring), or None when no
        prior is in play (every bound with a prior zero)."""
        from massprops_env.core.world.calibration import Priors

        if self.priors is None:
            sources = self.error_sources()
        elif isinstance(self.priors, str):
            sources = EnvConfig(**error_preset(self.priors)).error_sources()
        else:
            sources = EnvConfig(**dict(self.priors)).error_sources()
        priors = Priors.from_sources(sources)
        return priors if priors.any else None

    def episode_params(self) -> EpisodeParams:
        """The core's parameters of these episodes, in SI units (degrees converted here).

        Imports the numerical core, which ``import massprops_env`` does not load.
        """
        from massprops_env.core.engine.params import EpisodeParams
        from massprops_env.core.engine.reward import RewardParams
        from massprops_env.core.estimation.lse import EstimatorSpec
        from massprops_env.core.physics.params import GyroParams
        from massprops_env.core.physics.safer import SaferModel
        from massprops_env.core.world.plants import PlantDistribution, crew_population

        gyro = GyroParams.from_degrees(
            self.gyro_rate_hz, self.gyro_noise_deg_s, self.gyro_bias_deg_s
        )
        model = SaferModel(gyro=gyro)
        return EpisodeParams(
            model=model,
            estimator=EstimatorSpec(
                estimate_com=self.estimate_com,
                compensate_bias=self.estimator == "bias_compensated",
                noise_sd=gyro.noise_sd,
            ),
            plants=PlantDistribution(
                model.nominal,
                self.moment_spread,
                math.radians(self.axis_tilt_deg),
                self.com_offset_m,
            ),
            plant=self.plant if self.plant in PLANT_CHOICES else "list",
            population=crew_population(self.population_spread),
            plant_list=self.plant_file_plants() or (),
            rate_shield=self.rate_shield,
            action_mode=self.action_mode,
            decision_interval=self.decision_interval,
            episode_duration=self.episode_duration,
            jet_budget=self.jet_budget,
            rate_limit=math.radians(self.rate_limit_deg_s),
            n_substeps=self.n_substeps,
            observe_estimator=self.observe_estimator,
            track_information=self.information_tracked,
            priors=self.calibration_priors(),
            record_episode=self.record_episode,
            reward=RewardParams(
                mode=self.reward_mode,
                cond_weight=self.cond_weight,
                error_weight=self.error_weight,
                propellant_cost=self.propellant_cost,
                rate_limit_penalty=self.rate_limit_penalty,
                log10_cond_cap=self.log10_cond_cap,
                error_floor_percent=self.error_floor_percent,
                error_cap_percent=self.error_cap_percent,
            ),
            errors=self.error_sources(),
        )

    def as_kwargs(self) -> dict[str, Any]:
        """The config as plain env kwargs (YAML- and JSON-friendly)."""
        out = asdict(self)
        out["gyro_bias_deg_s"] = list(self.gyro_bias_deg_s)
        if isinstance(self.priors, tuple):
            out["priors"] = dict(self.priors)
        return out

    @classmethod
    def from_kwargs(cls, defaults: dict[str, Any] | None = None, **kwargs) -> EnvConfig:
        """Build from kwargs over ``defaults``; an unknown key raises ValueError naming it."""
        check_keys(kwargs, {f.name for f in fields(cls)}, "env kwarg")
        merged = {**(defaults or {}), **kwargs}
        if isinstance(merged.get("gyro_bias_deg_s"), list):
            merged["gyro_bias_deg_s"] = tuple(merged["gyro_bias_deg_s"])
        return cls(**merged)


def _checked_priors(value: Any) -> str | tuple[tuple[str, float], ...] | None:
    """``priors`` as stored: None, a known preset name, or explicit bounds as (error field,
    value) pairs in `ERROR_FIELDS` order (from a mapping or such pairs); ValueError naming an
    unknown preset or field, or a bound that is negative, not finite or out of its range."""
    if value is None:
        return None
    if isinstance(value, str):
        if value not in ERROR_PRESETS:
            close = difflib.get_close_matches(value, ERROR_PRESETS, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(
                f"priors={value!r}: unknown error preset{hint}; known: {', '.join(ERROR_PRESETS)}"
            )
        return value
    try:
        bounds = dict(value)
    except (TypeError, ValueError):
        raise ValueError(
            f"priors={value!r}: must be None, an error preset's name or a mapping of error "
            "fields to bounds"
        ) from None
    check_keys(bounds, set(ERROR_FIELDS), "error field in priors")
    for name, bound in bounds.items():
        ok = isinstance(bound, (int, float)) and not isinstance(bound, bool)
        _require(
            ok and math.isfinite(bound) and bound >= 0,
            f"priors[{name!r}]",
            bound,
            "must be a non-negative finite bound",
        )
        if name in _FRACTIONS:
            _require(bound < 1, f"priors[{name!r}]", bound, "must be below 1")
        if name in _ANGLES_DEG:
            _require(bound <= 90, f"priors[{name!r}]", bound, "must be at most 90")
    return tuple((name, float(bounds[name])) for name in ERROR_FIELDS if name in bounds)


def check_field_types(obj: Any, int_minimum: int = 0) -> None:
    """ValueError naming the first field of the dataclass ``obj`` whose value does not fit its
    annotation ("bool", "int" >= ``int_minimum``, finite "float"); floats are stored as float."""
    for f in fields(obj):
        value = getattr(obj, f.name)
        if f.type == "bool":
            _require(isinstance(value, bool), f.name, value, "must be true or false")
        elif f.type == "int":
            ok = isinstance(value, int) and not isinstance(value, bool) and value >= int_minimum
            why = {0: "a non-negative integer", 1: "a positive integer"}.get(
                int_minimum, f"an integer >= {int_minimum}"
            )
            _require(ok, f.name, value, f"must be {why}")
        elif f.type == "float":
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            _require(ok and math.isfinite(value), f.name, value, "must be a finite number")
            object.__setattr__(obj, f.name, float(value))


def _require(ok: bool, name: str, value: Any, why: str) -> None:
    if not ok:
        raise ValueError(f"{name}={value!r}: {why}")


def check_keys(given: dict[str, Any], allowed: set[str], what: str) -> None:
    """ValueError naming the first key of ``given`` not in ``allowed`` (with a suggestion)."""
    for key in given:
        if key not in allowed:
            close = difflib.get_close_matches(str(key), sorted(allowed), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise ValueError(f"unknown {what} {key!r}{hint}; known: {', '.join(sorted(allowed))}")


ENV_DEFAULTS = {env_id: EnvConfig(**world.kwargs) for env_id, world in WORLDS.items()}
"""Each registered id's default config (its spec's kwargs): its world's
(`massprops_env.worlds.WORLDS`) kwargs over `EnvConfig`'s defaults, validated."""


def check_env_id(env_id: Any, source: str = "") -> str:
    """``env_id`` if it is a registered id (`ENV_DEFAULTS`), else a ValueError naming it (and
    ``source``, e.g. the file it came from), with a close match and the known ids."""
    if isinstance(env_id, str) and env_id in ENV_DEFAULTS:
        return env_id
    where = f" in {source}" if source else ""
    close = difflib.get_close_matches(str(env_id), list(ENV_DEFAULTS), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ValueError(
        f"env_id={env_id!r}{where}: must be one of the registered ids{hint}: "
        f"{', '.join(ENV_DEFAULTS)}"
    )


def read_yaml(path: str | Path) -> dict[str, Any]:
    """A YAML file's top-level mapping, with errors that name the file."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"config file {str(path)!r} does not exist")
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as error:
        raise ValueError(f"config file {str(path)!r} is not valid YAML: {error}") from None
    if not isinstance(data, dict):
        raise ValueError(f"config file {str(path)!r} must hold a mapping at the top level")
    return data


def env_section(data: dict[str, Any], source: str = "config") -> tuple[str, dict[str, Any]]:
    """Validate an ``{env_id, env_kwargs}`` mapping; returns (env_id, full kwargs)."""
    check_keys(data, {"env_id", "env_kwargs"}, f"key in {source}")
    env_id = check_env_id(data.get("env_id", INERTIA_ENV_ID), source)
    kwargs = data.get("env_kwargs") or {}
    if not isinstance(kwargs, dict):
        raise ValueError(f"env_kwargs in {source} must be a mapping, got {kwargs!r}")
    try:
        config = EnvConfig.from_kwargs(ENV_DEFAULTS[env_id].as_kwargs(), **kwargs)
    except ValueError as error:
        raise ValueError(f"{source}: {error}") from None
    return env_id, config.as_kwargs()


SINGLE_SOURCE_PRESETS = (
    "thrust_error",
    "jet_misalignment",
    "gyro_bias",
    "gyro_scale",
    "gyro_misalignment",
    "gyro_quantization",
    "gravity_gradient",
    "aero_drag",
    "solar_pressure",
)
"""The presets in ``configs/env/`` that each turn one error source on at its flight value."""
ERROR_PRESETS = ("paper", "flight", "bias_and_torques", *SINGLE_SOURCE_PRESETS)
"""Every error preset: none ("paper"), all ("flight"), the gyro bias with Table 6's torques,
and each single source."""


def error_preset(name: str) -> dict[str, float]:
    """The error fields (`ERROR_FIELDS`, every one given) of a named preset.

    Raises ValueError naming an unknown preset, or a preset file that sets anything but
    error fields (a preset describes the world, not the env's other settings).
    """
    if name not in ERROR_PRESETS:
        close = difflib.get_close_matches(str(name), ERROR_PRESETS, n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ValueError(f"unknown error preset {name!r}{hint}; known: {', '.join(ERROR_PRESETS)}")
    path = config_path(name, "env")
    kwargs = read_yaml(path).get("env_kwargs") or {}
    check_keys(kwargs, set(ERROR_FIELDS), f"error field in {path}")
    defaults = EnvConfig()
    config = EnvConfig(**{**{f: getattr(defaults, f) for f in ERROR_FIELDS}, **kwargs})
    return {f: getattr(config, f) for f in ERROR_FIELDS}


def load_env_config(path: str | Path) -> tuple[str, dict[str, Any]]:
    """Load an env variant from YAML into ``(env_id, kwargs)`` for ``gym.make(env_id, **kwargs)``.

    The file holds ``env_id`` (default the inertia env) and ``env_kwargs``, a mapping of
    `EnvConfig` fields over that id's defaults. A bare name such as ``"nominal"`` is one of
    the shipped ``configs/env/`` files (`config_path`). Unknown keys and invalid values raise
    ValueError naming the file and the field.
    """
    path = config_path(path, "env")
    return env_section(read_yaml(path), source=str(path))
