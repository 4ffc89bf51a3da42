"""Any mix of policies on the same held-out plants and gyro noise: the library behind
``massprops evaluate`` (``massprops.commands.evaluate``).

Every policy runs one episode on each of COUNT plants: vector env i is reset with seed
START + i, which fixes its plant (drawn from the env's distribution) and all its gyro noise,
so every policy meets exactly the same plants and noise. The triple spin-up is always
evaluated: every policy's median eps(I) is reported as a ratio to it (``/ triple``,
``ratio_to_triple``). When the LSE oracle (``oracle``) is among the policies, every median
eps(I) is also reported over the oracle's on the same plants and noise (``/ oracle``,
``ratio_to_oracle``, a ratio of medians as ``/ triple`` is; None without the oracle), and with
``--estimators`` the ML's median eps(I) over the ML's on the oracle's episodes.

The plants are the env's ``plant`` (``massprops evaluate --plants``): drawn around Table 2,
Table 2 itself, drawn from the crew population (with its spread), or a plant file's K plants,
env i flying plant i mod K (`agents.rollout.evaluation_plants`). With the env's
``rate_shield`` (``--rate-shield``) every policy is flown shielded; the tables give each
policy's rate-limit violations and, with the shield, how many of its actions the shield flew
as coasts (``shielded_actions``, over all its episodes).

Policies: a trained model (a stable-baselines3 .zip, or a run folder: its best_model.zip, else
final_model.zip; the run's env config is used; an RLlib run folder or checkpoint from
``massprops train --trainer rllib``, which needs the rllib extra), a TorchScript file (.pt or
.ts: logits or actions of a float32 batch of observations), a Python callable
``module:function`` or ``path/to/file.py:function`` (a batch of observations to a batch of
actions; ``module:attribute`` for an object), "single", "triple", "thrusting" (the
paper's maneuvers), "random", "coast", "openloop" (a CEM-optimized jet timeline from
training plants; or the path of a saved plan .json), "greedy" (a model-based information
planner), and for the information limit "oed" (the timeline optimized for the Cramér–Rao
bound), "greedy_crlb" (the planner scoring the Fisher information of the rates),
"oed_posterior" (the timeline optimized for the posterior bound under calibration priors) and
"greedy_posterior" (the planner scoring that posterior bound); and as references, "oracle",
"oracle_crlb" and "oracle_posterior" (`agents.oracle`: each plant's own timeline, optimized on
its true plant for the LSE's error, the Cramér–Rao bound and the posterior bound).

Policy files are loaded without unpickling (`agents.policy_files`): an SB3 model is rebuilt
from plain information, its weights read as tensors only. What only a pickle could load (an
RLlib checkpoint, VecNormalize statistics saved only as a pickle, a model zip whose
architecture only its pickled fields give) is refused unless trusted: ``trust_pickle=True``,
``massprops evaluate --trust-pickle``."""

from __future__ import annotations

import csv
import dataclasses
import json
import multiprocessing
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from agents.policy_files import (
    TORCHSCRIPT_SUFFIXES,
    callable_name,
    check_sb3_file,
    is_callable_spec,
    load_callable_policy,
    load_sb3_policy,
    load_torchscript_policy,
    refuse_pickle,
    resolve_callable,
)
from agents.rllib_trainer import rllib_module_path
from agents.rollout import (
    CoastPolicy,
    EpisodeResults,
    RandomPolicy,
    ScriptedPolicy,
    rollout,
)
from massprops_env.config import ERROR_FIELDS, EnvConfig

SCRIPTED = ("single", "triple", "thrusting")
SIMPLE = ("random", "coast")
ORACLES = ("oracle", "oracle_crlb", "oracle_posterior")
"""`agents.oracle.ORACLE_NAMES`' values, named here without importing the compiled core."""
PLANNERS = (
    "openloop",
    "greedy",
    "oed",
    "greedy_crlb",
    "oed_posterior",
    "greedy_posterior",
    *ORACLES,
)
"""`agents.baselines.BASELINES`, named here without importing the compiled core."""
KNOWN_NAMES = SCRIPTED + SIMPLE + PLANNERS
REFERENCE = "triple"
ORACLE = "oracle"
"""The oracle the eps(I) tables divide by: the LSE oracle (`agents.oracle`)."""
RESULT_KEYS = (
    "eps_I_median",
    "eps_I_mean",
    "eps_I_p10",
    "eps_I_p90",
    "eps_R_median",
    "cond_median",
    "jet_seconds_mean",
    "peak_rate_deg_s",
    "rate_violations",
    "shielded_actions",
    "ratio_to_triple",
    "ratio_to_oracle",
)


