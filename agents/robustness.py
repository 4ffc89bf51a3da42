"""Which maneuver and estimator survive the real jetpack's errors: the library behind
``massprops robustness`` (``massprops.commands.robustness``).

Every policy flies the same COUNT held-out plants (vector env i reset with seed START + i)
once in each world: ``clean`` (the paper's, no errors), each single error source at its
flight magnitude (the presets of ``configs/env/``), the gyro bias with Table 6's torques
(``bias_and_torques``) and all of them (``flight``). The errors are drawn from the episode's
seed after its plant and noise, so every policy meets the same plants, noise and errors in
a world. Every estimator (`agents.estimators`) then estimates every episode from its
recorded gyro data and the *nominal* commands, and is scored on eps(I) (and eps(R) in the
full env), eps(shape) (the error of I / trace(I)) and eps(I^-1 m) (the fired commands'
angular accelerations).

Policies are built once, in the clean world: the open-loop plans (``openloop``, ``oed``)
are optimized on clean training plants and replayed blind in every world; ``greedy`` plans
with the nominal model; a trained policy is flown as trained (a policy trained in another
world, such as the robust one trained on ``flight``, is flown in every world too).

Run folder (``out_dir``): the manifest (massprops.json: the settings), the planners' plans
(plans/), one file per finished job, a policy in a world (jobs/*.npz: every estimator's
per-episode scores), written as each job finishes, so that an interrupted run resumes
(``resume=True``) without redoing them; and at the end robustness.json, robustness.md and
heatmap.png (`write_outputs`).

Output: a table per score (median, and the factor over the same pair's clean median), the
JSON ``{"env_id", "seeds", "rows": [{"policy", "estimator", "source", "eps_I_median",
"eps_I_p90", "eps_R_median", "eps_shape_median", "eps_Iinv_m_median", "clean_eps_I_median",
"clean_eps_shape_median", "clean_eps_Iinv_m_median"}]}``, Markdown, and a heat map of the
degradation factors (rows policy x estimator, columns sources).
"""

from __future__ import annotations

import json
import multiprocessing
import os
import re
import tempfile
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from agents.estimators import ESTIMATORS
from agents.evaluate import check_policy_spec, make_policy, policy_name, run_env_config
from agents.run_folder import read_manifest, write_manifest
from massprops_env.config import ENV_DEFAULTS, SINGLE_SOURCE_PRESETS, EnvConfig, error_preset

CLEAN = "clean"
SOURCES = (CLEAN, *SINGLE_SOURCE_PRESETS, "bias_and_torques", "flight")
"""Every world, in the table's column order ("clean" is the "paper" preset)."""
DEFAULT_POLICIES = ("triple", "thrusting", "openloop", "oed", "greedy")
DEFAULT_ESTIMATORS = ESTIMATORS
SCORES = ("eps_I", "eps_shape", "eps_Iinv_m")
SCORE_LABELS = {"eps_I": "ε(I)", "eps_R": "ε(R)", "eps_shape": "ε(shape)", "eps_Iinv_m": "ε(I⁻¹m)"}
ROW_KEYS = (
    "policy",
    "estimator",
    "source",
    "eps_I_median",
    "eps_I_p90",
    "eps_R_median",
    "eps_shape_median",
    "eps_Iinv_m_median",
    "clean_eps_I_median",
    "clean_eps_shape_median",
    "clean_eps_Iinv_m_median",
)
POSTERIOR_ROW_KEYS = (
    "posterior_I_median",
    "posterior_shape_median",
    "eps_I_over_posterior_rms",
    "eps_shape_over_posterior_rms",
    "converged_fraction",
    "white_fraction",
)
"""What every row also holds (a summary from before them is still read): the estimator's
posterior bounds under its priors (median, percent) and its errors' RMS over them, its
converged fraction, and the fraction of episodes with white residuals (None for an estimator
without priors)."""
JOB_KEYS = ("eps_I", "eps_R", "eps_shape", "eps_Iinv_m", "converged")
JOB_POSTERIOR_KEYS = ("posterior_I", "posterior_shape", "white")


