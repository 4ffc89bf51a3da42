"""``massprops bench``: how fast the env, the vector env, the estimator and PPO on them run.

Measurements (all on ``MassProps/SaferInertia-v0`` with its default config):

- single env steps/s through ``gym.make`` (Gymnasium's wrappers included), random actions
  sampled before the timed loop, resets included as episodes end;
- vector env env-steps/s at N = 1, 16, 256, 1024 (`SaferVectorEnv` via ``gym.make_vec(...,
  vectorization_mode="vector_entry_point")``, pre-sampled random actions, autoresets
  included), and the RSS increase of making and stepping one with N = 4096;
- the estimator's cost per decision interval (50 samples folded + one solve, one body) in
  compiled code, and through the Python API (`EstimatorBatch.update` + ``solve``, B = 1);
- a plain reference of the same step (`ReferenceEnv`: scipy ``solve_ivp`` RK45 and a numpy
  estimator) and the single env's speed-up over it;
- a fixed compiled workload (`reference.reference_kernel`: 50 gyro samples x 2 RK4 substeps
  of the rigid body plus a 6x6 Gram update per env-step, one thread) run in the same bench,
  and the best native vector env rate over it (``vector_over_reference``): the vector env
  against what one core does with about a decision interval's arithmetic, a ratio that
  carries over between machines better than raw rates;
- the compiled floor: the env's compiled step (`kernel.step_chunk`) for one body in a
  numba loop, one thread, no Python per step;
- the share of a short PPO run (the default training config) spent inside the env.

Diagnostics beside them: per-layer profiles (the engine's kernel timed apart from the Python
around it), the N = 16 vector env with the serial kernel forced and, under numba's OpenMP
layer, N = 16 and 256 in a fresh process with ``OMP_WAIT_POLICY=PASSIVE``.

Throughputs are the best of several repeats (the best repeat is the one least disturbed by
other work on the machine); each repeat's value is in the JSON. The project's speed targets
are checked and reported PASS/MISS, with a breakdown of where the time goes.

The parts are the sibling modules (`massprops.bench.envs`, `estimator`, `reference`,
`ppo`); this module runs them all, checks the targets and prints the report.
"""

from __future__ import annotations

import operator
import os
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, NamedTuple

from massprops.bench.envs import (
    MEMORY_ENVS,
    VECTOR_SIZES,
    bench_floor,
    bench_information_cost,
    bench_memory,
    bench_posterior_cost,
    bench_single,
    bench_vector,
    bench_vector_passive_wait,
    bench_vector_serial,
)
from massprops.bench.estimator import bench_estimator, bench_map, bench_ml
from massprops.bench.ppo import bench_ppo
from massprops.bench.reference import (
    REFERENCE_ATOL,
    REFERENCE_RTOL,
    bench_reference,
    bench_reference_kernel,
)
from massprops.bench.timing import ENV_ID, FULL, MIB, QUICK, Sizes, machine_info
from massprops_env.config import EnvConfig

_OPS = {">=": operator.ge, "<=": operator.le, "<": operator.lt}


@dataclass(frozen=True)
class Target:
    """A speed target: ``value <op> bound``."""

    key: str
    label: str
    op: str  # ">=", "<=" or "<"
    bound: float
    unit: str = ""

    def met(self, value: float) -> bool:
        return _OPS[self.op](value, self.bound)


TARGETS = (
    Target("single_over_reference", "single env / reference", ">=", 30.0, "x"),
    Target(
        "vector_over_reference",
        "best vector env / reference kernel (1 thread)",
        ">=",
        1.0,
        "x",
    ),
    Target("vector_256_over_single", "vector env N=256 / single env", ">=", 5.0, "x"),
    Target("vector_env_4096_memory_mib", "vector env N=4096 RSS increase", "<", 1024.0, "MiB"),
    Target("ppo_env_time_fraction", "PPO: share of wall time in the env", "<=", 0.2),
    Target(
        "information_step_cost_ratio",
        "env step with / without the information, N=256",
        "<=",
        1.3,
        "x",
    ),
    Target(
        "posterior_step_cost_ratio",
        "env step with / without the posterior terms, N=256",
        "<=",
        2.0,
        "x",
    ),
    Target("ml_fit_ms", "ML fit of one 60 s episode (compiled)", "<=", 20.0, "ms"),
    Target("map_fit_ms", "MAP fit of one 60 s flight episode (compiled)", "<=", 60.0, "ms"),
    Target("wall_time_s", "whole bench wall time (default sizes)", "<", 120.0, "s"),
)
"""The targets the bench checks (PASS/MISS), with the measurement each reads."""