def parse_policy_list(text: str) -> list[str]:
    """Comma-separated policy specs, each checked by `check_policy_spec`."""
    specs = [s.strip() for s in str(text).split(",") if s.strip()]
    for spec in specs:
        check_policy_spec(spec)
    return specs


def check_policy_spec(spec: str) -> None:
    """ValueError unless ``spec`` names a known policy, an existing model / plan / TorchScript
    file, or a Python callable (``module:attribute``: its module is imported, its attribute
    looked up)."""
    if spec in KNOWN_NAMES:
        return
    if is_callable_spec(spec):
        resolve_callable(spec)
        return
    path = Path(spec)
    if path.suffix.lower() == ".onnx":
        raise ValueError(
            f"policy {spec!r}: ONNX files are not read (neither onnx nor onnxruntime is a "
            "dependency); export the policy as TorchScript (torch.jit.save, .pt) or give it "
            "as a Python callable module:function"
        )
    suffixes = (".zip", ".json", *TORCHSCRIPT_SUFFIXES)
    looks_like_path = path.suffix in suffixes or "/" in spec or path.exists()
    if not looks_like_path:
        raise ValueError(
            f"unknown policy {spec!r}; known: {', '.join(KNOWN_NAMES)}, or a model .zip / run "
            "folder / openloop plan .json / TorchScript .pt or .ts file, or a Python callable "
            "module:function or path/to/file.py:function"
        )
    if not path.exists():
        raise ValueError(f"policy file {spec!r} does not exist")
    if path.suffix in TORCHSCRIPT_SUFFIXES and not path.is_file():
        raise ValueError(f"policy {spec!r}: a TorchScript file must be a file")
    if path.is_dir() and model_in_run(path) is None and rllib_module_path(path) is None:
        raise ValueError(
            f"run folder {spec!r} holds no best_model.zip or final_model.zip (nor an RLlib "
            "checkpoint)"
        )


def model_in_run(folder: Path) -> Path | None:
    for name in ("best_model.zip", "final_model.zip"):
        if (folder / name).exists():
            return folder / name
    return None


def run_env_config(spec: str) -> tuple[str, dict[str, Any]] | None:
    """(env_id, env_kwargs) a trained model was trained with, if its run folder says."""
    if spec in KNOWN_NAMES or is_callable_spec(spec):
        return None
    path = Path(spec)
    if not (path.is_dir() or path.suffix == ".zip"):  # only a model has a run folder
        return None
    folder = path if path.is_dir() else path.parent
    config = folder / "config.yaml"
    if not config.exists():
        return None
    data = yaml.safe_load(config.read_text())
    return data["env_id"], data["env_kwargs"]


def policy_name(spec: str) -> str:
    if spec in KNOWN_NAMES:
        return spec
    if is_callable_spec(spec):
        return callable_name(spec)
    path = Path(spec)
    if path.suffix == ".json":
        return f"openloop:{path.stem}"
    return path.name if path.is_dir() else path.stem


def make_policy(spec: str, env_id: str, env_kwargs: dict[str, Any], *, trust_pickle: bool = False):
    """The policy object for ``spec`` (see the module docstring). ``trust_pickle``: also load
    what only unpickling can (`agents.policy_files`); without it such a file is refused with
    `agents.policy_files.UntrustedPickleError`, a ValueError naming it."""
    check_policy_spec(spec)
    if spec in SCRIPTED:
        return ScriptedPolicy(spec)
    if spec == "random":
        return RandomPolicy(seed=0)
    if spec == "coast":
        return CoastPolicy()
    if is_callable_spec(spec):
        return load_callable_policy(spec, env_id, env_kwargs, name=policy_name(spec))
    path = Path(spec)
    if path.suffix in TORCHSCRIPT_SUFFIXES:
        return load_torchscript_policy(path, env_id, env_kwargs, name=policy_name(spec))
    if spec in PLANNERS or path.suffix == ".json":
        from agents.baselines import make_baseline

        if spec in PLANNERS:
            return make_baseline(spec, env_id, env_kwargs)
        return make_baseline("openloop", env_id, env_kwargs, plan_path=path)
    if path.is_dir() and model_in_run(path) is None:
        check_rllib_trust(path, trust_pickle)
        from agents.rllib_trainer import load_rllib_policy

        return load_rllib_policy(path, policy_name(spec))
    model_path = model_in_run(path) if path.is_dir() else path
    return load_sb3_policy(model_path, env_id, env_kwargs, trust_pickle, name=policy_name(spec))


