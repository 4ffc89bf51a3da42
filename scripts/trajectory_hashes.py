"""Hashes of env trajectories: obs, rewards, ends, the scalar infos and the recordings of
every env variant, for checking that a change to the core leaves the numbers bit for bit.

    python scripts/trajectory_hashes.py > before.txt   # on the old code
    python scripts/trajectory_hashes.py > after.txt    # on the new code
    diff before.txt after.txt

Only the public API is used (``gym.make``, ``gym.make_vec``), so the script runs on any
version of the project. Numbers are the host CPU's (numba compiles for it).
"""

from __future__ import annotations

import hashlib
import sys

import gymnasium as gym
import numpy as np

import massprops_env  # noqa: F401  (registers the ids)

VARIANTS = {
    "inertia": ("MassProps/SaferInertia-v0", {}),
    "full": ("MassProps/SaferMassProps-v0", {}),
    "nominal": ("MassProps/SaferInertia-v0", {"plant": "nominal"}),
    "bias_compensated": ("MassProps/SaferInertia-v0", {"estimator": "bias_compensated"}),
    "full_bias_compensated": ("MassProps/SaferMassProps-v0", {"estimator": "bias_compensated"}),
    "multidiscrete": ("MassProps/SaferInertia-v0", {"action_mode": "multidiscrete"}),
    "observe_estimator": ("MassProps/SaferInertia-v0", {"observe_estimator": True}),
    "substeps": ("MassProps/SaferInertia-v0", {"n_substeps": 2}),
    "information": ("MassProps/SaferInertia-v0", {"reward_mode": "information"}),
    "full_information": ("MassProps/SaferMassProps-v0", {"track_information": True}),
    "recorded": ("MassProps/SaferInertia-v0", {"record_episode": True}),
    "flight": (
        "MassProps/SaferInertia-v0",
        {
            "record_episode": True,
            "thrust_error": 0.03,
            "jet_misalignment_deg": 1.0,
            "gyro_bias_range_deg_s": 0.05,
            "gyro_scale_error": 0.005,
            "gyro_misalignment_deg": 0.1,
            "gyro_quantization_deg_s": 0.01,
            "gravity_gradient_torque_nm": 7.6e-5,
            "aero_torque_nm": 7e-4,
            "solar_torque_nm": 5e-6,
        },
    ),
    "posterior": ("MassProps/SaferInertia-v0", {"reward_mode": "posterior", "priors": "flight"}),
    "full_posterior": (
        "MassProps/SaferMassProps-v0",
        {"reward_mode": "posterior", "priors": "flight", "thrust_error": 0.03},
    ),
    "full_flight_information": (
        "MassProps/SaferMassProps-v0",
        {
            "record_episode": True,
            "track_information": True,
            "thrust_error": 0.03,
            "gyro_scale_error": 0.005,
            "aero_torque_nm": 7e-4,
        },
    ),
}
INFO_KEYS = (
    "eps_I",
    "eps_R",
    "cond",
    "crlb_I",
    "crlb_R",
    "posterior_I",
    "posterior_shape",
    "posterior_R",
    "posterior_Iinv_m",
    "estimate",
    "estimate_sd",
    "jet_seconds_used",
    "peak_rate_deg_s",
    "action_mask",
)
RECORDING_FIELDS = (
    "measured",
    "moment_origin",
    "force",
    "inertia",
    "com",
    "true_moment_origin",
    "true_force",
)


def _feed(h, value) -> None:
    if value is None:
        h.update(b"none")
        return
    h.update(np.ascontiguousarray(np.asarray(value)).tobytes())


def _recording(h, recording) -> None:
    for name in RECORDING_FIELDS:
        _feed(h, getattr(recording, name, None))


def single(env_id, kwargs, steps=150, seed=3) -> str:
    env = gym.make(env_id, **kwargs)
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    _feed(h, obs)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        for value in (obs, reward, terminated, truncated):
            _feed(h, value)
        for key in INFO_KEYS:
            if key in info:
                _feed(h, info[key])
        if "recording" in info:
            _recording(h, info["recording"])
        if terminated or truncated:
            obs, info = env.reset()
            _feed(h, obs)
    return h.hexdigest()[:16]


def vector(env_id, kwargs, mode, n=20, steps=130, seed=11) -> str:
    env = gym.make_vec(
        env_id,
        num_envs=n,
        vectorization_mode="vector_entry_point",
        autoreset_mode=mode,
        **kwargs,
    )
    h = hashlib.sha256()
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    _feed(h, obs)
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        for value in (obs, reward, terminated, truncated):
            _feed(h, value)
        for source in (info, info.get("final_info", {})):
            for key in INFO_KEYS:
                if key in source:
                    _feed(h, source[key])
            for recording in source.get("recording", ()):
                if recording is not None:
                    _recording(h, recording)
    return h.hexdigest()[:16]


def main() -> int:
    for name, (env_id, kwargs) in VARIANTS.items():
        parts = [single(env_id, kwargs)]
        parts += [vector(env_id, kwargs, mode) for mode in ("SameStep", "NextStep")]
        print(f"{name:24s} single {parts[0]}  same-step {parts[1]}  next-step {parts[2]}")
        sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
