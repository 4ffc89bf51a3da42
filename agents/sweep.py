"""Training points x seeds on Ray Tune: the library behind ``massprops sweep SWEEP.yaml``
(``massprops.commands.sweep``).

A sweep file names a base training config, fields of it to fix (``overrides``) and to search
(``space``, Tune's distributions spelled in YAML), and a number of seeds per point::

    base: default                 # configs/train/default.yaml, or a path
    seeds: 5                      # seeds base_seed, base_seed + 1, ... of every point
    overrides:                    # fixed, over the base (training-YAML keys)
      total_timesteps: 2000000
    space:                        # dotted training-config fields
      ppo.learning_rate: {loguniform: [1.0e-4, 1.0e-3]}
      ppo.gamma: {choice: [0.99, 0.995]}
      env_kwargs.jet_budget: {grid: [20.0, 30.0]}
    num_samples: 2                # draws of the random distributions per grid point
    sample_seed: 0                # seeds those draws
    scheduler: {asha: {grace_period: 4, reduction_factor: 2}}   # optional early stopping
    max_concurrent: 2             # trials at a time
    cpus_per_trial: 1

Distributions: ``choice: [values]``, ``grid: [values]`` (every value), ``uniform: [low,
high]``, ``loguniform: [low, high]``, ``randint: [low, high)`` and ``quniform: [low, high,
q]``. The points are drawn here, once, with Tune's own samplers (the same point for every
seed), and Tune runs the grid of (point, seed) trials. Each trial runs `agents.train.train`
into its own run folder, reports every validation (median eps_I, score, mean episode return)
to Tune with its best model as the trial's checkpoint, and ends with its final validation.

Ray starts embedded and local unless an address (or ``RAY_ADDRESS``) names a cluster.
The sweep folder (default ``runs/sweeps/<name>``) holds the manifest (massprops.json, with
the sweep), Tune's experiment, the trials' run folders and the summary: results.json/.csv/.md
(per point: mean, SD, min and max over seeds of the final validation median eps_I and of its
ratio to the triple spin-up's on the same plants), curves.png and best.yaml, the best point as
a training config that ``massprops train`` takes.

Every validation but the last also reports a checkpoint of the whole trial (the model, its
VecNormalize statistics, the validation history, the best model so far). A resumed sweep
(``resume=True``) restores each interrupted trial from its last checkpoint and trains only the
steps left, as ``massprops train --resume`` does, keeping its validation history and best model.
"""

from __future__ import annotations

import csv
import dataclasses
import itertools
import json
import math
import os
import shutil
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.config import TrainConfig, parse_train_config
from agents.ray_cluster import cluster_cpus, connect
from agents.run_folder import (
    check_folder_command,
    portable_config_path,
    portable_path,
    read_manifest,
    write_manifest,
)
from massprops_env.config import check_keys, config_path, read_yaml

SWEEP_KEYS = {
    "name",
    "base",
    "seeds",
    "overrides",
    "space",
    "num_samples",
    "sample_seed",
    "scheduler",
    "max_concurrent",
    "cpus_per_trial",
}
DISTRIBUTIONS = {
    "choice": "a list of values",
    "grid": "a list of values",
    "uniform": "[low, high]",
    "loguniform": "[low, high] with 0 < low < high",
    "randint": "[low, high) integers",
    "quniform": "[low, high, q]",
}
SCHEDULER_KEYS = {"grace_period", "reduction_factor", "max_t"}
DEFAULT_STORAGE = Path("runs") / "sweeps"


@dataclass(frozen=True)
class SweepConfig:
    """A validated sweep file (see the module docstring)."""

    name: str
    base: dict[str, Any]
    base_path: str
    seeds: int = 1
    overrides: dict[str, Any] = field(default_factory=dict)
    space: dict[str, dict[str, Any]] = field(default_factory=dict)
    num_samples: int = 1
    sample_seed: int = 0
    scheduler: dict[str, Any] | None = None
    max_concurrent: int = 2
    cpus_per_trial: float = 1.0


