"""The test tiers. ``python -m pytest`` runs everything, slow tests included (what CI runs);
``-m "not slow"`` leaves out trainings, sweeps and the wheel; ``-m smoke`` is the quick loop
(under two minutes with warm numba caches): the physics, the estimators, the configs, the env's
API and the command line, the modules listed below, minus their slow tests."""

from __future__ import annotations

from pathlib import Path

import pytest

SMOKE_MODULES = frozenset(
    {
        "core/physics/test_dynamics.py",
        "core/engine/test_episodes.py",
        "core/estimation/test_lse.py",
        "core/physics/test_gyro.py",
        "core/information/test_bounds.py",
        "core/physics/test_jet_select.py",
        "core/physics/test_maneuvers.py",
        "core/estimation/test_ml.py",
        "core/physics/test_params.py",
        "core/world/test_plants.py",
        "core/physics/test_safer.py",
        "massprops/test_cli.py",
        "test_config.py",
        "test_env.py",
        "test_readme.py",
        "test_signatures.py",
        "test_wrappers.py",
    }
)

TESTS = Path(__file__).resolve().parent


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        module = item.path.resolve().relative_to(TESTS).as_posix()
        if module in SMOKE_MODULES and item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.smoke)
