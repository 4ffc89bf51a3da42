"""The sums over gyro samples that the calibrated model's information is assembled from."""

import numpy as np

from massprops_env.core.information.sums import add_gram, add_rates, new_sums


def test_add_gram_adds_the_gram_of_the_first_columns():
    block = np.random.default_rng(0).normal(size=(5, 12))
    info = np.eye(5)
    add_gram(block, 9, info)
    np.testing.assert_allclose(info, np.eye(5) + block[:, :9] @ block[:, :9].T, rtol=1e-12)


def test_add_rates_adds_one_samples_output_side_terms():
    rng = np.random.default_rng(1)
    sums = new_sums(4)
    samples = [(rng.normal(size=(3, 4)), rng.normal(size=3)) for _ in range(3)]
    for gs, w in samples:
        add_rates(sums, gs, w)
    assert sums.count[0] == 3.0 and np.all(sums.gram == 0.0)
    np.testing.assert_allclose(sums.sens_sum, sum(gs for gs, _ in samples), rtol=1e-12)
    np.testing.assert_allclose(sums.rate_sum, sum(w for _, w in samples), rtol=1e-12)
    np.testing.assert_allclose(sums.rate_gram, sum(np.outer(w, w) for _, w in samples))
    # rate_cross[3 r + c, i] = sum_k w_k[c] gs_k[r, i]
    expected = sum(np.einsum("c,ri->rci", w, gs).reshape(9, 4) for gs, w in samples)
    np.testing.assert_allclose(sums.rate_cross, expected, rtol=1e-12)