def parse_sources(text: str) -> tuple[str, ...]:
    """Comma-separated worlds (see `SOURCES`; a preset name such as "paper" is "clean"), in
    the table's order, "clean" always included; ValueError naming an unknown one."""
    names = [s.strip() for s in str(text).split(",") if s.strip()]
    if not names:
        raise ValueError(f"--sources {text!r}: name at least one of {', '.join(SOURCES)}")
    for name in names:
        if name not in SOURCES and name != "paper":
            known = ", ".join(SOURCES)
            raise ValueError(f"unknown error source {name!r}; known: {known}")
    chosen = {CLEAN if n == "paper" else n for n in names} | {CLEAN}
    return tuple(s for s in SOURCES if s in chosen)


def world_kwargs(base: dict[str, Any], source: str) -> dict[str, Any]:
    """``base`` env kwargs with the error fields of world ``source`` (recorded episodes).

    A policy trained with the "posterior" reward flies a world without calibration errors
    (the clean one, where its priors would be none) with the "crlb" reward instead:
    the reward steers no trained or scripted policy and the observation is the same, so its
    actions are too; the estimators' priors are set apart (``priors``)."""
    preset = error_preset("paper" if source == CLEAN else source)
    kwargs = {**base, **preset, "record_episode": True}
    if kwargs.get("reward_mode") == "posterior" and kwargs.get("priors") is None:
        if EnvConfig.from_kwargs(kwargs, reward_mode="crlb").calibration_priors() is None:
            kwargs["reward_mode"] = "crlb"
    return EnvConfig.from_kwargs(kwargs).as_kwargs()


def clean_base(
    specs: list[str], env_id: str, env_kwargs: dict[str, Any] | None = None
) -> dict[str, Any]:
    """The env kwargs every policy is flown with, errors off: ``env_kwargs`` if given, else
    the trained policies' (all must agree but for their worlds), else the env's defaults."""
    from agents.evaluate import episode_config

    trained = [(spec, run_env_config(spec)) for spec in specs]
    trained = [(spec, c) for spec, c in trained if c is not None]
    if env_kwargs is not None:
        base, origin = env_kwargs, "the env given"
    elif trained:
        base, origin = trained[0][1][1], repr(trained[0][0])
    else:
        base, origin = ENV_DEFAULTS[env_id].as_kwargs(), "the env given"
    for spec, (trained_id, kwargs) in trained:
        if trained_id != env_id or episode_config(kwargs) != episode_config(base):
            raise ValueError(
                f"{spec!r} was trained on {trained_id} with other env kwargs (besides the "
                f"errors) than {origin}; a robustness table flies every policy in the env it "
                "was trained on"
            )
    return world_kwargs(base, CLEAN) | {"record_episode": False}


PLANNED = ("openloop", "oed", "oed_posterior")
"""Policies whose plans are optimized once, before the jobs, and replayed in every world."""


def _prepare_specs(
    specs: list[str], env_id: str, base: dict[str, Any], folder: Path, note=None
) -> list[tuple[str, str]]:
    """(spec to build in the workers, display name) per policy: the planners' plans are
    optimized once here (clean training plants) and saved in ``folder``, so every world
    replays the same; a plan already there (a resumed run) is reused."""
    from agents.baselines import make_baseline

    prepared = []
    for spec in specs:
        if spec in PLANNED:
            path = folder / f"{spec}.json"
            if not path.exists():
                if note is not None:
                    note(f"optimizing the {spec} plan on training plants")
                folder.mkdir(parents=True, exist_ok=True)
                partial = folder / f".{spec}.partial.json"
                make_baseline(spec, env_id, base, save_path=partial)
                os.replace(partial, path)  # a plan file is complete or absent
            prepared.append((str(path), spec))
        else:
            prepared.append((spec, policy_name(spec)))
    return prepared


@dataclass(frozen=True)
class JobSettings:
    """What every job of a robustness run shares.

    Attributes:
        env_id: the env every policy flies.
        base: its kwargs, errors off (`clean_base`); each world's errors go over them.
        seeds: (START, COUNT): env i of every job is reset with seed START + i.
        estimators: the estimators (`agents.estimators`) every episode is estimated with.
        priors: the calibrated estimators' priors (a preset name); None: the world's bounds.
    """

    env_id: str
    base: dict[str, Any]
    seeds: tuple[int, int]
    estimators: tuple[str, ...]
    priors: str | None = None


