"""Recorded episodes stack into one batch of gyro data, and refuse what does not stack."""

import numpy as np
import pytest

from massprops_env.core.engine.recording import EpisodeRecording, stack_recordings


def _recording(samples=5, dt=0.02, com=(0.0, 0.0, 0.0)) -> EpisodeRecording:
    return EpisodeRecording(
        measured=np.zeros((samples + 1, 3)),
        moment_origin=np.ones((samples, 3)),
        force=np.zeros((samples, 3)),
        inertia=np.diag([10.0, 11.0, 12.0]),
        com=np.array(com),
        dt=dt,
        noise_sd=1e-4,
        n_substeps=1,
        estimate_com=False,
    )


def test_the_true_theta_is_the_inertia_entries_then_the_com():
    recording = _recording(com=(0.1, 0.2, 0.3))
    np.testing.assert_array_equal(recording.true_theta, [10, 11, 12, 0, 0, 0, 0.1, 0.2, 0.3])


def test_recordings_of_one_length_stack():
    data = stack_recordings([_recording(), _recording(com=(0.1, 0.0, 0.0))])
    assert data.measured.shape == (2, 6, 3) and data.com[1, 0] == 0.1 and data.dt == 0.02


@pytest.mark.parametrize(
    ("recordings", "message"),
    [
        ([], "no recordings to stack"),
        ([_recording(), _recording(samples=4)], "differ in length"),
        ([_recording(), _recording(dt=0.01)], "differ in gyro rate"),
    ],
)
def test_what_does_not_stack_is_refused(recordings, message):
    with pytest.raises(ValueError, match=message):
        stack_recordings(recordings)