def check_rllib_trust(path: Path, trust_pickle: bool) -> None:
    """`agents.policy_files.UntrustedPickleError` for an RLlib checkpoint not trusted."""
    if not trust_pickle:
        refuse_pickle(path, "an RLlib checkpoint, whose module state and constructor are pickles")


def check_policy_loads(
    spec: str, env_id: str, env_kwargs: dict[str, Any], trust_pickle: bool = False
) -> None:
    """The errors loading ``spec``'s file would raise, before any policy flies: a model or
    statistics only a pickle could load (not trusted), a TorchScript file that does not take
    the env's observations. Reads no pickle; builds no SB3 model."""
    if spec in KNOWN_NAMES or is_callable_spec(spec):
        return
    path = Path(spec)
    if path.suffix in TORCHSCRIPT_SUFFIXES:
        load_torchscript_policy(path, env_id, env_kwargs)
    elif path.is_dir() and model_in_run(path) is None:
        check_rllib_trust(path, trust_pickle)
    elif path.suffix == ".zip" or path.is_dir():
        model_path = model_in_run(path) if path.is_dir() else path
        check_sb3_file(model_path, env_id, env_kwargs, trust_pickle)


@dataclass(frozen=True, eq=False)
class PolicyResult:
    """One policy's episodes and, with ``--estimators``, every estimator's outcome on them."""

    name: str
    results: EpisodeResults
    estimates: dict | None = None

    def summary(
        self, reference_median: float, oracle_median: float | None = None
    ) -> dict[str, Any]:
        """The figures of `RESULT_KEYS`: the ratios are this policy's median eps(I) over
        ``reference_median`` (the triple spin-up's) and ``oracle_median`` (the oracle's;
        ``ratio_to_oracle`` None without it)."""
        r = self.results
        p10, median, p90 = np.percentile(r.eps_I, [10, 50, 90])
        return {
            "eps_I_median": float(median),
            "eps_I_mean": float(np.mean(r.eps_I)),
            "eps_I_p10": float(p10),
            "eps_I_p90": float(p90),
            "eps_R_median": None if r.eps_R is None else float(np.median(r.eps_R)),
            "cond_median": float(np.median(r.cond)),
            "jet_seconds_mean": float(np.mean(r.jet_seconds)),
            "peak_rate_deg_s": float(np.max(r.peak_rate_deg_s)),
            "rate_violations": int(np.sum(r.rate_violation)),
            "shielded_actions": (
                None if r.shielded_actions is None else int(np.sum(r.shielded_actions))
            ),
            "ratio_to_triple": float(median / reference_median),
            "ratio_to_oracle": None if oracle_median is None else float(median / oracle_median),
        }


def _evaluate_one(
    spec: str,
    env_id: str,
    env_kwargs: dict[str, Any],
    seeds: tuple[int, int],
    threads: int | None,
    estimators: tuple[str, ...] = (),
    priors: str | None = None,
    trust_pickle: bool = False,
):
    from massprops_env.vector_env import SaferVectorEnv

    if threads is not None:
        import numba
        import torch

        numba.set_num_threads(threads)
        torch.set_num_threads(threads)
    start, count = seeds
    rollout_kwargs = dict(env_kwargs)
    if estimators:  # the same episodes, recorded, with their bounds
        rollout_kwargs.update(record_episode=True, track_information=True)
    env = SaferVectorEnv(autoreset_mode="SameStep", num_envs=count, **rollout_kwargs)
    policy = make_policy(spec, env_id, env_kwargs, trust_pickle=trust_pickle)
    results = rollout(policy, env, seed=start)
    estimates = None
    if estimators:
        from agents.estimators import estimate_episodes

        estimates = estimate_episodes(
            results.recordings, estimators, priors=priors, world=env.config.error_sources()
        )
        results = dataclasses.replace(results, recordings=None)  # not worth shipping back
    return PolicyResult(policy_name(spec), results, estimates)