def _run_world(
    spec: str, name: str, source: str, shared: JobSettings, threads: int | None = None
) -> tuple[str, str, dict[str, dict[str, np.ndarray]]]:
    """Policy ``spec`` (reported as ``name``) in world ``source`` (a job): every estimator's
    per-episode scores; ``threads``: the numba and torch threads of this process."""
    from agents.estimators import estimate_episodes
    from agents.rollout import rollout
    from massprops_env.vector_env import SaferVectorEnv

    if threads is not None:
        import numba
        import torch

        numba.set_num_threads(threads)
        torch.set_num_threads(threads)
    start, count = shared.seeds
    env = SaferVectorEnv(
        autoreset_mode="SameStep", num_envs=count, **world_kwargs(shared.base, source)
    )
    policy = make_policy(spec, shared.env_id, shared.base)
    results = rollout(policy, env, seed=start)
    estimates = estimate_episodes(
        results.recordings, shared.estimators, priors=shared.priors,
        world=env.config.error_sources(),
    )  # fmt: skip
    scores = {
        est: {key: getattr(e, key) for key in (*JOB_KEYS, *JOB_POSTERIOR_KEYS)}
        for est, e in estimates.items()
    }
    return name, source, scores


def _job_path(folder: Path, index: int, name: str, source: str) -> Path:
    slug = re.sub(r"[^A-Za-z0-9._-]+", "_", name)
    return folder / "jobs" / f"{index:03d}-{slug}-{source}.npz"


def save_job(path: Path, name: str, source: str, scores: dict[str, dict[str, Any]]) -> None:
    """One finished job's scores (float64, exact), atomically: complete or absent."""
    arrays = {
        f"{est}/{key}": np.asarray(values)
        for est, per in scores.items()
        for key, values in per.items()
        if values is not None
    }
    meta = {"policy": name, "source": source, "estimators": list(scores)}
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(f".{path.name}.partial")
    with partial.open("wb") as handle:
        np.savez(handle, meta=np.asarray(json.dumps(meta)), **arrays)
    os.replace(partial, path)


def load_job(path: Path, name: str, source: str) -> dict[str, dict[str, Any]]:
    """The scores `save_job` wrote; ValueError if the file is another job's."""
    with np.load(path, allow_pickle=False) as data:
        meta = json.loads(str(data["meta"]))
        if (meta["policy"], meta["source"]) != (name, source):
            raise ValueError(f"{path}: holds {meta['policy']} in {meta['source']}, not {name}")
        return {
            est: {
                key: (np.array(data[f"{est}/{key}"]) if f"{est}/{key}" in data else None)
                for key in (*JOB_KEYS, *JOB_POSTERIOR_KEYS)
            }
            for est in meta["estimators"]
        }


def robustness_settings(
    specs: list[str],
    env_id: str,
    base: dict[str, Any],
    sources: tuple[str, ...],
    estimators: tuple[str, ...],
    seeds: tuple[int, int],
    priors: str | None = None,
) -> dict[str, Any]:
    """What a run folder's manifest records: a resumed run must have the same (``priors``
    is recorded only when given, so that earlier run folders resume as they were)."""
    settings = {
        "policies": list(specs),
        "env_id": env_id,
        "env_kwargs": base,
        "sources": list(sources),
        "estimators": list(estimators),
        "seeds": list(seeds),
    }
    if priors is not None:
        settings["priors"] = priors
    return json.loads(json.dumps(settings))  # tuples as lists, as read back


