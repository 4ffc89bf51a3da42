"""How the env scores a decision interval: the reward's mode, weights and caps (SI units, eps
and bounds in percent). See `batch` for the formula."""

from __future__ import annotations

from dataclasses import dataclass

from massprops_env.core.engine.objective import OBJECTIVES, objective_name

REWARD_MODES = OBJECTIVES
"""The reward's modes: the objectives (`objective.Objective`)."""


def check(ok: bool, name: str, value, why: str) -> None:
    """ValueError ``name=value: why`` unless ``ok``."""
    if not ok:
        raise ValueError(f"{name}={value!r}: {why}")


@dataclass(frozen=True, eq=False)
class RewardParams:
    """How a decision interval is scored (the reward formula above).

    Attributes:
        mode: an objective (`objective.Objective`): "lse" (the decrease of log10 cond(Phi)
            and log10 eps of the onboard LSE), "crlb" (the decrease of log10 of the
            Cramér–Rao bound of the data so far; needs the information tracked) or
            "posterior" (the decrease of the mean log10 of the posterior bounds posterior_I,
            posterior_shape and, with the c.m., posterior_R; needs the information tracked
            and priors on the calibration).
        cond_weight: weight of the decrease of log10 cond(Phi) ("lse" mode).
        error_weight: weight of the decrease of log10 eps, or of log10 of the bound (both in
            percent).
        propellant_cost: subtracted per jet-second fired.
        rate_limit_penalty: subtracted when the rate limit is exceeded.
        log10_cond_cap: log10 cond(Phi) is capped here (also while Phi is rank-deficient).
        error_floor_percent: eps below this counts as this, percent.
        error_cap_percent: eps above this (or while Phi is rank-deficient) counts as this, %.
    """

    mode: str = "lse"
    cond_weight: float = 0.5
    error_weight: float = 1.0
    propellant_cost: float = 0.0
    rate_limit_penalty: float = 10.0
    log10_cond_cap: float = 8.0
    error_floor_percent: float = 1e-3
    error_cap_percent: float = 100.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "mode", objective_name(self.mode, "mode"))
        for name in ("cond_weight", "error_weight", "propellant_cost", "rate_limit_penalty"):
            check(getattr(self, name) >= 0, name, getattr(self, name), "must be non-negative")
        for name in ("log10_cond_cap", "error_floor_percent", "error_cap_percent"):
            check(getattr(self, name) > 0, name, getattr(self, name), "must be positive")
        check(
            self.error_floor_percent < self.error_cap_percent,
            "error_floor_percent",
            self.error_floor_percent,
            "must be below error_cap_percent",
        )