def evaluate_policies(
    specs: list[str],
    env_id: str,
    env_kwargs: dict[str, Any],
    seeds: tuple[int, int],
    *,
    processes: int = 1,
    estimators: tuple[str, ...] = (),
    ray_address: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    priors: str | None = None,
    trust_pickle: bool = False,
) -> dict[str, PolicyResult]:
    """Evaluate every spec (plus the triple spin-up) on the same plants; by name, in order.

    With ``estimators`` (see `agents.estimators`), every policy's episodes are also estimated
    by each of them from the same recorded gyro data. ``processes`` > 1: one process per
    policy at a time; ``ray_address`` ("local" or a cluster's address): one Ray task per
    policy instead. Either way each policy runs with one thread, so the numbers are the
    same digit for digit. ``progress``: called as ``progress(done, total, name)`` before the
    first policy and after each one finishes. ``priors``: the calibrated estimators' (``map``'s)
    priors, an error preset's name, whatever the world; None: the world's own bounds.
    ``trust_pickle``: also load policy files only unpickling can (`make_policy`); without it
    such a file is refused before any policy flies (`check_policy_loads`)."""
    specs = list(dict.fromkeys([*specs, REFERENCE] if REFERENCE not in specs else specs))
    names = [policy_name(spec) for spec in specs]
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ValueError(
            f"two policies would be reported as {', '.join(map(repr, twice))}: a policy is named "
            "after its file or folder, so give the runs distinct folder names (a symlink will do)"
        )
    for spec in specs:
        check_policy_spec(spec)
        trained = run_env_config(spec)
        if trained is not None and (
            trained[0] != env_id or episode_config(trained[1]) != episode_config(env_kwargs)
        ):
            raise ValueError(
                f"{spec!r} was trained on {trained[0]} with other env kwargs than this "
                "evaluation's; evaluate it on its own env (omit --env-id / --env-config / "
                "--env-kwarg)"
            )
    for spec in specs:  # a file that cannot load is named before any policy flies
        check_policy_loads(spec, env_id, env_kwargs, trust_pickle)
    if set(specs) & set(ORACLES):  # a world the oracle cannot fly is named before any work
        from agents.openloop import resolve_env_kwargs
        from agents.oracle import check_oracle_world

        check_oracle_world(resolve_env_kwargs(env_id, env_kwargs))
    report = progress or (lambda done, total, label: None)
    report(0, len(specs), "")
    if priors is not None:
        from agents.estimators import resolve_priors

        resolve_priors(priors)  # an unknown preset is named before any policy flies
    arguments = [(s, env_id, env_kwargs, seeds, 1, estimators, priors, trust_pickle) for s in specs]
    if ray_address is not None:
        done = _evaluate_on_ray(arguments, ray_address, report)
    elif processes > 1:
        # spawn, not fork: a forked child of a process that ran numba's OpenMP threads can hang.
        context = multiprocessing.get_context("spawn")
        with ProcessPoolExecutor(max_workers=processes, mp_context=context) as pool:
            futures = {pool.submit(_evaluate_one, *a): i for i, a in enumerate(arguments)}
            done = [None] * len(specs)
            for count, future in enumerate(as_completed(futures), 1):
                done[futures[future]] = future.result()
                report(count, len(specs), done[futures[future]].name)
    else:
        done = []
        for spec in specs:
            serial = (spec, env_id, env_kwargs, seeds, None, estimators, priors, trust_pickle)
            done.append(_evaluate_one(*serial))
            report(len(done), len(specs), done[-1].name)
    return {result.name: result for result in done}


def _evaluate_on_ray(arguments: list[tuple], address: str, report) -> list[PolicyResult]:
    """One Ray task per policy (one CPU each); a cluster's nodes must see the same model
    files and run the same code as this machine."""
    import ray

    from agents.ray_cluster import connect

    connect(address)
    task = ray.remote(num_cpus=1)(_evaluate_one)
    refs = [task.remote(*a) for a in arguments]
    return ray_gather(refs, lambda count, result: report(count, len(refs), result.name))


def ray_gather(refs: list, on_done: Callable[[int, Any], None]) -> list:
    """The results of Ray ``refs`` in their order, calling ``on_done(count, result)`` as each
    finishes (in the order they finish)."""
    import ray

    position = {ref: i for i, ref in enumerate(refs)}
    results: list = [None] * len(refs)
    pending = list(refs)
    while pending:
        ready, pending = ray.wait(pending, num_returns=1)
        for ref in ready:
            results[position[ref]] = ray.get(ref)
            on_done(len(refs) - len(pending), results[position[ref]])
    return results


