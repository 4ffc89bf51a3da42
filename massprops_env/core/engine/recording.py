"""Recorded episodes: `EpisodeRecording`, one episode's gyro samples, jet commands and true
plant (what any estimator can be run on afterwards), and `stack_recordings`, which turns
recordings of one length into a batch of `bounds.GyroData`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from massprops_env.core.information.data import GyroData
from massprops_env.core.physics.params import inertia_to_theta
from massprops_env.core.world.errors import EpisodeErrors


@dataclass(frozen=True, eq=False)
class EpisodeRecording:
    """One episode's gyro samples and jet commands, and its true plant: what any estimator
    can be run on afterwards (`stack_recordings` turns a list into `GyroData`).

    Attributes:
        measured: gyro samples at t_0..t_K, rad/s (K+1, 3).
        moment_origin: the fired jets' moment about the body origin over each sample
            interval, N m (K, 3).
        force: their net force over each interval, N (K, 3).
        inertia: the true inertia matrix, kg m^2 (3, 3).
        com: the true c.m., m (3,) (known to the estimator in the inertia env).
        dt: gyro sample interval, s.
        noise_sd: gyro noise SD, rad/s.
        n_substeps: RK4 steps per sample of the simulation.
        estimate_com: the env estimated the c.m.
        true_moment_origin, true_force: what the true jets did over each interval (K, 3)
            (the same as the nominal ``moment_origin`` and ``force`` without jet errors).
        errors: the episode's true-plant errors (`errors.EpisodeErrors`), None without any.
    """

    measured: np.ndarray
    moment_origin: np.ndarray
    force: np.ndarray
    inertia: np.ndarray
    com: np.ndarray
    dt: float
    noise_sd: float
    n_substeps: int
    estimate_com: bool
    true_moment_origin: np.ndarray | None = None
    true_force: np.ndarray | None = None
    errors: EpisodeErrors | None = None

    @property
    def true_theta(self) -> np.ndarray:
        """[I11 I22 I33 I12 I13 I23 Rx Ry Rz]."""
        return np.concatenate([inertia_to_theta(self.inertia), self.com])


def stack_recordings(recordings: Sequence[EpisodeRecording]) -> GyroData:
    """Recordings of equal length as one batch of `GyroData` (the true c.m. as the known one).

    Raises ValueError for an empty list or recordings of different lengths or settings.
    """
    if not recordings:
        raise ValueError("no recordings to stack")
    first = recordings[0]
    for r in recordings:
        if r.measured.shape != first.measured.shape:
            raise ValueError(
                f"recordings differ in length ({r.measured.shape[0]} and "
                f"{first.measured.shape[0]} samples); stack episodes of one length"
            )
        if (r.dt, r.noise_sd, r.n_substeps) != (first.dt, first.noise_sd, first.n_substeps):
            raise ValueError("recordings differ in gyro rate, noise or substeps")
    return GyroData(
        measured=np.stack([r.measured for r in recordings]),
        moment_origin=np.stack([r.moment_origin for r in recordings]),
        force=np.stack([r.force for r in recordings]),
        com=np.stack([r.com for r in recordings]),
        dt=first.dt,
        noise_sd=first.noise_sd,
        n_substeps=first.n_substeps,
    )