@dataclass
class _Progress:
    quiet: bool = False
    start: float = field(default_factory=time.perf_counter)

    def __call__(self, what: str) -> None:
        if not self.quiet:
            print(f"[{time.perf_counter() - self.start:6.1f} s] {what}", file=sys.stderr)


class Measurement(NamedTuple):
    """One measurement of the bench: its key in the results' ``details`` (and in what
    `_measure` returns), the progress line before it (None: none), and the call that takes it
    (``sizes``, ``seed``, ``options``) -> its result."""

    key: str
    progress: str | None
    run: Callable[[Sizes, int, dict[str, Any]], Any]


def _vector_sizes(sizes: Sizes, seed: int, options: dict[str, Any]) -> dict[int, Any]:
    progress = options["progress"]
    vector = {}
    for n in VECTOR_SIZES:
        progress(f"vector env, N = {n}")
        vector[n] = bench_vector(n, sizes.vector_steps[n], sizes, seed, profile=n >= 16)
    return vector


def _passive_wait(sizes: Sizes, seed: int, options: dict[str, Any]) -> dict[str, float] | None:
    if machine_info()["numba_threading_layer"] != "omp":
        return None
    options["progress"]("vector env, N = 16 and 256, OMP_WAIT_POLICY=PASSIVE (subprocess)")
    return bench_vector_passive_wait(sizes, seed)


def _ppo(sizes: Sizes, seed: int, options: dict[str, Any]) -> dict[str, Any] | None:
    if options["skip_ppo"]:
        return None
    train_config = options["train_config"]
    options["progress"](f"PPO ({train_config or 'default'} training config)")
    return bench_ppo(sizes, train_config)


MEASUREMENTS = (
    Measurement(
        "memory", f"memory of a {MEMORY_ENVS}-env vector env", lambda z, s, o: bench_memory(z, s)
    ),
    Measurement("single", "single env", lambda z, s, o: bench_single(z, s)),
    Measurement("vector", None, _vector_sizes),
    Measurement(
        "serial_16",
        "vector env, N = 16, serial kernel",
        lambda z, s, o: bench_vector_serial(16, z.vector_steps[16], z, s),
    ),
    Measurement("passive", None, _passive_wait),
    Measurement(
        "reference",
        "reference (scipy RK45 + numpy estimator)",
        lambda z, s, o: bench_reference(z, s),
    ),
    Measurement("floor", "compiled floor", lambda z, s, o: bench_floor(z, s)),
    Measurement(
        "reference_kernel",
        "reference kernel (compiled, 1 thread)",
        lambda z, s, o: bench_reference_kernel(z, s),
    ),
    Measurement("estimator", "estimator update", lambda z, s, o: bench_estimator(z, s)),
    Measurement(
        "information",
        "information: vector env N = 256 with and without it; ML fit",
        lambda z, s, o: bench_information_cost(z, s),
    ),
    Measurement(
        "posterior",
        "posterior: vector env N = 256 in the flight world with and without its priors",
        lambda z, s, o: bench_posterior_cost(z, s),
    ),
    Measurement("ml", None, lambda z, s, o: bench_ml(z, s)),
    Measurement("map", "MAP fit of a flight episode", lambda z, s, o: bench_map(z, s)),
    # after the parallel kernels ran (the threading layer is known)
    Measurement("machine", None, lambda z, s, o: machine_info()),
    Measurement("ppo", None, _ppo),
)
"""Every measurement, in the order the bench takes them (the one list of their keys)."""
DETAILS = ("single", "vector", "reference", "floor", "reference_kernel", "estimator")
DETAILS += ("information", "posterior", "ml", "map", "memory", "ppo")
"""The measurements whose results ``details`` carries, in its order."""
REFERENCE_DETAILS = ("steps_per_s", "repeats")
"""The reference's entries in ``details`` (its agreement with the core is reported apart)."""


