"""The cross-entropy method's generation loop on toy problems whose optimum is known."""

import numpy as np
import pytest

from agents.cem import CemSettings, cem_search, coast_probs, concentrated_probs

STEPS, DIMS, CHOICES = 6, 2, 4


def _target_score(targets):
    """Lower is better: how many (step, dimension) choices miss each problem's target."""

    def score(timelines):
        return (timelines != targets[:, None]).sum(axis=(2, 3)).astype(float), None

    return score


def _search(score, n_problems=2, seed=0, **settings):
    settings = CemSettings(**{"population": 48, "generations": 15, "elite": 6, **settings})
    probs = np.broadcast_to(
        coast_probs(STEPS, DIMS, CHOICES, 0.25), (n_problems, STEPS, DIMS, CHOICES)
    )
    rngs = [np.random.default_rng([seed, p]) for p in range(n_problems)]
    return cem_search(score, probs, settings, rngs)


def test_each_problem_finds_its_own_optimum_and_the_best_score_never_rises():
    rng = np.random.default_rng(5)
    targets = rng.integers(0, CHOICES, (2, STEPS, DIMS))
    result = _search(_target_score(targets))
    assert result.actions.shape == (2, 6, STEPS, DIMS) and result.scores.shape == (2, 6)
    np.testing.assert_array_equal(result.actions[:, 0], targets)
    assert np.all(result.scores[:, 0] == 0.0)
    assert np.all(np.diff(result.history, axis=1) <= 0)  # the elite keeps the best so far
    assert np.all(np.diff(result.scores, axis=1) >= 0)  # best first
    assert result.warm_scores is None


def test_a_problem_does_not_depend_on_the_others_and_a_seed_reproduces_it():
    targets = np.random.default_rng(1).integers(0, CHOICES, (3, STEPS, DIMS))
    together = _search(_target_score(targets), n_problems=3)
    alone = _search(_target_score(targets[:2]), n_problems=2)
    np.testing.assert_array_equal(together.actions[:2], alone.actions)
    np.testing.assert_array_equal(together.history[:2], alone.history)
    again = _search(_target_score(targets), n_problems=3)
    np.testing.assert_array_equal(together.actions, again.actions)


def test_warm_timelines_are_scored_and_the_result_is_no_worse_than_them():
    targets = np.zeros((1, STEPS, DIMS), dtype=np.int64)
    score = _target_score(targets)
    warm = np.full((1, 2, STEPS, DIMS), 3)
    warm[0, 1] = targets[0]  # the optimum itself
    settings = CemSettings(population=4, generations=1, elite=2)
    probs = coast_probs(STEPS, DIMS, CHOICES, 0.0)[None]  # never samples the coast
    result = cem_search(score, probs, settings, [np.random.default_rng(0)], warm=warm)
    np.testing.assert_array_equal(result.warm_scores, [[STEPS * DIMS, 0.0]])
    assert result.scores[0, 0] == 0.0
    np.testing.assert_array_equal(result.actions[0, 0], targets[0])


def test_commands_the_shield_coasted_become_coasts_before_the_ranking():
    def score(timelines):
        coasted = np.zeros(timelines.shape[:3], dtype=bool)
        coasted[..., 0] = True  # the shield flew step 0 as a coast in every episode
        return np.zeros(timelines.shape[:2]), coasted

    result = _search(score, generations=2)
    assert np.all(result.actions[:, :, 0] == 0)


def test_on_generation_sees_every_generations_elite():
    seen = []
    settings = CemSettings(population=8, generations=3, elite=2)
    probs = coast_probs(STEPS, DIMS, CHOICES, 0.5)[None]
    result = cem_search(
        _target_score(np.ones((1, STEPS, DIMS), dtype=np.int64)),
        probs,
        settings,
        [np.random.default_rng(0)],
        on_generation=lambda g, scores: seen.append((g, scores[:, 0].copy())),
    )
    assert [g for g, _ in seen] == [0, 1, 2]
    np.testing.assert_array_equal([s[0] for _, s in seen], result.history[0])


def test_the_start_distributions_are_distributions():
    probs = coast_probs(5, 6, 3, 0.8)
    np.testing.assert_allclose(probs.sum(axis=-1), 1.0)
    assert np.all(probs[..., 0] == 0.8) and np.all(probs[..., 1:] == pytest.approx(0.1))
    timelines = np.array([[[2], [0]]])
    concentrated = concentrated_probs(timelines, 13, 0.76)
    assert concentrated.shape == (1, 2, 1, 13)
    np.testing.assert_allclose(concentrated.sum(axis=-1), 1.0)
    assert concentrated[0, 0, 0, 2] == 0.76 and concentrated[0, 1, 0, 0] == 0.76
    assert concentrated[0, 0, 0, 0] == pytest.approx(0.02)


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"population": 0}, "population=0: must be a positive integer"),
        ({"generations": True}, "generations=True: must be a positive integer"),
        ({"elite": 80}, "elite=80 must not exceed population=64"),
        ({"smoothing": 0.0}, r"smoothing=0.0: must lie in \(0, 1\]"),
        ({"min_prob": 1.0}, r"min_prob=1.0: must lie in \[0, 1\)"),
    ],
)
def test_bad_settings_are_named(kwargs, message):
    with pytest.raises(ValueError, match=message):
        CemSettings(**kwargs)


def test_bad_searches_are_refused_before_any_generation():
    probs = coast_probs(STEPS, DIMS, CHOICES, 0.25)[None]
    score = _target_score(np.zeros((1, STEPS, DIMS), dtype=np.int64))
    with pytest.raises(ValueError, match="one generator per problem"):
        cem_search(score, probs, CemSettings(), [])
    with pytest.raises(ValueError, match=r"min_prob=0.3: must lie in \[0, 0.25\)"):
        cem_search(score, probs, CemSettings(min_prob=0.3), [np.random.default_rng(0)])
    with pytest.raises(ValueError, match="warm timelines must have shape"):
        cem_search(
            score, probs, CemSettings(), [np.random.default_rng(0)], warm=np.zeros((1, 2, 3, 4))
        )
    with pytest.raises(ValueError, match=r"score returned shape \(1,\)"):
        cem_search(lambda t: (np.zeros(1), None), probs, CemSettings(), [np.random.default_rng(0)])