def _fail(source: str, message: str) -> None:
    raise ValueError(f"{source}: {message}")


def _positive_int(value, name: str, source: str) -> int:
    if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
        _fail(source, f"{name}={value!r}: must be an integer of at least 1")
    return value


def load_sweep(path: str | Path) -> SweepConfig:
    """Read and validate a sweep file: every key, every distribution and every searched
    field (a sample of each point is applied to the base config and validated), so that a
    bad file fails before any trial starts."""
    path = config_path(path, "sweep")
    source = str(path)
    data = read_yaml(path)
    check_keys(data, SWEEP_KEYS, f"key in {source}")
    if "base" not in data:
        _fail(source, "names no base training config ('base:')")
    try:
        base_path = config_path(str(data["base"]), "train")
        base = read_yaml(base_path)
    except ValueError as error:
        _fail(source, f"base: {error}")
    overrides = data.get("overrides") or {}
    if not isinstance(overrides, dict):
        _fail(source, f"overrides must be a mapping, got {overrides!r}")
    space = data.get("space") or {}
    if not isinstance(space, dict):
        _fail(source, f"space must be a mapping of fields to distributions, got {space!r}")
    for key, spec in space.items():
        _check_distribution(key, spec, source)
    scheduler = data.get("scheduler")
    if scheduler is not None:
        if not (isinstance(scheduler, dict) and set(scheduler) == {"asha"}):
            _fail(source, f"scheduler must be {{asha: {{...}}}} or null, got {scheduler!r}")
        asha = scheduler["asha"] or {}
        check_keys(asha, SCHEDULER_KEYS, f"ASHA setting in {source}")
        for name, value in asha.items():
            _positive_int(value, f"scheduler.asha.{name}", source)
    cpus = data.get("cpus_per_trial", 1.0)
    if not (isinstance(cpus, (int, float)) and not isinstance(cpus, bool) and cpus > 0):
        _fail(source, f"cpus_per_trial={cpus!r}: must be a positive number")
    sweep = SweepConfig(
        name=str(data.get("name", path.stem)),
        base=base,
        base_path=portable_config_path(base_path),
        seeds=_positive_int(data.get("seeds", 1), "seeds", source),
        overrides=overrides,
        space=space,
        num_samples=_positive_int(data.get("num_samples", 1), "num_samples", source),
        sample_seed=int(data.get("sample_seed", 0)),
        scheduler=scheduler,
        max_concurrent=_positive_int(data.get("max_concurrent", 2), "max_concurrent", source),
        cpus_per_trial=float(cpus),
    )
    for point in expand_points(sweep):  # every field exists and every value is valid
        for seed_index in (0, sweep.seeds - 1):
            try:
                trial_config(sweep, point, seed_index)
            except ValueError as error:
                _fail(source, f"point {point}: {error}")
    return sweep


def _check_distribution(key: str, spec: Any, source: str) -> None:
    if not (isinstance(spec, dict) and len(spec) == 1):
        _fail(
            source,
            f"space.{key}: expected one distribution such as {{choice: [...]}}, got {spec!r}",
        )
    ((kind, args),) = spec.items()
    if kind not in DISTRIBUTIONS:
        _fail(
            source, f"space.{key}: unknown distribution {kind!r}; known: {', '.join(DISTRIBUTIONS)}"
        )
    ok = isinstance(args, list) and len(args) >= 1
    if kind in ("uniform", "loguniform", "randint"):
        ok = ok and len(args) == 2 and all(_number(a) for a in args) and args[0] < args[1]
        ok = ok and (kind != "loguniform" or args[0] > 0)
        ok = ok and (kind != "randint" or all(isinstance(a, int) for a in args))
    elif kind == "quniform":
        ok = ok and len(args) == 3 and all(_number(a) for a in args) and args[0] < args[1]
        ok = ok and args[2] > 0
    if not ok:
        _fail(source, f"space.{key}: {kind} takes {DISTRIBUTIONS[kind]}, got {args!r}")