def _measure(sizes: Sizes, seed: int, options: dict[str, Any]) -> dict[str, Any]:
    """Every `MEASUREMENTS` result by key, after warming up numba's caches."""
    options["progress"]("warming up (numba caches)")
    for n in (1, 16):
        bench_vector(n, 2, QUICK, seed, profile=False)
    measured = {}
    for measurement in MEASUREMENTS:
        if measurement.progress is not None:
            options["progress"](measurement.progress)
        measured[measurement.key] = measurement.run(sizes, seed, options)
    return measured


def _summary(m: dict[str, Any]) -> dict[str, Any]:
    """The headline numbers (what the targets and the report read) of the measurements
    ``m``."""
    rates = {n: v["env_steps_per_s"] for n, v in m["vector"].items()}
    single, reference, floor = m["single"], m["reference"], m["floor"]
    estimator, ppo = m["estimator"], m["ppo"]
    kernel_rate = m["reference_kernel"]["steps_per_s"]
    return {
        "single_steps_per_s": single["steps_per_s"],
        "vector_env_steps_per_s": {str(n): r for n, r in rates.items()},
        "reference_steps_per_s": reference["steps_per_s"],
        "single_over_reference": single["steps_per_s"] / reference["steps_per_s"],
        "compiled_floor_steps_per_s": floor["steps_per_s"],
        "reference_kernel_steps_per_s": kernel_rate,
        "vector_over_reference": max(rates.values()) / kernel_rate,
        "vector_best_n": max(rates, key=rates.get),
        "estimator_update_us": estimator["update_us"],
        "information_step_cost_ratio": m["information"]["ratio"],
        "posterior_step_cost_ratio": m["posterior"]["ratio"],
        "ml_fit_ms": m["ml"]["fit_ms"],
        "map_fit_ms": m["map"]["fit_ms"],
        "estimator_update_python_us": estimator["python_update_us"],
        "estimator_fold_us": estimator["fold_us"],
        "rk4_interval_us": estimator["rk4_interval_us"],
        "ppo_env_time_fraction": None if ppo is None else ppo["env_time_fraction"],
        "ppo_steps_per_s": None if ppo is None else ppo["steps_per_s"],
        "vector_env_4096_memory_mib": m["memory"]["increase_mib"],
        "vector_1024_over_floor": rates[1024] / floor["steps_per_s"],
        "vector_256_over_single": rates[256] / single["steps_per_s"],
        "vector_env_16_serial_kernel_steps_per_s": m["serial_16"],
        "vector_env_omp_passive_steps_per_s": m["passive"],
        "reference_vs_core": {
            "triple_spin_up_relative_difference": reference["triple_spin_up_relative_difference"],
            "triple_spin_up_eps_percent": reference["triple_spin_up_eps_percent"],
            "rtol": REFERENCE_RTOL,
            "atol": REFERENCE_ATOL,
        },
    }


def _details(m: dict[str, Any]) -> dict[str, Any]:
    """The measurements' own results, as ``details`` carries them."""
    details = {key: m[key] for key in DETAILS}
    details["vector"] = {str(n): v for n, v in m["vector"].items()}
    details["reference"] = {k: m["reference"][k] for k in REFERENCE_DETAILS}
    return details


def _settings(quick: bool, seed: int, sizes: Sizes) -> dict[str, Any]:
    return {
        "quick": quick,
        "seed": seed,
        "env_id": ENV_ID,
        "timing": f"best of {sizes.repeats} repeats (compiled loops: {sizes.micro_repeats})",
        "sizes": {
            k: ({str(n): s for n, s in v.items()} if isinstance(v, dict) else v)
            for k, v in vars(sizes).items()
        },
    }


def _target_results(results: dict[str, Any], quick: bool) -> dict[str, Any]:
    """Each of `TARGETS` against ``results``: its value, the bound, met or not, and whether
    it applies (the wall time does not in a quick run)."""
    return {
        t.key: {
            "value": results[t.key],
            "target": f"{t.op} {t.bound:g}",
            "met": None if results[t.key] is None else t.met(results[t.key]),
            "applies": not (t.key == "wall_time_s" and quick),
        }
        for t in TARGETS
    }


