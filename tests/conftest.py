"""The test tiers. ``python -m pytest`` runs everything, slow tests included (what CI runs);
``-m "not slow"`` leaves out trainings, sweeps and the wheel; ``-m smoke`` is the quick loop
(.ci/run runs it first): the physics, the estimators, the configs, the env's API and its
adapters, and the command line, the modules listed below, minus their slow tests. Fixtures that
several modules share are here; plain helpers are in tests/helpers.py."""

from __future__ import annotations

from pathlib import Path

import pytest

SMOKE_MODULES = frozenset(
    {
        "core/physics/test_dynamics.py",
        "core/engine/test_batch.py",
        "core/engine/test_params.py",
        "core/estimation/test_lse.py",
        "core/physics/test_gyro.py",
        "core/information/test_data.py",
        "core/information/test_fisher.py",
        "core/information/test_linalg.py",
        "core/information/test_passes.py",
        "core/information/test_posterior.py",
        "core/information/test_sums.py",
        "core/physics/test_jet_select.py",
        "core/physics/test_maneuvers.py",
        "core/estimation/test_ml.py",
        "core/physics/test_params.py",
        "core/world/test_plants.py",
        "core/physics/test_safer.py",
        "core/physics/test_simulate.py",
        "agents/test_config.py",
        "massprops/commands/test_bench.py",
        "massprops/test_cli.py",
        "test_config.py",
        "test_env.py",
        "test_policies.py",
        "test_readme.py",
        "test_sb3.py",
        "test_signatures.py",
        "test_wrappers.py",
    }
)

TESTS = Path(__file__).resolve().parent


@pytest.fixture
def one_torch_thread():
    """One torch thread, as the evaluation's workers use: tiny matrices on a shared machine
    only lose time to a second one."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def tiny_plan():
    """An open-loop plan for the inertia env from `TINY_OPENLOOP` settings (seed 3)."""
    from agents.openloop import optimize_openloop
    from massprops_env.config import INERTIA_ENV_ID
    from tests.helpers import TINY_OPENLOOP

    return optimize_openloop(INERTIA_ENV_ID, {}, seed=3, **TINY_OPENLOOP)


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        module = item.path.resolve().relative_to(TESTS).as_posix()
        if module in SMOKE_MODULES and item.get_closest_marker("slow") is None:
            item.add_marker(pytest.mark.smoke)