NEUTRAL_FIELDS = ("reward_mode", "track_information", "record_episode")
"""Env kwargs that change neither the plants, the dynamics nor what a policy observes: a
policy trained with other values is evaluated on the same episodes."""
PLANT_FIELDS = (
    "plant",
    "population_spread",
    "moment_spread",
    "axis_tilt_deg",
    "com_offset_m",
    "rate_shield",
)
"""Env kwargs that choose the plants and the rate shield but not what a policy observes: a
policy may be flown on other plants than it was trained on, shielded or not (``--plants``,
``--rate-shield``)."""


def episode_config(kwargs: dict[str, Any]) -> EnvConfig:
    """What of the env kwargs ``kwargs`` a trained policy depends on, as an env config: two
    kwargs whose configs are equal give a policy the same dynamics and observations, so a
    policy trained with one may be evaluated (`evaluate_policies`) or flown in every world
    (`agents.robustness.clean_base`) with the other.

    The `NEUTRAL_FIELDS`, the `PLANT_FIELDS` and the true plant's errors (`ERROR_FIELDS`: a
    policy may be flown in another world than it was trained in, which is what the
    robustness evaluation does) are at their defaults (set before the config is built: a
    plant file a policy was trained on need not exist where it is evaluated)."""
    reset = NEUTRAL_FIELDS + PLANT_FIELDS + ERROR_FIELDS
    defaults = EnvConfig()
    return EnvConfig(**{**_tupled(kwargs), **{f: getattr(defaults, f) for f in reset}})


def _tupled(kwargs: dict[str, Any]) -> dict[str, Any]:
    out = dict(kwargs)
    if isinstance(out.get("gyro_bias_deg_s"), list):
        out["gyro_bias_deg_s"] = tuple(out["gyro_bias_deg_s"])
    return out


def summarize(
    results: dict[str, PolicyResult], env_id: str, seeds: tuple[int, int]
) -> dict[str, Any]:
    reference = float(np.median(results[REFERENCE].results.eps_I))
    oracle = float(np.median(results[ORACLE].results.eps_I)) if ORACLE in results else None
    policies = {name: r.summary(reference, oracle) for name, r in results.items()}
    if results[REFERENCE].estimates is not None:
        from agents.estimators import summarize as summarize_estimators

        for name, r in results.items():
            policies[name].update(
                summarize_estimators(r.estimates, r.results.crlb_I, r.results.crlb_R)
            )
        if "ml" in results[REFERENCE].estimates:
            ml = {name: p["estimators"]["ml"]["eps_I_median"] for name, p in policies.items()}
            for name, p in policies.items():
                p["ml_ratio_to_triple"] = ml[name] / ml[REFERENCE]
                if oracle is not None:
                    p["ml_ratio_to_oracle"] = ml[name] / ml[ORACLE]
    return {"env_id": env_id, "seeds": [seeds[0], seeds[1]], "policies": policies}


def format_table(summary: dict[str, Any], markdown: bool = False) -> str:
    """The comparison table (plain text, or Markdown); with estimators, the information
    table after it (`format_information_table`)."""
    full = any(p["eps_R_median"] is not None for p in summary["policies"].values())
    shield = any(p.get("shielded_actions") is not None for p in summary["policies"].values())
    oracle = any(p.get("ratio_to_oracle") is not None for p in summary["policies"].values())
    headers = ["policy", "ε(I) median %", "mean", "p10", "p90"]
    headers += ["ε(R) median %"] if full else []
    headers += ["cond median", "jet-s mean", "peak deg/s", "rate viol."]
    headers += ["shielded"] if shield else []
    headers += ["ε(I) / triple"] + (["ε(I) / oracle"] if oracle else [])
    rows = []
    for name, p in summary["policies"].items():
        row = [
            name,
            _g(p["eps_I_median"]),
            _g(p["eps_I_mean"]),
            _g(p["eps_I_p10"]),
            _g(p["eps_I_p90"]),
        ]
        row += [_g(p["eps_R_median"])] if full else []
        row += [_g(p["cond_median"]), f"{p['jet_seconds_mean']:.1f}", f"{p['peak_rate_deg_s']:.1f}"]
        row += [str(p["rate_violations"])]
        row += [str(p["shielded_actions"])] if shield else []
        row += [f"{p['ratio_to_triple']:.3f}"]
        row += [f"{p['ratio_to_oracle']:.3f}"] if oracle else []
        rows.append(row)
    start, count = summary["seeds"]
    footer = (
        f"{summary['env_id']}: {count} held-out plants and noise seeds "
        f"{start}..{start + count - 1}, the same for every policy"
    )
    if oracle:
        footer += (
            "; ε(I) / oracle: each median over the LSE oracle's (each plant's own timeline, "
            "optimized on its true plant)"
        )
    if shield:
        footer += "; rate shield on: 'shielded' counts the actions it flew as coasts (all episodes)"
    table = _render(headers, rows, markdown, None if markdown else footer)
    if "estimators" in next(iter(summary["policies"].values())):
        table += "\n\n" + format_information_table(summary, markdown)
    return table