def _load_average() -> float | None:
    return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def run_bench(
    quick: bool = False, skip_ppo: bool = False, seed: int = 0, quiet=False, train_config=None
) -> dict:
    """Run every measurement; returns the results (what ``--json`` writes). ``train_config``:
    the training config whose recipe the PPO measurement runs (a name of configs/train/ or a
    path; None: the default)."""
    sizes = QUICK if quick else FULL
    progress = _Progress(quiet)
    load_start = _load_average()
    options = {"progress": progress, "skip_ppo": skip_ppo, "train_config": train_config}
    measured = _measure(sizes, seed, options)
    results: dict[str, Any] = _summary(measured)
    results["details"] = _details(measured)
    results["settings"] = _settings(quick, seed, sizes)
    results["machine"] = measured["machine"]
    results["wall_time_s"] = time.perf_counter() - progress.start
    results["machine"]["load_average_1min"] = {"start": load_start, "end": _load_average()}
    results["targets"] = _target_results(results, quick)
    return results


# ----------------------------------------------------------------------------------------------
# Report
# ----------------------------------------------------------------------------------------------


def _diagnosis(results: dict[str, Any]) -> list[str]:
    """One or two lines per missed target, from the profiles."""
    d, targets = results["details"], results["targets"]
    single = d["single"]["profile_us_per_step"]
    single_us = sum(single.values())
    kernel_us = next(v for k, v in single.items() if k.startswith("compiled kernel"))
    cores = results["machine"]["cpu_count"] or 1
    lines = []

    def missed(key: str) -> bool:
        return targets[key]["applies"] and targets[key]["met"] is False

    if missed("single_over_reference") or missed("vector_256_over_single"):
        python = single_us - kernel_us - single[next(k for k in single if k.startswith("resets"))]
        lines.append(
            f"  - a single-env step is {single_us:.0f} us: the compiled kernel {kernel_us:.0f} us "
            f"({100 * kernel_us / single_us:.0f} %; in it the estimator update "
            f"{results['estimator_update_us']:.0f} us, of which building and folding the 50 rows "
            f"{results['estimator_fold_us']:.0f} us), the Python around it {python:.0f} us "
            f"({100 * python / single_us:.0f} %, mostly building the info dict)."
        )
    if missed("single_over_reference"):
        need = 1e6 / (30 * results["reference_steps_per_s"])
        lines.append(f"  - 30x the reference needs a single step of at most {need:.0f} us.")
    if missed("vector_256_over_single"):
        bound = cores * single_us / kernel_us
        per_env = 1e6 / results["vector_env_steps_per_s"]["256"]
        floor_us = 1e6 / results["compiled_floor_steps_per_s"]
        lines.append(
            f"  - vector/single is at most cores x (single step / kernel) = {cores} x "
            f"{single_us:.0f}/{kernel_us:.0f} = {bound:.1f}: the vector env removes the Python "
            "share, the kernel's cost stays. At N=256 an env-step costs "
            f"{per_env:.0f} us against the 1-thread floor's {floor_us:.0f} us: the threads gave "
            f"a {floor_us / per_env:.2f}x speed-up over one core (the other core is busy, see "
            "the load average)."
        )
    if missed("vector_over_reference"):
        n = str(results["vector_best_n"])
        per_env = 1e6 / results["vector_env_steps_per_s"][n]
        floor_us = 1e6 / results["compiled_floor_steps_per_s"]
        ref_us = 1e6 / results["reference_kernel_steps_per_s"]
        solve = results["estimator_update_us"] - results["estimator_fold_us"]
        lines.append(
            f"  - the env's compiled step costs {floor_us:.1f} us per body on one thread against "
            f"the reference kernel's {ref_us:.1f} us (it also builds, folds and solves the "
            f"estimator every step: the solve alone, an SVD, is {solve:.1f} us); at N={n} an "
            f"env-step costs {per_env:.1f} us on {cores} cores, kernel and autoresets included "
            f"(see the profile): the threads give {floor_us / per_env:.2f}x over one core."
        )
    if missed("vector_env_4096_memory_mib"):
        noise = MEMORY_ENVS * EnvConfig().max_episode_steps * EnvConfig().samples_per_step * 24
        lines.append(
            f"  - the per-episode gyro noise drawn at reset alone is {noise / MIB:.0f} MiB."
        )
    if missed("ppo_env_time_fraction") and d["ppo"] is not None:
        ppo = d["ppo"]
        per_step = 1e6 * ppo["env_time_fraction"] * ppo["wall_s"] / ppo["timesteps"]
        lines.append(
            f"  - PPO's env time is {per_step:.0f} us per env-step ({ppo['n_envs']} envs on "
            f"{ppo['env_threads']} thread(s)); the 1-thread floor is "
            f"{1e6 / results['compiled_floor_steps_per_s']:.0f} us, so the compiled step "
            "itself is most of it (split in the PPO profile above)."
        )
    if missed("wall_time_s"):
        lines.append("  - the whole run took longer than 2 minutes (see the load average).")
    return lines


