"""What every part of the bench shares: the work sizes, the timing helpers, the machine.

Throughputs are the best of several repeats (the best repeat is the one least disturbed by
other work on the machine).
"""

from __future__ import annotations

import importlib.metadata
import os
import platform
import sys
import time
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any

import numba

from massprops_env.config import INERTIA_ENV_ID

ENV_ID = INERTIA_ENV_ID
"""Every measurement runs this env with its default config."""
MIB = 2.0**20


@dataclass(frozen=True)
class Sizes:
    """How much work each measurement does (steps are decision intervals)."""

    repeats: int
    single_steps: int
    vector_steps: dict[int, int]
    reference_steps: int
    floor_steps: int
    estimator_intervals: int
    python_estimator_intervals: int
    memory_steps: int
    profile_single_steps: int
    profile_vector_steps: int
    ppo_rollouts: int
    ppo_n_steps: int | None = None
    """None: the training config's; otherwise n_steps (and batch_size capped to a rollout)."""
    micro_repeats: int = 5
    """Repeats of the cheap compiled loops (floor, estimator)."""


FULL = Sizes(
    repeats=3,
    single_steps=3000,
    vector_steps={1: 600, 16: 120, 256: 60, 1024: 60},
    reference_steps=120,
    floor_steps=6000,
    estimator_intervals=6000,
    python_estimator_intervals=600,
    memory_steps=61,  # one whole episode, so the autoreset's allocations are in the peak
    profile_single_steps=2000,
    profile_vector_steps=60,
    ppo_rollouts=4,
)
QUICK = Sizes(
    repeats=1,
    single_steps=200,
    vector_steps={1: 60, 16: 10, 256: 4, 1024: 2},
    reference_steps=10,
    floor_steps=600,
    estimator_intervals=3000,
    python_estimator_intervals=60,
    memory_steps=2,
    profile_single_steps=100,
    profile_vector_steps=3,
    ppo_rollouts=1,
    ppo_n_steps=32,
    micro_repeats=2,
)


def best_rate(run: Callable[[], tuple[float, float]], repeats: int) -> tuple[float, list[float]]:
    """Best of ``repeats`` calls of ``run() -> (units of work, seconds)``, and every rate."""
    rates = []
    for _ in range(repeats):
        work, seconds = run()
        rates.append(work / seconds)
    return max(rates), rates


@contextmanager
def timing(obj: Any, name: str, totals: dict[str, float], key: str):
    """Add the time spent in ``obj.name(...)`` calls to ``totals[key]`` while in the block.

    ``obj`` is an instance (its attribute shadows the class's method) or a module (its
    global is replaced; callers that look it up at call time see the timed one).
    """
    original = getattr(obj, name)
    own = name in vars(obj)
    totals.setdefault(key, 0.0)

    def timed(*args, **kwargs):
        start = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            totals[key] += time.perf_counter() - start

    setattr(obj, name, timed)
    try:
        yield
    finally:
        if own:
            setattr(obj, name, original)
        else:
            delattr(obj, name)


def rss_bytes() -> int:
    """Resident set size of this process now, bytes (Linux /proc; peak RSS elsewhere)."""
    try:
        with open("/proc/self/statm") as f:
            return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except OSError:
        import resource

        scale = 1 if sys.platform == "darwin" else 1024
        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * scale


def version(name: str) -> str:
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return "not installed"


def machine_info() -> dict[str, Any]:
    """Where the numbers come from (call after a parallel kernel ran: the threading layer)."""
    uname = platform.uname()
    model = ""
    try:
        with open("/proc/cpuinfo") as f:
            model = next((line.split(":", 1)[1].strip() for line in f if "model name" in line), "")
    except OSError:
        pass
    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = "not initialized"
    return {
        "processor": platform.processor() or uname.machine,
        "cpu_model": model,
        "uname": f"{uname.system} {uname.release} {uname.machine}",
        "cpu_count": os.cpu_count(),
        "numba_threading_layer": layer,
        "numba_threads": numba.get_num_threads(),
        "python": platform.python_version(),
        "versions": {
            name: version(name)
            for name in ("numpy", "numba", "scipy", "gymnasium", "stable-baselines3", "torch")
        },
    }