ESTIMATOR_LABELS = {"lse": "LSE", "bias_compensated": "BC", "ml": "ML", "map": "MAP"}
"""Short column labels; an estimator without one is labelled by its name."""


def format_information_table(summary: dict[str, Any], markdown: bool = False) -> str:
    """Per policy: the median Cramér–Rao bound and, per estimator, the median eps, the RMS of
    eps over the episode's own bound (1 for an efficient estimator) and the converged share."""
    policies = summary["policies"]
    first = next(iter(policies.values()))
    names = list(first["estimators"])
    full = first["crlb_R_median"] is not None
    groups = ["I", "R"] if full else ["I"]
    headers = ["policy"] + [f"crlb_{g} median %" for g in groups]
    for est in names:
        label = ESTIMATOR_LABELS.get(est, est)
        headers += [f"{label} ε({g}) median %" for g in groups]
        headers += [f"{label} RMS ε({g})/crlb" for g in groups] + [f"{label} conv."]
    if "ml_ratio_to_triple" in first:
        headers.append("ML ε(I) / triple's")
    if "ml_ratio_to_oracle" in first:
        headers.append("ML ε(I) / oracle's")
    rows = []
    for policy, p in policies.items():
        row = [policy] + [_g(p[f"crlb_{g}_median"]) for g in groups]
        for est in names:
            e = p["estimators"][est]
            row += [_g(e[f"eps_{g}_median"]) for g in groups]
            row += [_g(e[f"eps_{g}_over_crlb_rms"]) for g in groups]
            row.append(f"{100 * e['converged_fraction']:.1f} %")
        if "ml_ratio_to_triple" in p:
            row.append(f"{p['ml_ratio_to_triple']:.3f}")
        if "ml_ratio_to_oracle" in p:
            row.append(f"{p['ml_ratio_to_oracle']:.3f}")
        rows.append(row)
    footer = (
        "crlb: the Cramér–Rao bound of each episode's data on its true plant (RMS relative "
        "error of an efficient estimator);\nRMS ε/crlb: over the episodes, each divided by its "
        "own bound (1 = efficient); LSE: the paper's, BC: bias-compensated, ML: output-error "
        "maximum likelihood;\nconv.: LSE full rank, BC trusted, ML converged"
    )
    return _render(headers, rows, markdown, None if markdown else footer)


def _render(headers: list[str], rows: list[list[str]], markdown: bool, footer: str | None) -> str:
    if markdown:
        lines = ["| " + " | ".join(headers) + " |", "|" + "|".join("---" for _ in headers) + "|"]
        lines += ["| " + " | ".join(r) + " |" for r in rows]
        return "\n".join(lines)
    widths = [max(len(h), *(len(r[i]) for r in rows)) for i, h in enumerate(headers)]

    def line(cells: list[str]) -> str:
        aligned = (
            c.ljust(w) if i == 0 else c.rjust(w)
            for i, (c, w) in enumerate(zip(cells, widths, strict=True))
        )
        return "  ".join(aligned)

    out = [line(headers), line(["-" * w for w in widths])] + [line(r) for r in rows]
    if footer:
        out.append(footer)
    return "\n".join(out)


def _g(value: float | None) -> str:
    if value is None:
        return "–"
    return f"{value:.3g}" if abs(value) < 1e4 else f"{value:.2e}"


def write_outputs(
    summary: dict[str, Any], results: dict[str, PolicyResult], out_dir: Path, config: EnvConfig
) -> None:
    """evaluation.json, evaluation.csv, evaluation.md and the plots into ``out_dir``."""
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "evaluation.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n")
    (out_dir / "evaluation.md").write_text(format_table(summary, markdown=True) + "\n")
    with (out_dir / "evaluation.csv").open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(["policy", *RESULT_KEYS])
        for name, p in summary["policies"].items():
            writer.writerow([name, *("" if p[k] is None else p[k] for k in RESULT_KEYS)])
    if "estimators" in next(iter(summary["policies"].values())):
        with (out_dir / "estimators.csv").open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(
                ["policy", "estimator", "crlb_I_median", "crlb_R_median", *ESTIMATOR_KEYS]
            )
            for name, p in summary["policies"].items():
                for est, e in p["estimators"].items():
                    cells = [
                        p["crlb_I_median"],
                        p["crlb_R_median"],
                        *(e[k] for k in ESTIMATOR_KEYS),
                    ]
                    writer.writerow([name, est, *("" if c is None else c for c in cells)])
        write_efficiency_plot(results, out_dir)
        np.savez_compressed(out_dir / "episodes.npz", **_episode_arrays(results))
    write_plots(results, out_dir, config)