def _check_folder(folder: Path, settings: dict[str, Any], resume: bool) -> None:
    manifest = read_manifest(folder)
    if manifest is None:
        if resume:
            raise ValueError(f"--resume {str(folder)!r}: no robustness run there to resume")
        return
    if manifest["command"] != "robustness":
        raise ValueError(
            f"{str(folder)!r}: a folder of 'massprops {manifest['command']}', not of "
            "'massprops robustness'"
        )
    if not resume:
        raise ValueError(
            f"--out {str(folder)!r} holds a robustness run already: continue it with --resume "
            f"{folder}, or choose another --out"
        )
    stored = manifest["settings"]
    for key in settings:
        if stored.get(key) != settings[key]:
            raise ValueError(
                f"--resume {str(folder)!r}: that run has {key} {stored.get(key)!r}, this one "
                f"{settings[key]!r}; resume it with its own settings"
            )


def run_robustness(
    specs: list[str],
    env_id: str,
    sources: tuple[str, ...],
    estimators: tuple[str, ...],
    seeds: tuple[int, int],
    processes: int = 1,
    *,
    env_kwargs: dict[str, Any] | None = None,
    out_dir: Path | None = None,
    resume: bool = False,
    ray_address: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    note: Callable[[str], None] | None = None,
    priors: str | None = None,
) -> dict[str, Any]:
    """Every policy x world x estimator (see the module docstring); the JSON summary.

    Args:
        priors: the calibrated estimators' (``map``'s) priors, an error preset's name (e.g.
            "flight"), the same in every world; None: each world's own error bounds (none
            in the clean world).
        env_kwargs: the env every policy flies (errors off; default: the trained policies',
            else the env's defaults).
        out_dir: the run folder (a temporary one if None): plans, finished jobs, manifest.
        resume: continue the run in ``out_dir`` (same settings), skipping its finished jobs.
        processes: jobs in this many worker processes; ``ray_address`` ("local" or a
            cluster's): one Ray task per job instead. The numbers are the same either way.
        progress: called as ``progress(done, total, "POLICY in WORLD")`` at the start and
            after every job; ``note``: called with each stage that has no count (plans).
    """
    for spec in specs:
        check_policy_spec(spec)
    if "lse_commands" in estimators and ENV_DEFAULTS[env_id].estimate_com:
        raise ValueError("estimator 'lse_commands' is for the inertia env (see agents.estimators)")
    names = [policy_name(spec) for spec in specs]
    if len(set(names)) != len(names):
        raise ValueError(f"two policies share a name: {names}")
    if priors is not None:
        from agents.estimators import resolve_priors

        resolve_priors(priors)  # an unknown preset is named before any job runs
    base = clean_base(specs, env_id, env_kwargs)
    settings = robustness_settings(specs, env_id, base, sources, estimators, seeds, priors)
    with tempfile.TemporaryDirectory() as temporary:
        folder = Path(out_dir) if out_dir is not None else Path(temporary)
        _check_folder(folder, settings, resume)
        write_manifest(folder, "robustness", settings)
        prepared = _prepare_specs(specs, env_id, base, folder / "plans", note)
        jobs = [
            (spec, name, source, _job_path(folder, len(sources) * i + j, name, source))
            for i, (spec, name) in enumerate(prepared)
            for j, source in enumerate(sources)
        ]
        shared = JobSettings(env_id, base, seeds, estimators, priors)
        scores = _run_jobs(jobs, shared, processes, ray_address, progress, note)
    return summarize(scores, names, sources, estimators, env_id, seeds)


def _run_jobs(jobs, shared: JobSettings, processes, ray_address, progress, note):
    """Every job not finished yet, each saved as it finishes; {(name, source): scores}."""
    scores = {}
    for _, name, source, path in jobs:
        if path.exists():
            scores[(name, source)] = load_job(path, name, source)
    todo = [job for job in jobs if (job[1], job[2]) not in scores]
    total = len(jobs)
    report = progress or (lambda done, total, label: None)
    if scores and note is not None:
        note(f"{len(scores)} of {total} jobs finished before: resuming")
    report(len(scores), total, "")

    def finished(job, result) -> None:
        name, source, per = result
        save_job(job[3], name, source, per)
        scores[(name, source)] = per
        report(len(scores), total, f"{name} in {source}")

    arguments = [(s, n, w, shared, 1) for s, n, w, _ in todo]
    if ray_address is not None and todo:
        import ray

        from agents.ray_cluster import connect

        connect(ray_address)
        task = ray.remote(num_cpus=1)(_run_world)
        refs = [task.remote(*a) for a in arguments]
        index = {ref: i for i, ref in enumerate(refs)}
        pending = list(refs)
        while pending:  # each result saved as soon as it is in
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                finished(todo[index[ref]], ray.get(ref))
    elif processes > 1 and todo:
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=processes, mp_context=context) as pool:
            futures = {
                pool.submit(_run_world, *a): job for a, job in zip(arguments, todo, strict=True)
            }
            for future in as_completed(futures):
                finished(futures[future], future.result())
    else:
        for spec, name, source, path in todo:
            job = (spec, name, source, path)
            finished(job, _run_world(spec, name, source, shared))
    return scores


