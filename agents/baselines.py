"""Non-learning baselines for the PPO excitation policies: an offline-optimized open-loop jet
timeline and a model-based greedy information planner.

Both implement the `agents.rollout.Policy` protocol, so `rollout` evaluates them exactly as it
evaluates the scripted maneuvers and the trained agents (same plants, same gyro noise).

- ``openloop`` (`agents.openloop`: `optimize_openloop`, `OpenLoopPlan`, `OpenLoopPolicy`,
  also importable from here): one action per decision step, found by the cross-entropy
  method on *training* plants only (seeds from ``plant_seed_base``, 900_000 by default,
  disjoint from evaluation near 100_000 and validation near 500_000), then replayed blind on
  other plants. It is the strongest thing a fixed maneuver can do under the env's budget: the
  paper's triple spin-up is one point of its search space.
- ``greedy`` (`agents.greedy.GreedyPolicy`, also importable from here): each interval, the
  command whose predicted data most increase the information of the onboard estimator's
  regressor, predicted with the *nominal* (Table 2) model from the last measured rate; it
  reads the onboard estimator's state (which a real planner would have), never the true
  plant or the true rates.

For the information limit both come again with other objectives: ``oed`` and
``oed_posterior`` are the open-loop timeline optimized for the final Cramér–Rao bound and for
the final posterior bound under calibration priors; ``greedy_crlb`` and ``greedy_posterior``
the greedy planner scoring the same two bounds, predicted on nominal twins of the bodies
(`agents.greedy_scorers`: one scorer per objective).

As references, ``oracle``, ``oracle_crlb`` and ``oracle_posterior`` (`agents.oracle`) optimize,
for each plant of an evaluation, its own open-loop timeline on its true plant (for the LSE's
error, the Cramér–Rao bound and the posterior bound), warm-started from the population plan
above.

`make_baseline` builds every one by name (`BASELINES`). docs/results.md gives their figures on
the held-out plants, beside the commands that print them.
"""

from __future__ import annotations

from typing import Any

from agents.greedy import GreedyPolicy
from agents.greedy_scorers import COAST_RK4_STEP, CRITERIA, LOOKAHEADS  # noqa: F401
from agents.openloop import (  # noqa: F401 (the open loop's public names, also from here)
    OBJECTIVES,
    PLAN_STRUCTURE,
    POSTERIOR_FALLBACK_PRIORS,
    TRAINING_SEED_BASE,
    OpenLoopPlan,
    OpenLoopPolicy,
    OpenLoopSettings,
    evaluate_sequences,
    final_scores,
    optimize_openloop,
    planning_priors,
    resolve_env_kwargs,
)
from agents.oracle import ORACLE_NAMES, make_oracle
from massprops_env.config import EnvConfig

# ----------------------------------------------------------------------------------------------
# Registry
# ----------------------------------------------------------------------------------------------

BASELINES = (
    "greedy",
    "openloop",
    "oed",
    "greedy_crlb",
    "oed_posterior",
    "greedy_posterior",
    *ORACLE_NAMES.values(),
)
PLAN_NAMES = {"lse": "openloop", "crlb": "oed", "posterior": "oed_posterior"}
"""The baseline a loaded plan is named after, by its objective."""


def make_baseline(name: str, env_id: str, env_kwargs: dict[str, Any] | None = None, **options):
    """A baseline policy by name, for env ``env_id`` with ``env_kwargs`` over its defaults.

    - ``"openloop"``: with ``plan_path=...`` the plan saved there (ValueError if it was
      optimized for another env id or a different action mode, decision interval or episode
      length); otherwise `optimize_openloop` runs with the other ``options``, and with
      ``save_path=...`` the plan is saved there.
    - ``"oed"``: as ``"openloop"`` with ``objective="crlb"``: the timeline optimized for the
      final Cramér–Rao bound (optimal experiment design) instead of the LSE's error.
    - ``"oed_posterior"``: as ``"openloop"`` with ``objective="posterior"``: for the final
      posterior bound under calibration priors (the world's, else the flight preset's).
    - ``"greedy"``: `GreedyPolicy` (``options`` are its arguments); ``"greedy_crlb"`` the
      same planner scoring the predicted Fisher information of the rates
      (``objective="crlb"``); ``"greedy_posterior"`` scoring the predicted posterior
      bound under calibration priors (``objective="posterior"``; the world's priors, else
      the flight preset's).
    - ``"oracle"``, ``"oracle_crlb"``, ``"oracle_posterior"``: `agents.oracle.OraclePolicy`
      for the LSE's error, the Cramér–Rao bound and the posterior bound, each env's own
      timeline optimized on its true plant (`agents.oracle.make_oracle` takes the options).

    Raises ValueError for an unknown name (listing the known ones), an unknown env id or
    invalid options.
    """
    if name not in BASELINES:
        raise ValueError(f"unknown baseline {name!r}; known: {', '.join(BASELINES)}")
    if name in ORACLE_NAMES.values():
        return make_oracle(name, env_id, env_kwargs, **options)
    kwargs = resolve_env_kwargs(env_id, env_kwargs)
    if name == "greedy":
        return GreedyPolicy(**options)
    if name == "greedy_crlb":
        return GreedyPolicy(**{"objective": "crlb", "name": "greedy_crlb", **options})
    if name == "greedy_posterior":
        return GreedyPolicy(**{"objective": "posterior", "name": "greedy_posterior", **options})
    options = dict(options)
    if name == "oed":
        options.setdefault("objective", "crlb")
    if name == "oed_posterior":
        options.setdefault("objective", "posterior")
    plan_path, save_path = options.pop("plan_path", None), options.pop("save_path", None)
    if plan_path is not None:
        if options:
            raise ValueError(
                f"options {sorted(options)} are for optimizing; a plan loaded from "
                f"{str(plan_path)!r} takes none"
            )
        plan = OpenLoopPlan.load(plan_path)
        if plan.env_id != env_id:
            raise ValueError(
                f"the plan in {str(plan_path)!r} was optimized for {plan.env_id}, not {env_id}"
            )
        wanted = EnvConfig.from_kwargs(**kwargs)
        for key in PLAN_STRUCTURE:
            if getattr(plan.config, key) != getattr(wanted, key):
                raise ValueError(
                    f"the plan in {str(plan_path)!r} was optimized for "
                    f"{key}={getattr(plan.config, key)!r}, not {getattr(wanted, key)!r}"
                )
    else:
        plan = optimize_openloop(env_id, env_kwargs, **options)
        if save_path is not None:
            plan.save(save_path)
    objective = plan.settings.get("objective", "lse")
    return OpenLoopPolicy(plan, name=PLAN_NAMES.get(objective, name))
