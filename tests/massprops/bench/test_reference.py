"""The plain reference step against the core."""

import numpy as np
import pytest

from massprops.bench import reference
from massprops_env.core.estimation.metrics import relative_error
from massprops_env.core.physics.maneuvers import MANEUVERS
from massprops_env.core.physics.params import inertia_to_theta
from massprops_env.core.physics.safer import TABLE2_INERTIA

TABLE2_THETA = inertia_to_theta(TABLE2_INERTIA)


def test_reference_agrees_with_the_core_on_a_noise_free_triple_spin_up():
    """Apples to apples: at the tolerances the bench uses, the plain reference's estimate,
    observations and return equal the core's, and both recover Table 2's inertia."""
    run = reference.triple_spin_up_estimates()
    assert len(run["core_rewards"]) == len(MANEUVERS["triple"].command_per_interval(1.0))
    diff = np.linalg.norm(run["reference"] - run["core"]) / np.linalg.norm(run["core"])
    assert diff < 1e-6
    np.testing.assert_allclose(run["true"], TABLE2_THETA)
    for name in ("core", "reference"):
        assert relative_error(run[name], TABLE2_THETA) < 1e-3  # percent
    np.testing.assert_allclose(run["reference_obs"], run["core_obs"], atol=1e-6)
    assert run["reference_rewards"].sum() == pytest.approx(run["core_rewards"].sum(), abs=1e-4)


def test_the_reference_kernel_does_the_work_it_names():
    """50 samples x 2 RK4 substeps and the chi(w) Gram per step, restarting at rest every 60
    steps: its checksum equals the same work done by the core's batch propagator and numpy."""
    from massprops_env.core.physics.dynamics import propagate
    from massprops_env.core.physics.safer import TABLE2_INERTIA

    inertia = TABLE2_INERTIA.copy()
    moments = np.array([[2.9254, 0.0, 0.0], [0.0, 3.0448, 0.1], [-0.5, 0.2, 2.2458]])
    steps, samples = 65, 4
    checksum = reference.reference_kernel(steps, samples, inertia, np.linalg.inv(inertia), moments)
    gram = np.zeros((6, 6))
    for first in range(0, steps, 60):
        held = [moments[i % 3] for i in range(first, min(first + 60, steps))]
        per_sample = np.repeat(np.array(held), samples, axis=0)[None]
        w = propagate(np.zeros((1, 3)), inertia[None], per_sample, 0.02, n_substeps=2)[0]
        x, y, z = w[:, 0], w[:, 1], w[:, 2]
        chi = np.stack([x * x / 2, y * y / 2, z * z / 2, x * y, x * z, y * z], axis=1)
        gram += chi.T @ chi
    assert checksum == pytest.approx(gram[0, 0] + gram[5, 5], rel=1e-12)
    assert checksum > 0