def _median(values: np.ndarray | None) -> float | None:
    if values is None:
        return None
    finite = values[np.isfinite(values)]
    return float(np.median(finite)) if finite.size else None


def summarize(scores, names, sources, estimators, env_id, seeds) -> dict[str, Any]:
    """The JSON summary: one row per policy x estimator x world, with the clean medians."""
    rows = []
    for name in names:
        for est in estimators:
            clean = scores[(name, CLEAN)][est]
            for source in sources:
                s = scores[(name, source)][est]
                rows.append(
                    {
                        "policy": name,
                        "estimator": est,
                        "source": source,
                        "eps_I_median": _median(s["eps_I"]),
                        "eps_I_p90": float(np.percentile(s["eps_I"], 90)),
                        "eps_R_median": _median(s["eps_R"]),
                        "eps_shape_median": _median(s["eps_shape"]),
                        "eps_Iinv_m_median": _median(s["eps_Iinv_m"]),
                        "clean_eps_I_median": _median(clean["eps_I"]),
                        "clean_eps_shape_median": _median(clean["eps_shape"]),
                        "clean_eps_Iinv_m_median": _median(clean["eps_Iinv_m"]),
                        **_posterior_row(s),
                    }
                )
    return {"env_id": env_id, "seeds": [seeds[0], seeds[1]], "rows": rows}


def _posterior_row(s: dict[str, Any]) -> dict[str, Any]:
    """`POSTERIOR_ROW_KEYS` of one job's scores of one estimator (None where it has no
    priors, or the job predates them)."""
    from agents.estimators import ratio_rms

    converged = s.get("converged")
    row = dict.fromkeys(POSTERIOR_ROW_KEYS)
    if converged is not None:
        row["converged_fraction"] = float(np.mean(converged))
    if s.get("posterior_I") is not None:
        row["posterior_I_median"] = _median(s["posterior_I"])
        row["posterior_shape_median"] = _median(s["posterior_shape"])
        row["eps_I_over_posterior_rms"] = ratio_rms(s["eps_I"], s["posterior_I"])
        row["eps_shape_over_posterior_rms"] = ratio_rms(s["eps_shape"], s["posterior_shape"])
        row["white_fraction"] = float(np.mean(s["white"]))
    return row


def load_summary(path: Path) -> dict[str, Any]:
    """A summary saved with --json (or a run's robustness.json); ValueError naming the file
    if it is not one."""
    try:
        summary = json.loads(Path(path).read_text())
    except (OSError, ValueError) as error:
        raise ValueError(f"--from-json {str(path)!r}: cannot read it as JSON ({error})") from None
    ok = isinstance(summary, dict) and {"env_id", "seeds", "rows"} <= set(summary)
    shapes = (set(ROW_KEYS), set(ROW_KEYS) | set(POSTERIOR_ROW_KEYS))
    if not ok or any(not isinstance(r, dict) or set(r) not in shapes for r in summary["rows"]):
        raise ValueError(f"--from-json {str(path)!r}: not a robustness summary (see --json)")
    return summary