def _number(value: float | None, unit: str = "") -> str:
    if value is None:
        return "skipped"
    if abs(value) >= 1000:
        text = f"{value:,.0f}"
    elif abs(value) >= 10:
        text = f"{value:.1f}"
    else:
        text = f"{value:.3g}"
    return f"{text} {unit}".rstrip()


def _header(results: dict[str, Any]) -> list[str]:
    """What was run and where: the sizes, the timing, the machine and its load."""
    m, s = results["machine"], results["settings"]
    versions = ", ".join(f"{k} {v}" for k, v in m["versions"].items())
    load = m["load_average_1min"]
    return [
        f"massprops bench ({'quick, reduced sizes' if s['quick'] else 'default sizes'}; "
        f"{s['env_id']}, default config)",
        f"timing: {s['timing']}; random actions sampled before the timed loops",
        f"machine: {m['cpu_model'] or m['processor']}, {m['uname']}, {m['cpu_count']} CPUs, "
        f"numba threading layer {m['numba_threading_layer']} with {m['numba_threads']} threads",
        f"         Python {m['python']}; {versions}",
        f"         1-min load average {load['start']:.2f} at start, {load['end']:.2f} at end "
        "(other work on the machine slows every number)",
        "",
    ]


def _measurement_rows(results: dict[str, Any]) -> list[tuple[str, str]]:
    """(label, value) of every measurement the table shows."""
    r, d = results, results["details"]
    ref = r["reference_vs_core"]
    rows = [("single env steps/s (gym.make + wrappers, resets)", _number(r["single_steps_per_s"]))]
    rows += [
        (f"vector env N={n} env-steps/s (autoresets)", _number(rate))
        for n, rate in r["vector_env_steps_per_s"].items()
    ]
    rows.append(
        (
            "vector env N=16 env-steps/s, serial kernel forced",
            _number(r["vector_env_16_serial_kernel_steps_per_s"]),
        )
    )
    rows += [
        (f"vector env N={n} env-steps/s, OMP_WAIT_POLICY=PASSIVE", _number(rate))
        for n, rate in (r["vector_env_omp_passive_steps_per_s"] or {}).items()
    ]
    ppo_config = (d["ppo"] or {}).get("train_config", "default")
    return [
        *rows,
        (
            f"reference steps/s (RK45 rtol {ref['rtol']:g} atol {ref['atol']:g}, numpy LSE)",
            _number(r["reference_steps_per_s"]),
        ),
        (
            "reference vs core estimate, noise-free triple spin-up",
            f"{ref['triple_spin_up_relative_difference']:.1e} rel",
        ),
        (
            "compiled floor steps/s (the env's compiled step, 1 thread)",
            _number(r["compiled_floor_steps_per_s"]),
        ),
        (
            "reference kernel steps/s (50 samples x 2 RK4 + 6x6 Gram, 1 thread)",
            _number(r["reference_kernel_steps_per_s"]),
        ),
        (
            "estimator update: 50 samples + solve (compiled)",
            _number(r["estimator_update_us"], "us"),
        ),
        (
            "estimator update: 50 samples + solve (Python API, B=1)",
            _number(r["estimator_update_python_us"], "us"),
        ),
        (
            "vector env N=256 env-steps/s, information tracked",
            _number(d["information"]["with_env_steps_per_s"]),
        ),
        (
            f"ML fit iterations (triple spin-up), converged {d['ml']['converged']}",
            str(d["ml"]["iterations"]),
        ),
        (
            f"MAP fit iterations (flight triple spin-up), converged {d['map']['converged']}",
            str(d["map"]["iterations"]),
        ),
        (f"PPO steps/s ({ppo_config} training config, short run)", _number(r["ppo_steps_per_s"])),
    ]


