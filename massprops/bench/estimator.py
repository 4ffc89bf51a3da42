"""The estimator's cost per decision interval: one interval's gyro samples folded and the
estimate solved, for one body, in compiled loops and through the Python API; the interval's
RK4 beside it."""

from __future__ import annotations

import time
from typing import Any, NamedTuple

import numpy as np
from numba import njit

from massprops.bench.timing import Sizes, best_rate
from massprops_env.config import EnvConfig
from massprops_env.core.estimation.lse import (
    EstimatorBatch,
    EstimatorSpec,
    RowData,
    empty_state,
    row_layout,
    row_settings,
    solve_settings,
    update_body,
)
from massprops_env.core.estimation.sqrt_information import BodySolution, Solution, solve_body
from massprops_env.core.physics.dynamics import rk4_sample
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.simulate import simulate_maneuver


class EstimatorSettings(NamedTuple):
    """The estimator's settings the loop runs: `RowSettings` ``rows``, `RowLayout`
    ``layout``, `SolveSettings` ``solving`` and the reduction ``t_red`` (p+1, P+1)."""

    rows: Any
    layout: Any
    solving: Any
    t_red: np.ndarray


@njit(cache=True)
def _estimator_loop(data, start, intervals, solve, settings, state, solution):
    """``intervals`` estimator updates of body 0: each folds one interval's K samples and (if
    ``solve``) solves.

    ``data`` (`RowData` with the I intervals of an episode on its leading axis) holds the
    gyro samples of an episode that starts at rates ``start``, with every interval's moment
    and force; the state (`EstimatorState` of one body) restarts with every episode.
    ``settings`` are the `EstimatorSettings`. Returns the sum of cond(Phi) (or of R[0, 0]),
    so no work is optimized away.
    """
    rows, layout, solving, t_red = settings
    n_intervals = data.measured.shape[0]
    history = np.empty((1, 0, state.r_aug.shape[1], state.r_aug.shape[2]))
    total = 0.0
    for r in range(intervals):
        i = r % n_intervals
        if i == 0:
            state.w_prev[0, :] = start
            state.lin[0, :] = 0.0
            state.g_prev[0, :, :] = 0.0
            state.q[0, :, :] = 0.0
            state.r_aug[0, :, :] = 0.0
            state.n_rows[0] = 0
        one = RowData(
            data.measured[i : i + 1],
            data.moment[i : i + 1],
            data.force[i : i + 1],
            data.in_window[i : i + 1],
        )
        update_body(one, rows, layout, state, 0, history)
        if solve:
            out = BodySolution(
                solution.theta[0], solution.sd[0], solution.sv[0], solution.status[0]
            )
            total += solve_body(state.r_aug[0], state.n_rows[0], state.corr[0], t_red, solving, out)
        else:
            total += state.r_aug[0, 0, 0]
    return total


def _estimator_args(measured, start, moment, intervals: int, solve: bool, dt: float) -> tuple:
    """`_estimator_loop`'s arguments with a fresh inertia-only, plain-LSE state."""
    spec = EstimatorSpec()
    p = len(spec.free_idx)
    k = measured.shape[1]
    moments = np.ascontiguousarray(np.repeat(moment[:, None, :], k, axis=1))
    data = RowData(measured, moments, np.zeros_like(moments), np.ones(measured.shape[:2], bool))
    solution = Solution(
        np.zeros((1, p)), np.zeros((1, p)), np.zeros((1, p)), np.zeros(1), np.zeros((1, 2))
    )
    settings = EstimatorSettings(
        row_settings(spec, dt), row_layout(spec), solve_settings(spec), np.eye(p + 1, 7)
    )
    return data, start, intervals, solve, settings, empty_state(spec, 1), solution


@njit(cache=True)
def _rk4_loop(intervals, moment, inertia, inertia_inv, dt, n_substeps, samples):
    """The dynamics part of ``intervals`` steps: ``samples`` RK4 samples each (rates restart
    from rest with every episode of ``moment`` (I, 3)). Returns a checksum."""
    w, out = np.zeros(3), np.zeros(3)
    total = 0.0
    for r in range(intervals):
        i = r % moment.shape[0]
        if i == 0:
            w[:] = 0.0
        for _ in range(samples):
            rk4_sample(w, inertia, inertia_inv, moment[i], dt, n_substeps, out)
            w[0], w[1], w[2] = out[0], out[1], out[2]
        total += w[0]
    return total


def _triple_record(seed: int | None, config: EnvConfig):
    """A triple spin-up on the nominal plant (noise-free if ``seed`` is None) as
    (measured (I, K, 3), start (3,), moment about the c.m. (I, 3)): what the estimator
    measurements fold."""
    model = config.episode_params().model
    rngs = None if seed is None else [np.random.default_rng(seed)]
    record = simulate_maneuver(MANEUVERS["triple"], model.nominal, rngs, model)
    k = config.samples_per_step
    measured = record.measured[0, 1:].reshape(-1, k, 3)
    moment = record.moment_cm[0].reshape(-1, k, 3)[:, 0].copy()
    return np.ascontiguousarray(measured), record.measured[0, 0].copy(), moment


