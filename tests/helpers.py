"""Helpers that several test modules share (fixtures built on them: tests/conftest.py)."""

from __future__ import annotations

from typing import Any

from massprops_env.config import INERTIA_ENV_ID

HELD_OUT = 100_000
"""First seed of the evaluation's held-out plants."""

TINY_OPENLOOP: dict[str, Any] = {"n_plants": 4, "population": 16, "generations": 4, "elite": 4}
"""`agents.openloop.optimize_openloop` settings small enough for a test."""


def evaluation_env(env_id: str = INERTIA_ENV_ID, n: int = 1, **overrides: Any):
    """A SAME_STEP `SaferVectorEnv` of ``n`` envs of ``env_id`` with ``overrides`` over its
    registered kwargs, as the evaluation builds them."""
    from agents.openloop import resolve_env_kwargs
    from massprops_env.vector_env import SaferVectorEnv

    return SaferVectorEnv(
        num_envs=n, autoreset_mode="SameStep", **resolve_env_kwargs(env_id, overrides)
    )