def _number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _domain(kind: str, args: list):
    from ray import tune

    return {
        "choice": lambda: tune.choice(args),
        "uniform": lambda: tune.uniform(*args),
        "loguniform": lambda: tune.loguniform(*args),
        "randint": lambda: tune.randint(*args),
        "quniform": lambda: tune.quniform(*args),
    }[kind]()


def expand_points(sweep: SweepConfig) -> list[dict[str, Any]]:
    """Every point of the sweep: the cartesian product of the grid fields, each with
    ``num_samples`` draws of the random fields (Tune's samplers, seeded by sample_seed);
    a sweep without a space has one point, the base config."""
    grid = {k: v["grid"] for k, v in sweep.space.items() if "grid" in v}
    random_fields = {k: next(iter(v.items())) for k, v in sweep.space.items() if "grid" not in v}
    draws = sweep.num_samples if random_fields else 1
    state = np.random.RandomState(sweep.sample_seed)
    points = []
    for values in itertools.product(*grid.values()) if grid else [()]:
        for _ in range(draws):
            point = dict(zip(grid, values, strict=True))
            for key, (kind, args) in random_fields.items():
                point[key] = _plain(_domain(kind, args).sample(random_state=state))
            points.append(point)
    return points


def _plain(value):
    """A sampled value as a plain Python number (YAML- and JSON-friendly)."""
    if isinstance(value, np.generic):
        return value.item()
    return value


def trial_config(sweep: SweepConfig, point: dict[str, Any], seed_index: int) -> TrainConfig:
    """The training config of one trial: base, overrides, the point, seed base + index."""
    data = json.loads(json.dumps(sweep.base))  # a deep copy
    for key, value in sweep.overrides.items():
        _set(data, key, value, merge=True)
    for key, value in point.items():
        _set(data, key, value)
    config = parse_train_config(data, source=sweep.base_path)
    return dataclasses.replace(config, seed=config.seed + seed_index)


def _set(data: dict, dotted: str, value, merge: bool = False) -> None:
    """data[a][b] = value for ``a.b``; an unknown top-level key fails in the validation."""
    parts = str(dotted).split(".")
    target = data
    for part in parts[:-1]:
        node = target.get(part)
        if node is None:
            node = target[part] = {}
        if not isinstance(node, dict):
            raise ValueError(f"{dotted}: {part!r} is not a section of the training config")
        target = node
    last = parts[-1]
    if merge and isinstance(value, dict) and isinstance(target.get(last), dict):
        target[last] = {**target[last], **value}
    else:
        target[last] = value


# ----------------------------------------------------------------------------------------------
# Running on Ray Tune
# ----------------------------------------------------------------------------------------------


def run_trial(tune_config: dict[str, Any]) -> None:
    """One trial (Tune's function trainable): train the point's config with its seed,
    reporting every validation and, but for the last, a checkpoint to resume from;
    ``tune_config["trial"]`` holds the point's index and the training config as a dict. A
    trial restored from a checkpoint (`tune.get_checkpoint`) continues from it."""
    from ray import tune

    from agents.train import train

    params = tune_config["trial"]
    config = parse_train_config(params["train"], source="sweep trial")
    run_dir = Path(tune.get_context().get_trial_dir()) / "run"
    started = time.perf_counter()
    resume = None
    checkpoint = tune.get_checkpoint()
    if checkpoint is not None:
        # A copy: Tune may delete the checkpoint's folder once newer ones arrive.
        restored = run_dir / "restored"
        shutil.rmtree(restored, ignore_errors=True)
        with checkpoint.as_directory() as folder:
            shutil.copytree(folder, restored)
        resume = restored / CHECKPOINT_MODEL

    def report(record: dict[str, Any], model) -> None:
        skip = ("best_model", "improved", "final")
        metrics = {k: _finite(v) for k, v in record.items() if k not in skip}
        metrics.update(point=params["point"], seed=config.seed, done=False)
        if record["final"] or record["timesteps"] >= config.total_timesteps:
            tune.report(metrics)  # the run is finished: nothing left to resume
            return
        with tempfile.TemporaryDirectory() as folder:
            save_trial_checkpoint(Path(folder), model, run_dir)
            tune.report(metrics, checkpoint=tune.Checkpoint.from_directory(folder))

    import tempfile

    summary = train(config, run_dir, resume=resume, on_evaluation=report)
    if resume is not None:
        shutil.rmtree(resume.parent, ignore_errors=True)
    history = np.load(run_dir / "evaluations.npz")
    tune.report(
        {
            "timesteps": summary["timesteps"],
            "eps_I_median": float(history["eps_I_median"][-1]),
            "score": float(history["score"][-1]),
            "best_score": summary["best_validation_score"],
            "train_seconds": summary["wall_seconds"],
            "trial_seconds": time.perf_counter() - started,
            "resumed_from_timesteps": summary["resumed_from_timesteps"],
            "point": params["point"],
            "seed": config.seed,
            "done": True,
        }
    )


