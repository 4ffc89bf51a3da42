"""The per-layer timer wraps and restores."""

import numpy as np

from massprops.bench.timing import timing
from massprops_env.config import EnvConfig
from massprops_env.core.engine import kernel
from massprops_env.core.engine.batch import EpisodeBatch


def test_timing_restores_what_it_wraps():
    engine = EpisodeBatch(EnvConfig().episode_params(), 1)
    totals: dict[str, float] = {}
    step_serial = kernel.step_serial
    with (
        timing(engine, "reset", totals, "reset"),
        timing(kernel, "step_serial", totals, "kernel"),
    ):
        engine.reset([0], [np.random.default_rng(0)])
        engine.step(np.array([1]))
    assert totals["reset"] > 0 and totals["kernel"] > 0
    assert "reset" not in vars(engine) and kernel.step_serial is step_serial