def select_pairs(summary: dict[str, Any], text: str) -> dict[str, Any]:
    """The summary with only the rows of the ``POLICY:ESTIMATOR`` pairs named, in that order;
    ValueError naming a pair the summary does not hold."""
    pairs = []
    for part in (p.strip() for p in str(text).split(",") if p.strip()):
        policy, _, estimator = part.rpartition(":")
        pairs.append((policy, estimator))
    held = {(r["policy"], r["estimator"]) for r in summary["rows"]}
    for pair in pairs:
        if pair not in held:
            known = ", ".join(sorted(f"{p}:{e}" for p, e in held))
            raise ValueError(f"--pairs: no rows for {pair[0]}:{pair[1]}; known: {known}")
    if not pairs:
        raise ValueError(f"--pairs {text!r}: name at least one POLICY:ESTIMATOR")
    rows = [r for pair in pairs for r in summary["rows"] if (r["policy"], r["estimator"]) == pair]
    return {**summary, "rows": rows}


def _factor(row: dict[str, Any], score: str) -> float | None:
    value, clean = row[f"{score}_median"], row[f"clean_{score}_median"]
    if value is None or clean is None or clean <= 0:
        return None
    return value / clean


def _g(value: float | None) -> str:
    if value is None:
        return "–"
    return f"{value:.3g}" if abs(value) < 1e4 else f"{value:.2e}"


def _pairs_and_sources(summary: dict[str, Any]):
    pairs = list(dict.fromkeys((r["policy"], r["estimator"]) for r in summary["rows"]))
    sources = list(dict.fromkeys(r["source"] for r in summary["rows"]))
    by_key = {(r["policy"], r["estimator"], r["source"]): r for r in summary["rows"]}
    return pairs, sources, by_key


def format_tables(summary: dict[str, Any], markdown: bool = False) -> str:
    """One table per score: median percent, and for each error world x the clean median."""
    pairs, sources, by_key = _pairs_and_sources(summary)
    out = []
    for score in SCORES:
        headers = ["policy", "estimator", *sources]
        lines = []
        for policy, est in pairs:
            cells = [policy, est]
            for source in sources:
                row = by_key[(policy, est, source)]
                value = row[f"{score}_median"]
                factor = _factor(row, score)
                if source == CLEAN or factor is None:
                    cells.append(_g(value))
                else:
                    cells.append(f"{_g(value)} (x{factor:.2g})")
            lines.append(cells)
        title = f"median {SCORE_LABELS[score]} %, (x factor over the same pair's clean median)"
        out.append(_render(title, headers, lines, markdown))
    bounded = [r for r in summary["rows"] if r.get("posterior_I_median") is not None]
    if bounded:
        headers = [
            "policy",
            "estimator",
            "world",
            "bound_I %",
            "ε(I) %",
            "RMS ε(I)/bound",
            "bound_shape %",
            "ε(shape) %",
            "RMS ε(shape)/bound",
            "converged",
            "white",
        ]
        lines = [
            [
                r["policy"],
                r["estimator"],
                r["source"],
                _g(r["posterior_I_median"]),
                _g(r["eps_I_median"]),
                _g(r["eps_I_over_posterior_rms"]),
                _g(r["posterior_shape_median"]),
                _g(r["eps_shape_median"]),
                _g(r["eps_shape_over_posterior_rms"]),
                _percent(r["converged_fraction"]),
                _percent(r["white_fraction"]),
            ]
            for r in bounded
        ]
        title = (
            "the posterior (Van Trees) bound under the estimator's priors beside its error: "
            "medians %, and the RMS over the episodes of each error over its own bound "
            "(1 = efficient)"
        )
        out.append(_render(title, headers, lines, markdown))
    return "\n\n".join(out)


def _percent(fraction: float | None) -> str:
    return "–" if fraction is None else f"{100 * fraction:.1f} %"


def _render(title: str, headers: list[str], rows: list[list[str]], markdown: bool) -> str:
    if markdown:
        text = [f"**{title}**", "", "| " + " | ".join(headers) + " |"]
        text.append("|" + "---|" * len(headers))
        text += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(text)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]
    text = [title, "  ".join(h.ljust(w) for h, w in zip(headers, widths, strict=True))]
    text += ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)) for r in rows]
    return "\n".join(text)