CHECKPOINT_MODEL = "model.zip"
CHECKPOINT_FILES = ("evaluations.npz", "best_model.zip", "best_vecnormalize.pkl")


def save_trial_checkpoint(folder: Path, model, run_dir: Path) -> None:
    """What a trial needs to continue (`agents.train.train` with ``resume``): the model now
    (model.zip) and its VecNormalize statistics, and from the run folder the validation
    history and the best model so far."""
    model.save(folder / CHECKPOINT_MODEL)
    vecnormalize = model.get_vec_normalize_env()
    if vecnormalize is not None:
        vecnormalize.save(str(folder / "vecnormalize.pkl"))
    for name in CHECKPOINT_FILES:
        if (run_dir / name).exists():
            shutil.copyfile(run_dir / name, folder / name)


def _finite(value):
    value = _plain(value)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def sweep_settings(sweep: SweepConfig) -> dict[str, Any]:
    """The sweep as its folder's manifest records it (`sweep_from_settings` reads it back)."""
    return json.loads(json.dumps(dataclasses.asdict(sweep)))


def sweep_from_settings(settings: dict[str, Any]) -> SweepConfig:
    return SweepConfig(**settings["sweep"])


def stored_sweep(folder: Path) -> SweepConfig | None:
    """The sweep a sweep folder's manifest holds (None for a folder without one);
    ValueError for a folder of another command."""
    check_folder_command(folder, "sweep")
    manifest = read_manifest(folder)
    return None if manifest is None else sweep_from_settings(manifest["settings"])


def run_sweep(
    sweep: SweepConfig,
    address: str | None = None,
    out_dir: str | Path | None = None,
    resume: bool = False,
    progress: Callable[[int, int, str], None] | None = None,
) -> dict[str, Any]:
    """Run (or resume) the sweep in its folder ``out_dir`` (default
    ``runs/sweeps/<name>``); returns its summary (also written there). ``progress``: called
    as ``progress(trials finished, trials, label)`` at the start and on every trial's
    validation, end or error."""
    # Tiny trials checkpoint often; Tune's warning about it is noise for a sweep.
    os.environ.setdefault("TUNE_WARN_EXCESSIVE_EXPERIMENT_CHECKPOINT_SYNC_THRESHOLD_S", "0")
    from ray import tune

    started = time.perf_counter()
    folder = Path(out_dir or DEFAULT_STORAGE / sweep.name).resolve()
    if resume:
        check_folder_command(folder, "sweep")
        if not tune.Tuner.can_restore(str(folder)):
            raise ValueError(f"--resume: no sweep to resume in {folder}")
    elif folder.exists() and (tune.Tuner.can_restore(str(folder)) or read_manifest(folder)):
        raise ValueError(
            f"{folder} holds a sweep already: continue it with --resume, or choose another --out"
        )
    connect(address)
    points = expand_points(sweep)
    total = len(points) * sweep.seeds
    if progress is not None:
        progress(0, total, "starting Ray Tune")
    from agents import tune_progress

    trainable = tune.with_resources(run_trial, {"cpu": sweep.cpus_per_trial})
    tune_progress.PROGRESS[0] = progress
    try:
        if resume:
            tuner = tune.Tuner.restore(
                str(folder), trainable=trainable, resume_unfinished=True, resume_errored=True
            )
        else:
            write_manifest(folder, "sweep", {"sweep": sweep_settings(sweep)})
            tuner = _new_tuner(sweep, points, trainable, folder, total)
        grid = tuner.fit()
    finally:
        tune_progress.PROGRESS[0] = None
    wall = time.perf_counter() - started
    summary = summarize(sweep, points, grid, wall)
    write_outputs(summary, sweep, folder)
    return summary