def _episode_arrays(results: dict[str, PolicyResult]) -> dict[str, np.ndarray]:
    """Per policy and episode: the bounds and every estimator's errors, as
    "<policy>/crlb_I", "<policy>/<estimator>/eps_I", ... (episodes.npz)."""
    arrays = {}
    for name, r in results.items():
        for key in ("crlb_I", "crlb_R", "eps_I", "eps_R"):
            value = getattr(r.results, key)
            if value is not None:
                arrays[f"{name}/{key}"] = value
        for est, e in (r.estimates or {}).items():
            arrays[f"{name}/{est}/eps_I"] = e.eps_I
            arrays[f"{name}/{est}/converged"] = e.converged
            if e.eps_R is not None:
                arrays[f"{name}/{est}/eps_R"] = e.eps_R
    return arrays


ESTIMATOR_KEYS = (
    "eps_I_median",
    "eps_I_rms",
    "eps_I_p90",
    "eps_R_median",
    "eps_R_rms",
    "eps_I_over_crlb_rms",
    "eps_R_over_crlb_rms",
    "converged_fraction",
)


def write_efficiency_plot(results: dict[str, PolicyResult], out_dir: Path) -> None:
    """eps_vs_crlb.png: one panel per estimator, every episode's eps(I) against its own
    Cramér–Rao bound (dots, one colour per policy) and each policy's medians (a labelled
    marker); on the diagonal an estimator is efficient."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shown = {n: r for n, r in results.items() if np.isfinite(r.results.crlb_I).any()}
    estimators = list(next(iter(results.values())).estimates)
    bounds = np.concatenate(
        [r.results.crlb_I[np.isfinite(r.results.crlb_I)] for r in shown.values()]
    )
    errors = np.concatenate([e.eps_I for r in shown.values() for e in r.estimates.values()])
    low = 0.5 * min(bounds.min(), max(errors.min(), 1e-6))
    high = 2.0 * max(bounds.max(), errors.max())
    fig, axes = plt.subplots(
        1,
        len(estimators),
        figsize=(4.2 * len(estimators), 4.4),
        dpi=100,
        squeeze=False,
        sharex=True,
        sharey=True,
    )
    for ax, est in zip(axes[0], estimators, strict=True):
        for color, (name, r) in enumerate(shown.items()):
            bound = r.results.crlb_I
            ok = np.isfinite(bound)
            eps = np.maximum(r.estimates[est].eps_I[ok], low)
            ax.scatter(bound[ok], eps, s=5, color=f"C{color % 10}", alpha=0.35, linewidths=0)
            ax.scatter(
                np.median(bound[ok]),
                np.median(eps),
                s=40,
                color=f"C{color % 10}",
                edgecolors="black",
                linewidths=0.6,
                label=name,
                zorder=3,
            )
        ax.plot([low, high], [low, high], "k-", lw=0.8)
        ax.plot([low, high], [0.73 * low, 0.73 * high], "k:", lw=0.8)
        ax.set(xscale="log", yscale="log", xlim=(low, high), ylim=(low, high))
        ax.set_title(ESTIMATOR_LABELS.get(est, est), fontsize=10)
        ax.set_xlabel("episode's Cramér–Rao bound crlb_I, %")
        ax.grid(True, which="both", alpha=0.3)
    axes[0][0].set_ylabel("ε(I), %")
    axes[0][-1].legend(fontsize=6, loc="upper left", title="medians", title_fontsize=7)
    fig.suptitle(
        "Each episode's error against its own bound: on the line ε = crlb an estimator is "
        "efficient (dotted: 0.73 crlb, an efficient estimator's median)",
        fontsize=9,
    )
    fig.tight_layout()
    fig.savefig(out_dir / "eps_vs_crlb.png")
    plt.close(fig)


def write_plots(results: dict[str, PolicyResult], out_dir: Path, config: EnvConfig) -> None:
    """eps_box.png (eps per policy) and episode.png (one episode: a learned or the first
    policy beside the triple spin-up: rates, firings, cond)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = list(results)
    parts = [("ε(I)", [results[n].results.eps_I for n in names])]
    if results[names[0]].results.eps_R is not None:
        parts.append(("ε(R)", [results[n].results.eps_R for n in names]))
    fig, axes = plt.subplots(
        1, len(parts), figsize=(1.2 + 0.9 * len(names) * len(parts), 3.8), dpi=110, squeeze=False
    )
    for ax, (label, data) in zip(axes[0], parts, strict=True):
        ax.boxplot(
            [np.maximum(d, 1e-6) for d in data],
            whis=(10, 90),
            showfliers=True,
            flierprops={"markersize": 2},
        )
        ax.set_xticks(range(1, len(names) + 1), names, rotation=30, ha="right", fontsize=8)
        ax.set_yscale("log")
        ax.set_ylabel(f"final {label}, %")
        ax.grid(True, axis="y", which="both", alpha=0.3)
    axes[0][0].set_title(
        f"{len(results[names[0]].results.eps_I)} held-out plants (whiskers p10-p90)", fontsize=9
    )
    fig.tight_layout()
    fig.savefig(out_dir / "eps_box.png")
    plt.close(fig)

    learned = [n for n in names if n not in KNOWN_NAMES and not n.startswith("openloop:")]
    shown = [learned[0] if learned else names[0], REFERENCE]
    fig, axes = plt.subplots(3, 2, figsize=(10, 6.4), dpi=100, sharex=True)
    dt = 1.0 / config.gyro_rate_hz
    families = ("roll", "pitch", "yaw", "x", "y", "z")
    for col, name in enumerate(shown):
        trace = results[name].results.trace
        t_end = np.asarray(trace["t"])
        samples = np.concatenate(trace["samples"]) if trace["samples"] else np.zeros((0, 3))
        k = samples.shape[0] // max(len(t_end), 1)
        times = (
            np.concatenate(
                [te - config.decision_interval + dt * np.arange(1, k + 1) for te in t_end]
            )
            if k
            else []
        )
        ax = axes[0][col]
        for axis, color in zip(range(3), ("C0", "C1", "C2"), strict=True):
            ax.plot(
                times, np.rad2deg(samples[:, axis]), color=color, lw=0.8, label=f"ω{'xyz'[axis]}"
            )
        ax.set_ylabel("rate, deg/s")
        ax.set_title(f"{name}: plant 0", fontsize=10)
        ax.legend(fontsize=7, loc="upper right")
        ax = axes[1][col]
        for te, fired in zip(t_end, trace["fired"], strict=True):
            for part in fired:
                row = families.index(part[1:])
                ax.broken_barh(
                    [(te - config.decision_interval, config.decision_interval)],
                    (row - 0.4, 0.8),
                    color="C3" if part[0] == "+" else "C0",
                )
        ax.set_yticks(range(6), families)
        ax.set_ylabel("firing (+ red, - blue)")
        ax = axes[2][col]
        ax.semilogy(t_end, np.minimum(trace["cond"], 1e9), "k.-", lw=0.8, ms=3)
        ax.set_ylabel("cond(Φ)")
        ax.set_xlabel("t, s")
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out_dir / "episode.png")
    plt.close(fig)


def evaluate_and_report(
    specs: list[str],
    env_id: str,
    env_kwargs: dict[str, Any],
    seeds: tuple[int, int],
    *,
    out_dir: Path | None = None,
    processes: int = 1,
    estimators: tuple[str, ...] = (),
    ray_address: str | None = None,
    progress: Callable[[int, int, str], None] | None = None,
    priors: str | None = None,
    trust_pickle: bool = False,
) -> dict[str, Any]:
    """Evaluate (`evaluate_policies`) and write the outputs into ``out_dir`` if given
    (`write_outputs`); returns the summary (`summarize`; `format_table` renders it)."""
    results = evaluate_policies(
        specs,
        env_id,
        env_kwargs,
        seeds,
        processes=processes,
        estimators=estimators,
        ray_address=ray_address,
        progress=progress,
        priors=priors,
        trust_pickle=trust_pickle,
    )
    summary = summarize(results, env_id, seeds)
    if out_dir is not None:
        write_outputs(summary, results, Path(out_dir), EnvConfig(**_tupled(env_kwargs)))
    return summary