def target_lines(summary: dict[str, Any], reference=("triple", "lse")) -> list[str]:
    """The headline checks, as read off the summary (printed after the tables)."""
    pairs, sources, by_key = _pairs_and_sources(summary)
    lines = []
    if "flight" in sources:
        best = min(
            (by_key[(p, e, "flight")] for p, e in pairs),
            key=lambda r: np.inf if r["eps_shape_median"] is None else r["eps_shape_median"],
        )
        ref = by_key.get((*reference, "flight"))
        line = (
            f"best eps(shape) under flight: {best['policy']} + {best['estimator']} "
            f"{_g(best['eps_shape_median'])} % (x{_g(_factor(best, 'eps_shape'))} its clean "
            f"{_g(best['clean_eps_shape_median'])} %)"
        )
        if ref is not None and ref["eps_shape_median"]:
            ratio = best["eps_shape_median"] / ref["eps_shape_median"]
            line += (
                f"; {ratio:.3g} of {reference[0]} + {reference[1]}'s "
                f"{_g(ref['eps_shape_median'])} %"
            )
        lines.append(line)
    if "bias_and_torques" in sources:
        for policy in dict.fromkeys(p for p, _ in pairs):
            plain, augmented = (
                by_key.get((policy, "ml", "bias_and_torques")),
                by_key.get((policy, "ml_bias", "bias_and_torques")),
            )
            if plain is None or augmented is None or not plain["clean_eps_I_median"]:
                continue
            clean = plain["clean_eps_I_median"]
            lines.append(
                f"{policy}: under bias_and_torques ml_bias {_g(augmented['eps_I_median'])} % = "
                f"x{augmented['eps_I_median'] / clean:.3g} plain ml's clean {_g(clean)} % "
                f"(plain ml: x{plain['eps_I_median'] / clean:.3g})"
            )
    return lines


def write_heatmap(summary: dict[str, Any], path: Path) -> None:
    """Degradation factors (median over the same pair's clean median) as a heat map, one
    panel per score, rows policy x estimator, columns the error worlds (log colour)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import LogNorm

    pairs, sources, by_key = _pairs_and_sources(summary)
    worlds = [s for s in sources if s != CLEAN]
    fig, axes = plt.subplots(
        1, len(SCORES), figsize=(4.2 * len(SCORES), 0.24 * len(pairs) + 2.4), sharey=True
    )
    for ax, score in zip(np.atleast_1d(axes), SCORES, strict=True):
        grid = np.full((len(pairs), len(worlds)), np.nan)
        for i, (policy, est) in enumerate(pairs):
            for j, source in enumerate(worlds):
                factor = _factor(by_key[(policy, est, source)], score)
                grid[i, j] = np.nan if factor is None else factor
        finite = grid[np.isfinite(grid)]
        top = max(float(np.max(finite)) if finite.size else 10.0, 10.0)
        image = ax.imshow(
            np.clip(grid, 0.5, None), aspect="auto", cmap="magma_r", norm=LogNorm(0.5, top)
        )
        ax.set_xticks(range(len(worlds)), worlds, rotation=60, ha="right", fontsize=7)
        ax.set_title(f"{SCORE_LABELS[score]} / clean", fontsize=9)
        fig.colorbar(image, ax=ax, fraction=0.05, pad=0.02)
    first = np.atleast_1d(axes)[0]
    first.set_yticks(range(len(pairs)), [f"{p} + {e}" for p, e in pairs], fontsize=7)
    fig.suptitle(
        f"{summary['env_id']}: degradation under each error (seeds {summary['seeds'][0]}:"
        f"{summary['seeds'][1]})",
        fontsize=10,
    )
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def markdown_report(summary: dict[str, Any]) -> str:
    """robustness.md: the tables in Markdown and the checks read off them."""
    return (
        format_tables(summary, markdown=True)
        + "\n\n"
        + "\n".join(f"- {line}" for line in target_lines(summary))
        + "\n"
    )


def write_outputs(summary: dict[str, Any], out_dir: Path) -> list[Path]:
    """robustness.json, robustness.md and heatmap.png into ``out_dir``; their paths."""
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / "robustness.json", out_dir / "robustness.md", out_dir / "heatmap.png"]
    paths[0].write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    paths[1].write_text(markdown_report(summary))
    write_heatmap(summary, paths[2])
    return paths