def bench_estimator(sizes: Sizes, seed: int) -> dict[str, Any]:
    """µs per estimator update (one interval's samples folded + solve, one body), compiled
    and through the Python API; also the fold alone and the interval's RK4, compiled."""
    config = EnvConfig()
    measured, start, moment = _triple_record(seed, config)
    model = config.episode_params().model
    dt = model.gyro.dt

    def compiled(intervals: int, solve: bool):
        args = _estimator_args(measured, start, moment, intervals, solve, dt)
        begin = time.perf_counter()
        _estimator_loop(*args)
        return intervals, time.perf_counter() - begin

    def dynamics(intervals: int):
        nominal = model.nominal.inertia
        args = (intervals, moment, nominal, np.linalg.inv(nominal), dt, config.n_substeps)
        begin = time.perf_counter()
        _rk4_loop(*args, config.samples_per_step)
        return intervals, time.perf_counter() - begin

    compiled(2, True)  # compile / load the caches
    compiled(2, False)
    dynamics(2)
    n, repeats = sizes.estimator_intervals, sizes.micro_repeats
    best, rates = best_rate(lambda: compiled(n, True), repeats)
    fold, _ = best_rate(lambda: compiled(n, False), repeats)
    rk4, _ = best_rate(lambda: dynamics(n), repeats)

    def python_api():
        n = sizes.python_estimator_intervals
        k = measured.shape[1]
        moments = np.repeat(moment[:, None, :], k, axis=1)
        estimator = EstimatorBatch(EstimatorSpec(), 1, dt, start[None])
        begin = time.perf_counter()
        for r in range(n):
            i = r % measured.shape[0]
            if i == 0:
                estimator.reset(np.ones(1, dtype=bool), start[None])
            estimator.update(measured[None, i], moments[None, i])
            estimator.solve()
        return n, time.perf_counter() - begin

    python_api()  # warm-up: the first calls load the compiled kernels from numba's cache
    python_best, python_rates = best_rate(python_api, sizes.repeats)
    return {
        "update_us": 1e6 / best,
        "repeats_us": [1e6 / r for r in rates],
        "fold_us": 1e6 / fold,
        "rk4_interval_us": 1e6 / rk4,
        "python_update_us": 1e6 / python_best,
        "python_repeats_us": [1e6 / r for r in python_rates],
    }


def _timed_fit(fit, repeats: int) -> dict[str, Any]:
    """The best of ``repeats`` timed calls of ``fit()`` (after one that compiles or loads the
    caches), ms, with the last fit's iterations and whether every fit converged."""
    first = fit()
    times = []
    for _ in range(repeats):
        begin = time.perf_counter()
        result = fit()
        times.append(1e3 * (time.perf_counter() - begin))
    return {
        "fit_ms": min(times),
        "repeats_ms": times,
        "iterations": int(result.iterations[0]),
        "converged": bool(result.converged[0] and first.converged[0]),
    }


def bench_ml(sizes: Sizes, seed: int) -> dict[str, Any]:
    """ms per maximum-likelihood fit of one 60 s triple spin-up (noise seed ``seed``, the
    nominal plant): `core.ml.estimate` whole, its LSE starts included, one body (serial)."""
    from massprops_env.core.estimation.ml import estimate
    from massprops_env.core.information.data import GyroData, OutputErrorModel

    model = EnvConfig().episode_params().model
    record = simulate_maneuver(
        MANEUVERS["triple"], model.nominal, [np.random.default_rng(seed)], model
    )
    data = GyroData.from_record(record, model.gyro.noise_sd)
    fit_model = OutputErrorModel()
    return _timed_fit(lambda: estimate(fit_model, data), sizes.micro_repeats)


def bench_map(sizes: Sizes, seed: int) -> dict[str, Any]:
    """ms per MAP fit of one 60 s triple spin-up flown in the flight world on the nominal plant
    (errors and noise from seed ``seed``): `core.map.estimate` whole under the world's priors,
    its ``ml_bias`` start and the whiteness test included, one body (serial)."""
    from agents.evaluate import make_policy
    from agents.rollout import rollout
    from massprops_env.config import INERTIA_ENV_ID, error_preset
    from massprops_env.core.engine.recording import stack_recordings
    from massprops_env.core.estimation import map as map_estimator
    from massprops_env.core.information.data import GyroData
    from massprops_env.core.world.calibration import JetFiring, Priors
    from massprops_env.vector_env import SaferVectorEnv

    kwargs = {**error_preset("flight"), "plant": "nominal", "record_episode": True}
    env = SaferVectorEnv(num_envs=1, autoreset_mode="SameStep", **kwargs)
    recorded = stack_recordings(
        rollout(make_policy("triple", INERTIA_ENV_ID, kwargs), env, seed=seed).recordings
    )
    jets = JetFiring.from_commands(
        env.config.episode_params().model, recorded.moment_origin, recorded.force
    )
    data = GyroData(
        recorded.measured,
        recorded.moment_origin,
        recorded.force,
        recorded.com,
        recorded.dt,
        recorded.noise_sd,
        recorded.n_substeps,
        jets,
    )
    priors = Priors.from_sources(env.config.error_sources())
    return _timed_fit(lambda: map_estimator.estimate(data, priors), sizes.micro_repeats)