def _new_tuner(sweep: SweepConfig, points, trainable, folder: Path, total: int):
    from ray import tune

    from agents.tune_progress import TrialProgress

    param_space = {
        "trial": tune.grid_search(
            [
                {"point": i, "train": trial_config(sweep, p, s).as_dict()}
                for i, p in enumerate(points)
                for s in range(sweep.seeds)
            ]
        )
    }
    scheduler = None
    if sweep.scheduler is not None:
        from ray.tune.schedulers import ASHAScheduler

        scheduler = ASHAScheduler(time_attr="timesteps", **sweep.scheduler["asha"])
    return tune.Tuner(
        trainable,
        param_space=param_space,
        tune_config=tune.TuneConfig(
            metric="score",
            mode="min",
            trial_name_creator=_trial_name,
            trial_dirname_creator=_trial_name,
            scheduler=scheduler,
            max_concurrent_trials=sweep.max_concurrent,
        ),
        run_config=tune.RunConfig(
            name=folder.name,
            storage_path=str(folder.parent),
            # The latest checkpoint is always kept (to resume from), besides the best.
            checkpoint_config=tune.CheckpointConfig(
                num_to_keep=1, checkpoint_score_attribute="score", checkpoint_score_order="min"
            ),
            callbacks=[TrialProgress(total)],
            verbose=0,
        ),
    )


def _trial_name(trial) -> str:
    params = trial.config["trial"]
    return f"point{params['point']}_seed{params['train']['seed']}_{trial.trial_id}"


def summarize(sweep: SweepConfig, points: list[dict], grid, wall: float) -> dict[str, Any]:
    """Per point: the final validation median eps_I over seeds and its ratio to the triple
    spin-up's on the same plants; the Ray overhead of the whole run. A trial that ended
    without finishing its training (and without an error) was stopped early by the
    scheduler if the sweep has one (ASHA), else cut off by an interruption (then
    ``--resume`` runs it again). Tune's trial states do not tell the two apart: after
    Ctrl-C an unfinished trial may count as terminated."""
    trials = []
    for result in grid:
        metrics = result.metrics or {}
        if "point" not in metrics:
            continue
        trials.append(
            {
                "point": int(metrics["point"]),
                "seed": int(metrics["seed"]),
                "done": bool(metrics.get("done")),
                "eps_I_median": metrics.get("eps_I_median"),
                "timesteps": metrics.get("timesteps"),
                "train_seconds": metrics.get("train_seconds"),
                "trial_seconds": metrics.get("trial_seconds"),
                "resumed_from_timesteps": metrics.get("resumed_from_timesteps"),
                "run_dir": portable_path(Path(result.path) / "run"),
                "error": None if result.error is None else str(result.error),
            }
        )
        unfinished = not trials[-1]["done"] and trials[-1]["error"] is None
        trials[-1]["stopped_early"] = bool(unfinished and sweep.scheduler is not None)
        trials[-1]["interrupted"] = bool(unfinished and sweep.scheduler is None)
    interrupted = sum(t["interrupted"] for t in trials)
    triple = _triple_references(sweep, points)
    rows = []
    for index, point in enumerate(points):
        done = [t for t in trials if t["point"] == index and t["done"]]
        eps = np.array([t["eps_I_median"] for t in done], dtype=float)
        ratio = eps / triple[index]
        stopped = sum(1 for t in trials if t["point"] == index and t["stopped_early"])
        row = {
            "point": index,
            "params": point,
            "seeds_done": len(done),
            "seeds": sweep.seeds,
            "seeds_stopped_early": stopped,
        }
        for key, values in (("eps_I", eps), ("ratio_to_triple", ratio)):
            row.update(_stats(values, key))
        row["triple_eps_I_median"] = triple[index]
        rows.append(row)
    trained = [t["train_seconds"] for t in trials if t["train_seconds"]]
    concurrency = max(
        1,
        min(
            sweep.max_concurrent,
            len(trials),
            cluster_cpus() // max(1, math.ceil(sweep.cpus_per_trial)),
        ),
    )
    ideal = sum(trained) / concurrency if trained else 0.0
    packed = _makespan(trained, concurrency)
    ranked = [r for r in rows if r["seeds_done"]]
    best = min(ranked, key=lambda r: r["ratio_to_triple_mean"]) if ranked else None
    return {
        "name": sweep.name,
        "base": sweep.base_path,
        "seeds": sweep.seeds,
        "points": rows,
        "trials": trials,
        "best_point": None if best is None else best["point"],
        "interrupted_trials": interrupted,
        "wall_seconds": wall,
        "trial_train_seconds_sum": sum(trained),
        "concurrency": concurrency,
        # Ray's cost: wall time against the trials' training time / concurrency.
        "ray_overhead_fraction": (1.0 - ideal / wall) if wall > 0 and trained else None,
        # Against the trials' own schedule (5 trials on 2 slots leave one slot idle at the
        # end whatever the engine): what Ray itself adds.
        "packed_wall_seconds": packed,
        "ray_overhead_fraction_packed": (1.0 - packed / wall) if wall > 0 and trained else None,
    }


