"""Time to quality: the held-out median error against wall-clock seconds of compute, for PPO
runs, the cross-entropy open-loop timeline (`agents.baselines.optimize_openloop`) and the
levels that need no training (the triple spin-up, the greedy planner, the oracle).

- A PPO run folder contributes one point per checkpoint (``checkpoints/ppo_<steps>_steps.zip``)
  and its final model, each flown on the held-out plants with its deterministic policy. A
  checkpoint's wall time is read off the run's validation history (evaluations.npz, whose
  ``wall_seconds`` counts from the start of training), interpolated in steps; the final
  model's is the last validation's. Validation is part of that time, as it is of training.
- The open-loop timeline contributes one point per generation count in ``generations``:
  `optimize_openloop` with the same seed and that many generations (its first g generations
  are the same whatever the total), timed by the plan's own ``wall_time_s``.
- The levels are `agents.evaluate.evaluate_policies` of the named policies on the same
  plants; they are drawn as horizontal lines.

Every point is the median eps(I) of the env's onboard LSE over the same held-out plants and
gyro noise (env i reset with seed START + i). `time_to_quality` returns the summary,
`format_table` renders it and `write_figure` draws it; ``scripts/time_to_quality.py`` is the
command.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import yaml

DEFAULT_GENERATIONS = (2, 5, 10, 20, 40)
DEFAULT_LEVELS = ("triple", "greedy", "oracle")
_CHECKPOINT = re.compile(r"ppo_(\d+)_steps\.zip$")


def run_checkpoints(run_dir: Path) -> list[tuple[int, float, Path]]:
    """(steps, wall seconds, model path) of every checkpoint and the final model of a run
    folder, by steps; ValueError if the folder has no validation history with wall times."""
    run_dir = Path(run_dir)
    history_path = run_dir / "evaluations.npz"
    if not history_path.exists():
        raise ValueError(f"{str(run_dir)!r}: no evaluations.npz (not a training run folder?)")
    history = np.load(history_path)
    if "wall_seconds" not in history or not np.isfinite(history["wall_seconds"]).all():
        raise ValueError(
            f"{str(run_dir)!r}: its validation history has no wall times (a run trained "
            "before they were recorded)"
        )
    steps, seconds = np.asarray(history["timesteps"]), np.asarray(history["wall_seconds"])
    points = []
    for path in sorted((run_dir / "checkpoints").glob("ppo_*_steps.zip")):
        match = _CHECKPOINT.search(path.name)
        if match:
            at = int(match.group(1))
            points.append((at, float(np.interp(at, steps, seconds)), path))
    final = run_dir / "final_model.zip"
    if final.exists():
        points.append((int(steps[-1]), float(seconds[-1]), final))
    if not points:
        raise ValueError(f"{str(run_dir)!r}: no checkpoints and no final model")
    return sorted(points, key=lambda point: point[0])


def _held_out_median(policy, env, start: int) -> float:
    from agents.rollout import rollout

    return float(np.median(rollout(policy, env, seed=start).eps_I))


def ppo_curve(run_dir: Path, env, start: int) -> list[dict[str, Any]]:
    """One point per checkpoint of ``run_dir`` (see `run_checkpoints`): steps, seconds and
    the held-out median eps(I), percent, in ``env`` reset with seed ``start``."""
    from stable_baselines3 import PPO

    from agents.rollout import SB3Policy

    curve = []
    for steps, seconds, path in run_checkpoints(run_dir):
        policy = SB3Policy(PPO.load(path, device="cpu"), name=path.stem)
        median = _held_out_median(policy, env, start)
        curve.append({"steps": steps, "seconds": seconds, "eps_I_median": median})
    return curve


def openloop_curve(
    env_id: str, env_kwargs: dict[str, Any], env, start: int, generations=DEFAULT_GENERATIONS
) -> list[dict[str, Any]]:
    """One point per entry of ``generations``: the CEM timeline after that many generations
    (default settings, seed 0), its optimization seconds and held-out median eps(I)."""
    from agents.baselines import OpenLoopPolicy, optimize_openloop

    curve = []
    for count in generations:
        plan = optimize_openloop(env_id, env_kwargs, generations=int(count))
        median = _held_out_median(OpenLoopPolicy(plan), env, start)
        curve.append(
            {"generations": int(count), "seconds": plan.wall_time_s, "eps_I_median": median}
        )
    return curve


def time_to_quality(
    runs: list[Path],
    seeds: tuple[int, int],
    levels: tuple[str, ...] = DEFAULT_LEVELS,
    generations: tuple[int, ...] = DEFAULT_GENERATIONS,
    progress=None,
) -> dict[str, Any]:
    """The summary: every run's curve, the open-loop curve and the levels, on held-out plants
    ``seeds`` = (START, COUNT), in the env the runs were trained on (they must agree)."""
    from agents.evaluate import check_policy_spec, evaluate_policies
    from massprops_env.vector_env import SaferVectorEnv

    report = progress or (lambda done, total, label: None)
    if not runs:
        raise ValueError("time_to_quality needs at least one PPO run folder")
    for spec in levels:
        check_policy_spec(spec)
    configs = []
    for run in runs:
        config_file = Path(run) / "config.yaml"
        if not config_file.exists():
            raise ValueError(f"{str(run)!r}: no config.yaml (not a training run folder?)")
        configs.append(yaml.safe_load(config_file.read_text()))
        run_checkpoints(Path(run))  # a clear error before any work
    env_id, env_kwargs = configs[0]["env_id"], configs[0]["env_kwargs"]
    for run, config in zip(runs, configs, strict=True):
        if (config["env_id"], config["env_kwargs"]) != (env_id, env_kwargs):
            raise ValueError(f"{str(run)!r} was trained on another env than {str(runs[0])!r}")
    start, count = seeds
    env = SaferVectorEnv(num_envs=count, **env_kwargs, autoreset_mode="SameStep")
    total = len(runs) + 2
    curves = {}
    for done, run in enumerate(runs):
        report(done, total, Path(run).name)
        curves[Path(run).name] = ppo_curve(Path(run), env, start)
    report(len(runs), total, "openloop")
    openloop = openloop_curve(env_id, env_kwargs, env, start, generations)
    report(len(runs) + 1, total, "levels")
    evaluated = evaluate_policies(list(levels), env_id, env_kwargs, seeds)
    report(total, total, "")
    return {
        "env_id": env_id,
        "env_kwargs": env_kwargs,
        "seeds": list(seeds),
        "ppo": curves,
        "openloop": openloop,
        "levels": {
            name: float(np.median(result.results.eps_I)) for name, result in evaluated.items()
        },
    }


def _time_to_reach(curve: list[dict[str, Any]], level: float) -> float | None:
    """Seconds of the first point of ``curve`` at or below ``level`` (None if none is)."""
    for point in curve:
        if point["eps_I_median"] <= level:
            return point["seconds"]
    return None


def format_table(summary: dict[str, Any]) -> str:
    """Markdown: per PPO run and the open loop, the final held-out median eps(I), its ratio to
    the triple spin-up's and the oracle's, and the seconds to reach the open loop's final
    level and 1.1x the oracle's."""
    levels = summary["levels"]
    triple, oracle = levels.get("triple"), levels.get("oracle")
    openloop_final = summary["openloop"][-1]["eps_I_median"]
    headers = [
        "method",
        "seconds",
        "ε(I) median %",
        "/ triple",
        "/ oracle",
        "s to openloop's level",
        "s to 1.1x oracle",
    ]
    rows = []
    curves = {
        **{f"PPO {name}": c for name, c in summary["ppo"].items()},
        "openloop (CEM)": summary["openloop"],
    }
    for name, curve in curves.items():
        last = curve[-1]
        reach = _time_to_reach(curve, openloop_final)
        near = None if oracle is None else _time_to_reach(curve, 1.1 * oracle)
        rows.append(
            [
                name,
                f"{last['seconds']:.0f}",
                f"{last['eps_I_median']:.3g}",
                "" if triple is None else f"{last['eps_I_median'] / triple:.3f}",
                "" if oracle is None else f"{last['eps_I_median'] / oracle:.3f}",
                "-" if reach is None else f"{reach:.0f}",
                "-" if near is None else f"{near:.0f}",
            ]
        )
    for name, median in levels.items():
        rows.append(
            [
                name,
                "",
                f"{median:.3g}",
                "" if triple is None else f"{median / triple:.3f}",
                "" if oracle is None else f"{median / oracle:.3f}",
                "",
                "",
            ]
        )
    lines = ["| " + " | ".join(headers) + " |", "|" + "---|" * len(headers)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def write_figure(summary: dict[str, Any], path: Path) -> Path:
    """The held-out median eps(I) against wall-clock seconds, log-log, levels as lines."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7.0, 4.2), dpi=110)
    for index, (name, curve) in enumerate(summary["ppo"].items()):
        ax.loglog(
            [p["seconds"] for p in curve],
            [p["eps_I_median"] for p in curve],
            "o-",
            color="tab:blue",
            alpha=0.5 + 0.5 / (index + 1),
            label=f"PPO {name}",
        )
    curve = summary["openloop"]
    ax.loglog(
        [p["seconds"] for p in curve],
        [p["eps_I_median"] for p in curve],
        "s-",
        color="tab:orange",
        label="openloop (CEM)",
    )
    styles = {"triple": ("k", "--"), "greedy": ("tab:green", "-."), "oracle": ("tab:red", ":")}
    for name, median in summary["levels"].items():
        color, style = styles.get(name, ("tab:gray", ":"))
        ax.axhline(median, color=color, linestyle=style, label=name)
    ax.set_xlabel("wall-clock seconds (training or optimization)")
    ax.set_ylabel("held-out median ε(I), %")
    start, count = summary["seeds"]
    ax.set_title(f"time to quality: {count} held-out plants from seed {start}")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    plt.close(fig)
    return path


def write_outputs(summary: dict[str, Any], out_dir: Path) -> None:
    """time_to_quality.json, .md and .png in ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "time_to_quality.json").write_text(json.dumps(summary, indent=1) + "\n")
    (out_dir / "time_to_quality.md").write_text(format_table(summary) + "\n")
    write_figure(summary, out_dir / "time_to_quality.png")
