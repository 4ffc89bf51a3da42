"""A sweep's Ray Tune trial events as progress(done, total, label) (importing the module
imports Ray, which the test extra installs)."""

from types import SimpleNamespace

import pytest

from agents.tune_progress import PROGRESS, TrialProgress, trial_label


def _trial(trial_id, point, seed, status="RUNNING"):
    config = {"trial": {"point": point, "train": {"seed": seed}}}
    return SimpleNamespace(trial_id=trial_id, status=status, config=config)


@pytest.fixture
def reports():
    """What the running sweep's progress callback is told (restored afterwards)."""
    seen = []
    saved = PROGRESS[0]
    PROGRESS[0] = lambda done, total, label: seen.append((done, total, label))
    yield seen
    PROGRESS[0] = saved


def test_trial_events_report_the_trials_done_and_what_happened(reports):
    first, second, third = _trial("a", 0, 1), _trial("b", 0, 2, "TERMINATED"), _trial("c", 1, 1)
    trials = [first, second, third]
    callback = TrialProgress(total=4)
    callback.on_trial_result(0, trials, first, {"timesteps": 2048, "eps_I_median": 1.23456})
    callback.on_trial_result(0, trials, third, {"timesteps": 1024})
    # An ending trial counts as done even while its status still says RUNNING.
    callback.on_trial_complete(0, trials, first)
    callback.on_trial_error(0, trials, third)
    assert reports == [
        (1, 4, "point 0 seed 1 at 2048 steps, validation median ε(I) 1.23 %"),
        (1, 4, "point 1 seed 1 at 1024 steps"),
        (2, 4, "point 0 seed 1 finished"),
        (2, 4, "point 1 seed 1 failed"),
    ]


def test_without_a_running_sweep_nothing_is_reported():
    assert PROGRESS[0] is None  # no sweep runs in the tests
    TrialProgress(total=1).on_trial_complete(0, [], _trial("a", 3, 7))  # no error


def test_the_label_names_the_point_and_the_seed():
    assert trial_label(_trial("x", 5, 42)) == "point 5 seed 42"