def _target_rows(targets: dict[str, Any]) -> list[tuple[str, str, str]]:
    """(label, value, goal and PASS/MISS) of every target."""
    rows = []
    for t in TARGETS:
        info = targets[t.key]
        if not info["applies"]:
            status = "n/a (quick)"
        elif info["met"] is None:
            status = "skipped"
        else:
            status = "PASS" if info["met"] else "MISS"
        goal = f"{t.op} {t.bound:g} {t.unit}".rstrip()
        rows.append((t.label, _number(info["value"], t.unit), f"{goal:<14}{status}"))
    return rows


def _missed(targets: dict[str, Any]) -> list[str]:
    """The labels of the targets that apply and are missed."""
    return [
        t.label for t in TARGETS if targets[t.key]["applies"] and targets[t.key]["met"] is False
    ]


def _table(results: dict[str, Any]) -> list[str]:
    """The measurements and targets as one table, and the verdict."""
    rows = [(label, value, "") for label, value in _measurement_rows(results)]
    rows += _target_rows(results["targets"])
    width = max(len(row[0]) for row in rows) + 2
    lines = [f"{'measurement':<{width}}{'value':>13}   target"]
    lines += [f"{label:<{width}}{value:>13}   {target}".rstrip() for label, value, target in rows]
    missed = _missed(results["targets"])
    lines.append("")
    lines.append(
        f"MISSED {len(missed)} target(s): {'; '.join(missed)}" if missed else "All targets met."
    )
    return lines


def _section(title: str, parts: dict[str, float], unit: str) -> list[str]:
    """One profile: its total and each part with its share."""
    total = sum(parts.values())
    return [f"  {title}: {total:.1f} {unit}"] + [
        f"    {value:9.2f} {unit}  {100 * value / total:5.1f} %  {name}"
        for name, value in parts.items()
    ]


def _floor_parts(results: dict[str, Any]) -> dict[str, float]:
    """The compiled floor's step split into the parts timed in their own compiled loops."""
    r = results
    floor_us = 1e6 / r["compiled_floor_steps_per_s"]
    fold, update, rk4 = r["estimator_fold_us"], r["estimator_update_us"], r["rk4_interval_us"]
    return {
        "estimator: 50 rows built and folded (block Householder)": fold,
        "estimator: solve (SVD, SDs)": update - fold,
        "dynamics: 50 samples of RK4": rk4,
        "rest (jet select, gyro, reward, observation)": max(floor_us - update - rk4, 0.0),
    }


def _ppo_lines(ppo: dict[str, Any]) -> list[str]:
    """The PPO run's sizes, rate and threads, and where its time went."""
    rollouts = ppo["timesteps"] // (ppo["n_envs"] * ppo["n_steps"])
    line = (
        f"  PPO ({ppo.get('train_config', 'default')} config), one run (not repeated): "
        f"{ppo['timesteps']} steps = {ppo['n_envs']} envs x {ppo['n_steps']} steps x "
        f"{rollouts} rollouts in {ppo['wall_s']:.1f} s ({ppo['steps_per_s']:,.0f} steps/s; "
        f"{ppo.get('n_epochs', '?')} epochs of {ppo.get('batch_size', '?')}-sample "
        f"minibatches); torch threads {ppo['torch_threads']}, env threads "
        f"{ppo['env_threads']}"
    )
    return [line] + [f"    {100 * v:5.1f} %  {k}" for k, v in ppo["profile_share"].items()]


def _profiles(results: dict[str, Any]) -> list[str]:
    """Where the time goes: the single and vector envs' layers, the floor's parts, PPO."""
    d = results["details"]
    lines = ["", "Where the time goes (profiles: one run each with the layers timed, noisier)"]
    lines += _section("single env, per step", d["single"]["profile_us_per_step"], "us")
    for n, v in d["vector"].items():
        if "profile_us_per_env_step" in v:
            lines += _section(f"vector env N={n}, per env-step", v["profile_us_per_env_step"], "us")
    lines += _section(
        "compiled floor, per step (parts timed in their own compiled loops)",
        _floor_parts(results),
        "us",
    )
    if d["ppo"] is not None:
        lines += _ppo_lines(d["ppo"])
    return lines


def format_report(results: dict[str, Any]) -> str:
    """The printed table: measurements, targets, PASS/MISS, the machine and the profiles."""
    lines = _header(results) + _table(results) + _profiles(results)
    if _missed(results["targets"]):
        lines += ["", "Why the missed targets are missed", *_diagnosis(results)]
    lines.append(f"\nwall time {results['wall_time_s']:.1f} s")
    return "\n".join(lines)