def _makespan(durations: list[float], slots: int) -> float:
    """Wall time of running ``durations`` in order on ``slots`` slots, each job taking the
    first free slot (what Tune's FIFO scheduling does with equal trials)."""
    free = [0.0] * slots
    for duration in durations:
        free[free.index(min(free))] += duration
    return max(free) if durations else 0.0


def _stats(values: np.ndarray, key: str) -> dict[str, float | None]:
    if values.size == 0:
        return {f"{key}_{s}": None for s in ("mean", "sd", "min", "max")}
    return {
        f"{key}_mean": float(values.mean()),
        f"{key}_sd": float(values.std(ddof=1)) if values.size > 1 else 0.0,
        f"{key}_min": float(values.min()),
        f"{key}_max": float(values.max()),
    }


def _triple_references(sweep: SweepConfig, points: list[dict]) -> list[float]:
    """The triple spin-up's median eps_I on each point's validation plants (computed once
    per distinct env and validation setting)."""
    from agents.rollout import ScriptedPolicy, rollout
    from massprops_env.vector_env import SaferVectorEnv

    cache: dict[str, float] = {}
    out = []
    for point in points:
        config = trial_config(sweep, point, 0)
        key = json.dumps(
            [config.env_kwargs, config.eval.seed, config.eval.n_episodes], sort_keys=True
        )
        if key not in cache:
            env = SaferVectorEnv(
                num_envs=config.eval.n_episodes, **config.env_kwargs, autoreset_mode="SameStep"
            )
            results = rollout(ScriptedPolicy("triple"), env, seed=config.eval.seed)
            cache[key] = float(np.median(results.eps_I))
        out.append(cache[key])
    return out


# ----------------------------------------------------------------------------------------------
# Outputs
# ----------------------------------------------------------------------------------------------


