"""Validation during training, whatever the trainer (SB3 or RLlib): the same plants every
time, the score the evaluation reports, the history in evaluations.npz and its plot."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from agents.config import TrainConfig

HISTORY_KEYS = (
    "timesteps",
    "eps_I_median",
    "eps_R_median",
    "crlb_I_median",
    "crlb_R_median",
    "posterior_I_median",
    "posterior_shape_median",
    "score",
    "wall_seconds",
)
"""What every validation appends to evaluations.npz; ``wall_seconds`` is the wall time since
the validator was built, at the start of training (NaN in runs that predate it)."""


def mean_log(first: np.ndarray, second: np.ndarray | None) -> np.ndarray:
    """log10 of ``first``, or the mean of log10 of both (errors or bounds, percent)."""
    log = np.log10(np.maximum(first, 1e-12))
    if second is not None:
        log = 0.5 * (log + np.log10(np.maximum(second, 1e-12)))
    return log


class Validator:
    """Runs a deterministic policy on the validation plants (seeds eval.seed ...) and
    scores it: the median of log10 eps (eps_I; in the full env the mean of log10 eps_I and
    log10 eps_R), the quantity the evaluation reports, not the mean return; with the
    "crlb" reward, of log10 of the Cramér–Rao bound (crlb_I, crlb_R) instead; with
    the "posterior" reward, the mean of log10 of the posterior bounds (posterior_I,
    posterior_shape, and posterior_R in the full env), what that reward pays. A
    rate-limit violation counts as a 100 % error. Every evaluation is appended to
    ``run_dir/evaluations.npz``."""

    def __init__(self, config: TrainConfig, run_dir: Path):
        from massprops_env.vector_env import SaferVectorEnv

        self.config = config
        self.run_dir = run_dir
        self.env = SaferVectorEnv(
            num_envs=config.eval.n_episodes, **config.env_kwargs, autoreset_mode="SameStep"
        )
        self.reward_mode = self.env.config.reward_mode
        self.best = np.inf
        self.history: dict[str, list] = {key: [] for key in HISTORY_KEYS}
        self.rate_violations = 0  # in the last evaluation
        self.started = time.perf_counter()

    def evaluate(self, policy, timesteps: int) -> tuple[dict[str, float], bool]:
        """Evaluate ``policy`` (an `agents.rollout.Policy`) after ``timesteps`` steps; returns
        this evaluation's record (the history's last entries) and whether it is the best."""
        from agents.rollout import rollout

        results = rollout(policy, self.env, seed=self.config.eval.seed)
        if self.reward_mode == "posterior":  # what the run learns: the posterior bound
            bounds = [results.posterior_I, results.posterior_shape, results.posterior_R]
            scored = np.mean([mean_log(b, None) for b in bounds if b is not None], axis=0)
        elif self.reward_mode == "crlb":  # the Cramér–Rao bound
            scored = mean_log(results.crlb_I, results.crlb_R)
        else:
            scored = mean_log(results.eps_I, results.eps_R)
        log_eps = np.where(results.rate_violation, 2.0, scored)
        record = {
            "timesteps": int(timesteps),
            "eps_I_median": float(np.median(results.eps_I)),
            "eps_R_median": _median_or_nan(results.eps_R),
            "crlb_I_median": _median_or_nan(results.crlb_I),
            "crlb_R_median": _median_or_nan(results.crlb_R),
            "posterior_I_median": _median_or_nan(results.posterior_I),
            "posterior_shape_median": _median_or_nan(results.posterior_shape),
            "score": float(np.median(log_eps)),
            "wall_seconds": time.perf_counter() - self.started,
        }
        for key, value in record.items():
            self.history[key].append(value)
        np.savez(
            self.run_dir / "evaluations.npz", **{k: np.asarray(v) for k, v in self.history.items()}
        )
        improved = record["score"] < self.best
        if improved:
            self.best = record["score"]
        self.rate_violations = int(results.rate_violation.sum())
        return record, improved


def _median_or_nan(values: np.ndarray | None) -> float:
    return np.nan if values is None else float(np.median(values))


def write_training_curve(run_dir: Path, config: TrainConfig) -> Path | None:
    """training_curve.png: the validation median errors (and bounds, where tracked) against
    environment steps."""
    path = run_dir / "evaluations.npz"
    if not path.exists():
        return None
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = np.load(path)
    fig, ax = plt.subplots(figsize=(6.4, 3.6), dpi=110)
    ax.semilogy(data["timesteps"], data["eps_I_median"], "o-", label="validation median ε(I)")
    if np.isfinite(data["eps_R_median"]).any():
        ax.semilogy(data["timesteps"], data["eps_R_median"], "s-", label="validation median ε(R)")
    for key, label in (
        ("crlb_I_median", "crlb_I"),
        ("crlb_R_median", "crlb_R"),
        ("posterior_I_median", "posterior_I"),
        ("posterior_shape_median", "posterior_shape"),
    ):
        if key in data and np.isfinite(data[key]).any():
            ax.semilogy(data["timesteps"], data[key], "--", label=f"validation median {label}")
    ax.set_xlabel("environment steps")
    ax.set_ylabel("ε, %")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"PPO on {config.env_id}: {config.eval.n_episodes} validation plants")
    ax.legend(fontsize=8)
    fig.tight_layout()
    out = run_dir / "training_curve.png"
    fig.savefig(out)
    plt.close(fig)
    return out
