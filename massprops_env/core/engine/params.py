"""What a set of SAFER episodes is: `EpisodeParams`, the engine's parameters in SI units, and
their validation. The Gymnasium layer's `EnvConfig` converts to it with
``EnvConfig.episode_params()``; the engine (`batch.EpisodeBatch`) takes its numbers from it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from massprops_env.core.engine.reward import RewardParams, check
from massprops_env.core.estimation.lse import EstimatorSpec
from massprops_env.core.physics.jet_select import ACTION_MODES
from massprops_env.core.physics.params import MassProperties
from massprops_env.core.physics.safer import SaferModel
from massprops_env.core.world.calibration import Priors
from massprops_env.core.world.errors import ErrorSources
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
        episode_duration: episode length, s (a whole number of decision intervals).
        jet_budget: propellant, jet-seconds.
        rate_limit: body-rate limit on |w|, rad/s.
        n_substeps: RK4 steps per gyro sample.
        observe_estimator: the observation carries the estimator's state.
        track_information: track the Fisher information of the data so far on the true plant, and
            its Cramér–Rao bounds (required by the "crlb" reward).
        priors: the flight computer's priors on the calibration (`calibration.Priors`), or
            None. With the information tracked and some prior nonzero, the step also follows
            the posterior (Van Trees) bounds of the data so far (`running_posterior`;
            required by the "posterior" reward).
        record_episode: keep every gyro sample and command of the episode
            (`EpisodeBatch.recording`).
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
    episode_duration: float = 60.0
    jet_budget: float = 30.0
    rate_limit: float = math.radians(60.0)
    n_substeps: int = 1
    observe_estimator: bool = False
    track_information: bool = False
    priors: Priors | None = None
    record_episode: bool = False
    reward: RewardParams = field(default_factory=RewardParams)
    errors: ErrorSources = field(default_factory=ErrorSources)
    samples_per_step: int = field(init=False)
    max_steps: int = field(init=False)

    def __post_init__(self) -> None:
        self._check_plant()
        self._check_switches()
        samples, steps = self._check_times()
        self._check_reward()
        object.__setattr__(self, "samples_per_step", round(samples))
        object.__setattr__(self, "max_steps", round(steps))

    def _check_plant(self) -> None:
        """The plant choice, its population and its plant list."""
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

    def _check_switches(self) -> None:
        """The rate shield and the action mode."""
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

    def _check_times(self) -> tuple[float, float]:
        """The interval, duration, limits and budget; (gyro samples per interval, intervals
        per episode)."""
        for name in ("decision_interval", "episode_duration", "rate_limit"):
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
        steps = self.episode_duration / self.decision_interval
        check(
            abs(steps - round(steps)) < _WHOLE and round(steps) >= 1,
            "episode_duration",
            self.episode_duration,
            "must be a whole number of decision intervals",
        )
        return samples, steps

    def _check_reward(self) -> None:
        """What the reward mode needs: the information tracked and the priors."""
        check(
            self.track_information or self.reward.mode not in ("crlb", "posterior"),
            "track_information",
            self.track_information,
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

    @property
    def posterior(self) -> bool:
        """The posterior bounds are followed: the information is tracked and some prior is
        nonzero."""
        return self.track_information and self.priors is not None and self.priors.any