def format_table(summary: dict[str, Any], markdown: bool = False) -> str:
    """Per point: its parameters and the final median eps_I over seeds, with the ratio."""
    headers = [
        "point",
        "parameters",
        "seeds",
        "ε(I) median %: mean ± SD",
        "min",
        "max",
        "/ triple: mean ± SD",
        "min",
        "max",
    ]
    rows = []
    for r in summary["points"]:
        params = ", ".join(f"{k}={_short(v)}" for k, v in r["params"].items()) or "(base)"
        rows.append(
            [
                str(r["point"]),
                params,
                f"{r['seeds_done']}/{r['seeds']}"
                + (f" ({r['seeds_stopped_early']} stopped)" if r["seeds_stopped_early"] else ""),
                _pm(r["eps_I_mean"], r["eps_I_sd"]),
                _short(r["eps_I_min"]),
                _short(r["eps_I_max"]),
                _pm(r["ratio_to_triple_mean"], r["ratio_to_triple_sd"]),
                _short(r["ratio_to_triple_min"]),
                _short(r["ratio_to_triple_max"]),
            ]
        )
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
        return "\n".join(lines + ["| " + " | ".join(r) + " |" for r in rows])
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    overhead, packed = summary["ray_overhead_fraction"], summary["ray_overhead_fraction_packed"]
    lines.append(
        f"{summary['name']}: {len(summary['trials'])} trials in {summary['wall_seconds']:.1f} s "
        f"wall, {summary['trial_train_seconds_sum']:.1f} s of training, {summary['concurrency']} "
        f"at a time; Ray overhead (start, scheduling, reporting): {_percent(overhead)} of the "
        f"wall time against training / {summary['concurrency']}, {_percent(packed)} against "
        f"the trials' own schedule ({summary['packed_wall_seconds']:.1f} s)"
    )
    return "\n".join(lines)


def _percent(fraction: float | None) -> str:
    return "n/a" if fraction is None else f"{100 * fraction:.1f} %"


def _short(value) -> str:
    if value is None:
        return "–"
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value)


def _pm(mean, sd) -> str:
    return "–" if mean is None else f"{mean:.3g} ± {sd:.2g}"


def write_outputs(summary: dict[str, Any], sweep: SweepConfig, folder: Path) -> None:
    """results.json/.csv/.md, curves.png and best.yaml into the sweep folder."""
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "results.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    (folder / "results.md").write_text(format_table(summary, markdown=True) + "\n")
    keys = [
        "eps_I_mean",
        "eps_I_sd",
        "eps_I_min",
        "eps_I_max",
        "ratio_to_triple_mean",
        "ratio_to_triple_sd",
        "ratio_to_triple_min",
        "ratio_to_triple_max",
    ]
    with (folder / "results.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["point", "params", "seeds_done", *keys])
        for r in summary["points"]:
            writer.writerow(
                [r["point"], json.dumps(r["params"]), r["seeds_done"], *(r[k] for k in keys)]
            )
    if summary["best_point"] is not None:
        best = trial_config(sweep, expand_points(sweep)[summary["best_point"]], 0)
        header = (
            f"# The best point of sweep {sweep.name!r} (lowest mean ratio to the triple "
            f"spin-up over {sweep.seeds} seeds), as a training config for massprops train.\n"
        )
        (folder / "best.yaml").write_text(header + yaml.safe_dump(best.as_dict(), sort_keys=False))
    write_curves(summary, folder)


def write_curves(summary: dict[str, Any], folder: Path) -> Path:
    """curves.png: every trial's validation median eps_I against steps, one colour a point."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.8, 4.0), dpi=110)
    labelled = set()
    for trial in summary["trials"]:
        path = Path(trial["run_dir"]) / "evaluations.npz"
        if not path.exists():
            continue
        data = np.load(path)
        point = trial["point"]
        ax.semilogy(
            data["timesteps"],
            data["eps_I_median"],
            "-",
            color=f"C{point % 10}",
            lw=1,
            alpha=0.8,
            label=None if point in labelled else f"point {point}",
        )
        labelled.add(point)
    ax.set_xlabel("environment steps")
    ax.set_ylabel("validation median ε(I), %")
    ax.grid(True, which="both", alpha=0.3)
    ax.set_title(f"sweep {summary['name']}: every seed of every point", fontsize=10)
    if labelled:
        ax.legend(fontsize=7)
    fig.tight_layout()
    out = folder / "curves.png"
    fig.savefig(out)
    plt.close(fig)
    return out
