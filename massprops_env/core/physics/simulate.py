"""Run jet timelines on a batch of plants and record what the gyro sees."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from massprops_env.core.physics.dynamics import propagate
from massprops_env.core.physics.gyro import gyro_noise
from massprops_env.core.physics.maneuvers import Maneuver
from massprops_env.core.physics.params import GyroParams, MassProperties
from massprops_env.core.physics.safer import SaferModel, moment_about_com


@dataclass(frozen=True, eq=False)
class Record:
    """A simulated maneuver of B bodies over K gyro sample intervals.

    Attributes:
        t: sample times t_0..t_K, s (K+1,).
        true_rates: body rates at the samples, rad/s (B, K+1, 3).
        measured: gyro samples, rad/s (B, K+1, 3).
        command: index into `COMMAND_NAMES` held over each interval (K,).
        moment_cm: moment about each body's c.m. over each interval, N m (B, K, 3).
        moment_origin: moment about the body origin over each interval, N m (B, K, 3).
        force: net jet force over each interval, N (B, K, 3).
        plants: the B plants.
    """

    t: np.ndarray
    true_rates: np.ndarray
    measured: np.ndarray
    command: np.ndarray
    moment_cm: np.ndarray
    moment_origin: np.ndarray
    force: np.ndarray
    plants: tuple[MassProperties, ...]

    @property
    def dt(self) -> float:
        return float(self.t[1] - self.t[0])


def simulate_maneuver(
    maneuver: Maneuver,
    plants: MassProperties | Sequence[MassProperties],
    rngs: Sequence[np.random.Generator] | None = None,
    model: SaferModel | None = None,
    gyro: GyroParams | None = None,
    n_substeps: int = 1,
) -> Record:
    """Fly ``maneuver`` from rest on every plant and sample the gyro.

    Args:
        plants: one plant or B plants.
        rngs: one generator per plant for the gyro noise; None for noise-free samples.
        model: jets (Table 1 geometry by default).
        gyro: gyro parameters (``model.gyro`` by default); noise-free when ``rngs`` is None.
        n_substeps: RK4 steps per gyro sample.
    """
    model = model or SaferModel()
    gyro = gyro or model.gyro
    plants = (plants,) if isinstance(plants, MassProperties) else tuple(plants)
    if not plants:
        raise ValueError("simulate_maneuver needs at least one plant")
    batch = len(plants)
    if rngs is not None and len(rngs) != batch:
        raise ValueError(f"need one generator per plant: {batch} plants, {len(rngs)} generators")
    dt = gyro.dt
    command = maneuver.command_per_interval(dt)
    k = command.size
    m_origin, force, _ = model.command_vectors()
    com = np.array([p.com for p in plants])
    moment_origin = np.broadcast_to(m_origin[command], (batch, k, 3)).copy()
    force_k = np.broadcast_to(force[command], (batch, k, 3)).copy()
    moment_cm = moment_about_com(moment_origin, force_k, com[:, None, :])
    inertia = np.array([p.inertia for p in plants])
    true = np.zeros((batch, k + 1, 3))
    true[:, 1:] = propagate(np.zeros((batch, 3)), inertia, moment_cm, dt, n_substeps)
    if rngs is None:
        noise = np.zeros_like(true)
    else:
        noise = np.stack([gyro_noise(rng, (k + 1, 3), gyro) for rng in rngs])
    return Record(
        t=np.arange(k + 1) * dt,
        true_rates=true,
        measured=true + noise,
        command=command,
        moment_cm=moment_cm,
        moment_origin=moment_origin,
        force=force_k,
        plants=plants,
    )
